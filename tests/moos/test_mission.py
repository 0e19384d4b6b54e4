"""The .moos reader: MOOS's own rules, the real mission copies, and broken files."""

import pytest

from moos_missions.moos.mission import MissionError, MissionFile, compact, moos_bool

from tests.data import LOGS as DATA
REAL_MISSIONS = sorted(DATA.glob("*/*/*._moos"))

M1_TEXT = """\
ServerHost   = 127.0.0.1
ProcessConfig = pLogger
{
  AppTick   = 8
}
"""


def test_real_mission_copies_are_found():
    assert len(REAL_MISSIONS) == 7


@pytest.mark.parametrize("path", REAL_MISSIONS, ids=lambda p: p.parent.name)
def test_real_mission_copies_read_without_problems(path):
    mission = MissionFile.read(path, strict=True)
    text = path.read_text()
    assert mission.globals["ServerPort"] == text.split("ServerPort")[1].split("\n")[0].strip(" =")
    assert mission.globals["moostimewarp"] == "10"
    assert mission.app_names()[0] == "ANTLER"
    blocks_in_text = sum(1 for line in text.splitlines()
                         if compact(line).upper().startswith("PROCESSCONFIG="))
    assert len(mission.app_names()) == blocks_in_text
    logger = mission.process_config("PLOGGER")
    assert logger.get_bool("LogAuxSrc") is True
    assert "*_STATUS" in logger.get_all("WildCardOmitPattern")


def test_real_vehicle_mission_values():
    path = next(p for p in REAL_MISSIONS if "GUS_RED_ONE" in p.name)
    mission = MissionFile.read(path)
    assert mission.globals["Community"] == "red_one"
    assert float(mission.globals["LatOrigin"]) == pytest.approx(41.3548)
    helm = mission.process_config("pHelmIvP")
    assert helm.get_all("Domain") == ["course:0:359:360", "speed:0:2.5:26"]
    assert helm.get_float("AppTick") == 4.0
    contacts = mission.process_config("pContactMgrV20")
    # the first pair of quotes is removed and the '#' inside them kept
    assert contacts.get("alert") == \
        "id=trail, var=TRAIL_INFO, val=name=$[RNAME] # contact=mokai, alert_range=140"
    assert ("alert", "id=trail,var=TRAIL_INFO,val=name=$[RNAME]#contact=mokai,alert_range=140") \
        in contacts.pairs()
    runs = mission.process_config("ANTLER").get_all("Run")
    assert runs[0].startswith("MOOSDB") and len(runs) == 15


def test_real_shoreside_mixed_case_processconfig_and_quoted_colour():
    path = next(p for p in REAL_MISSIONS if "SHORESIDE" in p.name)
    mission = MissionFile.read(path)
    assert mission.has_process_config("antler")  # written "Processconfig = ANTLER"
    tags = mission.process_config("uFldTagManager")
    assert tags["tag_circle_color"] == "green"
    assert tags["zone_one"] == "pts={ 80,0 : 80,80 : 160,80 : 160,0 }"
    assert dict(tags.pairs())["zone_one"] == "pts={80,0:80,80:160,80:160,0}"


def test_globals_lose_all_spaces_and_first_match_wins():
    mission = MissionFile.read("ServerHost = local host\nserverhost = other\nPort=1\n")
    assert mission.globals["SERVERHOST"] == "localhost"
    assert list(mission.globals) == ["ServerHost", "Port"]


def test_value_sees_lines_inside_blocks_like_getvalue():
    mission = MissionFile.read(M1_TEXT)
    assert "AppTick" not in mission.globals
    assert mission.value("apptick") == "8"
    assert mission.value("ServerHost") == "127.0.0.1"
    assert mission.value("missing") is None


def test_comments_and_quotes():
    text = ('// whole line comment\n'
            'ProcessConfig = app // trailing comment\n'
            '{\n'
            '   url = "http://x//y" // gone\n'
            '   plain = a b   c   // gone\n'
            '   early = x // "not a quote pair"\n'
            '   two = "a" and "b"\n'
            '}\n')
    block = MissionFile.read(text, strict=True).process_config("APP")
    assert block["url"] == "http://x//y"
    assert block["plain"] == "a b   c"
    assert block["early"] == "x"
    assert block["two"] == 'a and "b"'


def test_dropped_lines_are_reported_but_brackets_kept():
    text = "ProcessConfig = a\n{\n  empty =\n  [section]\n  noequals here\n  k = v\n}\n"
    mission = MissionFile.read(text)
    block = mission.process_config("a")
    assert block.pairs(compact_values=False) == [("[section]", ""), ("k", "v")]
    messages = [(p.line, p.message) for p in mission.problems]
    assert messages[0][0] == 3 and "no value" in messages[0][1]
    assert messages[1][0] == 5 and "without '='" in messages[1][1]


def test_repeated_keys_keep_file_order_and_case_insensitive_lookup():
    text = "ProcessConfig = pLogger\n{\n Log = A @ 0\n log = B @ 0 NOSYNC\n}\n"
    block = MissionFile.read(text).process_config("plogger")
    assert block.get_all("LOG") == ["A @ 0", "B @ 0 NOSYNC"]
    assert block.get("log") == "A @ 0"
    assert list(block) == ["Log", "log"]
    assert "LOG" in block and "other" not in block
    with pytest.raises(KeyError, match="no 'other'"):
        block["other"]


def test_defines_and_environment_expand():
    text = "define: HOST = alpha\nServerHost = ${HOST}\nPath = ${HOMEDIR}/logs\nX = ${NOPE}\n"
    mission = MissionFile.read(text, env={"HOMEDIR": "/home/u"})
    assert mission.defines == {"HOST": "alpha"}
    assert mission.globals["ServerHost"] == "alpha"
    assert mission.globals["Path"] == "/home/u/logs"
    assert "define:HOST" not in mission.globals
    assert mission.globals["X"] == "NOPE"
    assert [p.line for p in mission.problems] == [4]


def test_unterminated_block_keeps_good_part_and_names_line(tmp_path):
    path = tmp_path / "broken.moos"
    path.write_text("ServerPort = 9000\nProcessConfig = first\n{\n  a = 1\n"
                    "ProcessConfig = second\n{\n  b = 2\n")
    mission = MissionFile.read(path)
    assert mission.process_config("first")["a"] == "1"
    assert mission.process_config("second")["b"] == "2"
    assert [str(p) for p in mission.problems] == [
        "%s:2: ProcessConfig = first is not closed before line 5" % path,
        "%s:5: ProcessConfig = second is never closed with '}'" % path,
    ]
    with pytest.raises(MissionError) as caught:
        MissionFile.read(path, strict=True)
    assert "broken.moos:2:" in str(caught.value)
    assert caught.value.mission.globals["ServerPort"] == "9000"


def test_missing_brace_stray_brace_and_duplicate_block():
    text = ("ProcessConfig = a\n  x = 1\n}\nProcessConfig = b {\n  y = 2\n}\n"
            "ProcessConfig = B\n{\n  y = 3\n}\n")
    mission = MissionFile.read(text)
    assert not mission.has_process_config("a")
    assert mission.process_config("b")["y"] == "2"
    assert mission.app_names() == ["b"]
    lines = [p.line for p in mission.problems]
    assert lines == [1, 3, 4, 7]


def test_missing_block_error_lists_blocks():
    mission = MissionFile.read(M1_TEXT)
    with pytest.raises(KeyError, match="blocks: pLogger"):
        mission.process_config("pHelmIvP")


def test_unreadable_and_non_utf8_files(tmp_path):
    with pytest.raises(MissionError, match="cannot read"):
        MissionFile.read(tmp_path / "absent.moos")
    path = tmp_path / "latin.moos"
    path.write_bytes(b"A = 1\nB = caf\xe9\nC = 3\n")
    mission = MissionFile.read(path)
    assert mission.globals["C"] == "3"
    assert mission.problems[0].line == 2


def test_bad_number_names_line():
    block = MissionFile.read("ProcessConfig = a\n{\n AppTick = fast\n}\n").process_config("a")
    with pytest.raises(ValueError, match="line 3: AppTick = 'fast'"):
        block.get_float("AppTick")


@pytest.mark.parametrize("value,expected", [("true", True), ("TRUE", True), ("1", True),
                                            ("0.5", True), ("0", False), ("false", False),
                                            ("yes", False)])
def test_moos_bool(value, expected):
    assert moos_bool(value) is expected


def test_cli_show_real_mission_block():
    from click.testing import CliRunner

    from moos_missions.moos.cli import moos

    path = next(p for p in REAL_MISSIONS if "M1_HELM" in p.name)
    result = CliRunner().invoke(moos, ["mission", "show", str(path), "--app", "uTimerScript",
                                       "--compact", "--strict"])
    assert result.exit_code == 0, result.output
    assert "  event = var=DEPLOY,val=true,time=2" in result.output
    missing = CliRunner().invoke(moos, ["mission", "show", str(path), "--app", "pNope"])
    assert missing.exit_code != 0 and "no ProcessConfig = pNope" in missing.output


def test_cli_show_strict_reports_problems(tmp_path):
    from click.testing import CliRunner

    from moos_missions.moos.cli import moos

    path = tmp_path / "broken.moos"
    path.write_text("A = 1\nProcessConfig = x\n{\n k = v\n")
    result = CliRunner().invoke(moos, ["mission", "show", str(path), "--strict"])
    assert result.exit_code == 1
    assert "broken.moos:2: ProcessConfig = x is never closed" in result.output
    assert "  k = v" in result.output  # the good part is still shown
