"""The nsplug subset: macros, tagged includes, conditionals, and how bad meta files fail."""
import pytest
from click.testing import CliRunner

from moos_missions.moos.cli import moos
from moos_missions.moos.mission import MissionFile
from moos_missions.moos.nsplug import (DEFINED, NsplugError, parse_macro_args, render,
                                       render_text)

META_VEHICLE = """\
ServerHost = localhost
ServerPort = $(MOOS_PORT)
Community  = $(RNAME)
MOOSTimeWarp = $(WARP=1)

#include plugs.moos <origin>

ProcessConfig = pLogger
{
  File = LOG_%(VNAME)_%(RNAME)
#ifdef SIM
  Log = SIM_ONLY @ 0
#elseifdef VNAME abe || VNAME ben
  Log = HERON_$(VNAME) @ 0
#else
  Log = OTHER @ 0
#endif
}
#include "plugs.moos" <pShare>
"""

PLUGS = """\
<tag><origin>
LatOrigin  = 41.3548
LongOrigin = -74.0551
<tag><pShare>
ProcessConfig = pShare
{
  input = route = $(IP_ADDR:=localhost):$(PSHARE_PORT)
#ifdef NSPLUG_IGNORES_THIS_IN_A_TAG
  dropped = 1
#endif
}
<tag><unused>
Unused = 1
"""


@pytest.fixture
def mission_dir(tmp_path):
    (tmp_path / "meta_vehicle.moos").write_text(META_VEHICLE)
    (tmp_path / "plugs.moos").write_text(PLUGS)
    return tmp_path


def test_vehicle_build_like_launch_script(mission_dir):
    macros = {"MOOS_PORT": "9011", "RNAME": "red_one", "VNAME": "abe", "PSHARE_PORT": "9311",
              "IP_ADDR": "", "WARP": "4"}
    rendered = render(mission_dir / "meta_vehicle.moos", macros)
    assert [(w.source.endswith("plugs.moos"), w.line) for w in rendered.warnings] == \
        [(True, 8), (True, 10)]  # the #ifdef/#endif nsplug ignores in a tagged section
    mission = MissionFile.read(rendered.text, strict=True)
    assert mission.globals["ServerPort"] == "9011"
    assert mission.globals["MOOSTimeWarp"] == "4"
    assert mission.globals["LatOrigin"] == "41.3548"
    assert "Unused" not in mission.globals
    logger = mission.process_config("pLogger")
    assert logger["File"] == "LOG_ABE_RED_ONE"
    assert logger.get_all("Log") == ["HERON_abe @ 0"]
    share = mission.process_config("pShare")
    assert share.pairs() == [("input", "route=localhost:9311"), ("dropped", "1")]
    assert "#ifdef" not in rendered.text and "<tag>" not in rendered.text


def test_sim_branch_and_defaults(mission_dir):
    macros = {"MOOS_PORT": "9012", "RNAME": "red_two", "VNAME": "zed", "PSHARE_PORT": "9312",
              "IP_ADDR": "192.168.5.100", "SIM": DEFINED}
    text = render(mission_dir / "meta_vehicle.moos", macros).text
    assert "MOOSTimeWarp = 1\n" in text
    assert "Log = SIM_ONLY @ 0" in text and "HERON" not in text and "OTHER" not in text
    assert "route = 192.168.5.100:9312" in text


def test_else_branch():
    text = render_text("#ifdef VNAME abe\nA\n#elseifdef VNAME ben\nB\n#else\nC\n#endif\n",
                       {"VNAME": "cal"}).text
    assert text == "C\n"


@pytest.mark.parametrize("entry,expected", [
    ("VNAME", True), ("VNAME abe", True), ("VNAME ben", False), ("NOPE", False),
    ("NOPE || VNAME abe", True), ("VNAME abe && TEAM red", True), ("VNAME abe && TEAM blue", False),
    ("VNAME OTHER", True),  # a value may name another macro
    ("EMPTY", False), ("EMPTY && VNAME", True),  # defined-but-empty: false alone, true in &&
    ("VNAME abe || TEAM red && X", False),  # mixed logic is false
])
def test_ifdef_forms(entry, expected):
    macros = {"VNAME": "abe", "TEAM": "red", "OTHER": "abe", "EMPTY": ""}
    rendered = render_text("#ifdef %s\nyes\n#endif\n" % entry, macros)
    assert (rendered.text == "yes\n") is expected


def test_ifndef_and_nesting():
    meta = "#ifndef A B\nnone\n#ifdef C\nc\n#endif\n#endif\n#ifndef A\nnot_a\n#endif\n"
    assert render_text(meta, {"C": "1"}).text == "none\nc\nnot_a\n"
    assert render_text(meta, {"B": "1"}).text == "not_a\n"


def test_define_forms_and_macro_in_value():
    meta = ("#define PORT 9000\n#define $(HOST)   my  host\n#define FLAG\n"
            "#define URL $(HOST):$(PORT)\nurl = $(URL)\nflag=[$(FLAG)]\nup = %(HOST)\n")
    rendered = render_text(meta)
    assert rendered.text == "url = my host:9000\nflag=[]\nup = MY HOST\n"
    redefined = render_text("#define A 1\n#define A 2\nv=$(A)\n")
    assert redefined.text == "v=2\n"
    assert "redefined" in redefined.warnings[0].message


def test_undefined_macro_left_lenient_or_strict():
    meta = "a = $(KNOWN)\nb = $(KNOWN) $(MISSING)\n// c = $(MISSING)\n"
    rendered = render_text(meta, {"KNOWN": "k"}, source="meta.moos")
    assert rendered.text == "a = k\nb = $(KNOWN) $(MISSING)\n// c = $(MISSING)\n"
    assert [str(w) for w in rendered.warnings] == ["meta.moos:2: undefined macro $(MISSING)"]
    assert render_text(meta, {"KNOWN": "k"}, lenient=True).text.splitlines()[1] == \
        "b = k $(MISSING)"
    with pytest.raises(NsplugError, match="meta.moos:2: undefined macro"):
        render_text(meta, {"KNOWN": "k"}, source="meta.moos", strict=True)


def test_unterminated_macro_is_named_as_such():
    rendered = render_text("a = $(A\nb = $(B)\n", {"B": "2"}, source="meta.moos")
    assert rendered.text == "a = $(A\nb = 2\n"
    assert [str(w) for w in rendered.warnings] == ["meta.moos:1: unterminated macro: no ')' after '$('"]


def test_runtime_macros_are_not_nsplug_macros():
    line = "event_var = TAG_REQUEST=vname=$[SELFVNAME]\n"
    rendered = render_text(line)
    assert rendered.text == line and rendered.warnings == []


def test_self_referencing_macro_stops():
    rendered = render_text("x = $(A)\n", {"A": "($(A))"})
    assert rendered.warnings and rendered.text == "x = $(A)\n"


@pytest.mark.parametrize("meta,line,message", [
    ("a\n#else\n", 2, "dangling #else"),
    ("#ifdef A\n#else\n#else\n#endif\n", 3, "dangling #else"),
    ("#ifndef A\n#elseifdef B\n#endif\n", 2, "dangling #elseifdef"),
    ("#endif\n", 1, "#endif with no open"),
    ("x\n#ifdef A\ny\n", 2, "#ifdef is never closed"),
    ("#define\n", 1, "#define needs a macro name"),
    ("#include nothere.moos\n", 1, "'nothere.moos' not found"),
])
def test_structural_errors_name_line(meta, line, message):
    with pytest.raises(NsplugError) as caught:
        render_text(meta, source="m.moos")
    assert caught.value.line == line and message in str(caught.value)
    assert str(caught.value).startswith("m.moos:%d:" % line)


def test_missing_tag_is_reported(mission_dir):
    (mission_dir / "m.moos").write_text("#include plugs.moos <pNope>\nA = 1\n")
    rendered = render(mission_dir / "m.moos")
    assert rendered.text == "A = 1\n\n"   # a file's last newline is one more (empty) line, as nsplug has it
    assert [w.message for w in rendered.warnings] == ["no <tag><pNope> section: nothing included"]


def test_include_loop_and_search_path(tmp_path):
    (tmp_path / "a.moos").write_text("#include b.moos\n")
    (tmp_path / "b.moos").write_text("#include a.moos\n")
    with pytest.raises(NsplugError, match="loop"):
        render(tmp_path / "a.moos")
    shared = tmp_path / "shared"
    shared.mkdir()
    (shared / "plug.moos").write_text("from_shared = $(X)\n")
    (tmp_path / "m.moos").write_text("#include plug.moos\n")
    assert render(tmp_path / "m.moos", {"X": "1"}, include_paths=[shared]).text == \
        "from_shared = 1\n\n\n"   # the included file's and the including file's last empty lines (real nsplug)
    with pytest.raises(NsplugError, match="m.moos:1: #include file 'plug.moos' not found"):
        render(tmp_path / "m.moos")


def test_parse_macro_args():
    assert parse_macro_args(["VNAME=abe", "SIM", "EMPTY=", "EQ=a=b"]) == \
        {"VNAME": "abe", "SIM": DEFINED, "EMPTY": "", "EQ": "a=b"}
    with pytest.raises(ValueError, match="no name"):
        parse_macro_args(["=x"])


def test_cli_render_writes_and_refuses_to_overwrite(mission_dir):
    out = mission_dir / "targ_red_one.moos"
    args = ["mission", "render", str(mission_dir / "meta_vehicle.moos"), "-o", str(out),
            "-D", "MOOS_PORT=9011", "-D", "RNAME=red_one", "-D", "VNAME=abe",
            "-D", "PSHARE_PORT=9311"]
    runner = CliRunner()
    result = runner.invoke(moos, args)
    assert result.exit_code == 0, result.output
    assert MissionFile.read(out, strict=True).globals["Community"] == "red_one"
    again = runner.invoke(moos, args)
    assert again.exit_code != 0 and "exists" in again.output
    assert runner.invoke(moos, args + ["--force"]).exit_code == 0


def test_cli_render_to_stdout_strict_failure(mission_dir):
    runner = CliRunner()
    result = runner.invoke(moos, ["mission", "render", str(mission_dir / "meta_vehicle.moos"),
                                  "--strict"])
    assert result.exit_code != 0
    assert "meta_vehicle.moos:2: undefined macro $(MOOS_PORT)" in result.output


def test_cli_render_into_a_missing_directory_names_it(tmp_path):
    meta = tmp_path / "meta.moos"
    meta.write_text("Community = $(VNAME)\n")
    out = tmp_path / "absent" / "targ.moos"
    result = CliRunner().invoke(moos, ["mission", "render", str(meta), "-o", str(out), "-D", "VNAME=abe"])
    assert result.exit_code == 1 and isinstance(result.exception, SystemExit), result.exception
    assert "cannot write %s: No such file or directory" % out in result.output
    assert not out.parent.exists()
