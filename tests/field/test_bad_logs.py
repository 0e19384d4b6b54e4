"""Bad logs: warnings naming the file and line, results from what is good, never a traceback."""
import gzip
import json
import random
import shutil

import numpy as np
import pytest

from field_tools.cli import field
from field_tools.game import grid
from tests.field.conftest import rebuilt
from tests.moos.test_alogscan import _runner


def _copy(small_game, tmp_path):
    dest = tmp_path / "game"
    shutil.copytree(small_game, dest)
    return dest


def _alog(root, who):
    return next(root.glob(f"*{who.upper()}*/*.alog"))


def _events(root, *extra):
    result = _runner().invoke(field, ["events", str(root), "--json", *extra])
    assert result.exit_code == 0, result.output
    assert "Traceback" not in result.stderr
    return json.loads(result.stdout), result.stderr


def _game(root):
    return rebuilt(root)


def test_the_small_copy_gives_the_real_game(small_game):
    out, err = _events(small_game)
    assert (out["captures"], out["grabs"], out["tags"]) == ({"blue": 2, "red": 0}, {"blue": 3, "red": 2},
                                                            {"blue": 8, "red": 10})
    assert err == ""


def test_damaged_lines_are_named_and_skipped(small_game, tmp_path):
    root = _copy(small_game, tmp_path)
    shore = _alog(root, "shoreside")
    lines = shore.read_bytes().split(b"\n")
    lines.insert(100, b"this is not an alog line")
    lines.insert(200, b"12.5")
    shore.write_bytes(b"\n".join(lines))
    out, err = _events(root)
    assert f"{shore}:101" in err and f"{shore}:201" in err
    assert out["captures"] == {"blue": 2, "red": 0} and sum(out["tags"].values()) == 18


def test_a_cut_short_gzip_log_keeps_its_good_lines(small_game, tmp_path):
    root = _copy(small_game, tmp_path)
    luke = _alog(root, "red_two")
    data = gzip.compress(luke.read_bytes())
    gz = luke.with_name(luke.name + ".gz")
    gz.write_bytes(data[: len(data) // 2])
    luke.unlink()
    out, err = _events(root)
    assert str(gz) in err and "ends early" in err
    assert out["roles"]["red_two"] == "luke"           # the half that is there still counts
    assert sum(out["tags"].values()) == 18              # events come from the shoreside


def test_without_the_shoreside_the_vehicles_give_the_game(small_game, tmp_path):
    root = _copy(small_game, tmp_path)
    shutil.rmtree(next(root.glob("*SHORESIDE*")))
    out, err = _events(root)
    assert "no shoreside log" in err
    assert out["grabs"] == {"blue": 3, "red": 2}        # FLAG_SUMMARY owners
    assert out["captures"] == {"blue": 2, "red": 0}     # flags lost with no tag just before them
    assert sum(out["tags"].values()) == 18              # TAGGED_VEHICLES, tagger unknown
    shore_logstart = 17971659804.96039                  # the clock is now the earliest vehicle LOGSTART
    captures = [out["t0"] + e["time"] - shore_logstart for e in out["events"] if e["kind"] == "capture"]
    assert captures == pytest.approx([477.80, 579.46], abs=0.01)


def test_a_missing_vehicle_log_is_tracked_from_node_reports(small_game, tmp_path, small_rebuilt):
    root = _copy(small_game, tmp_path)
    shutil.rmtree(next(root.glob("*KIRK*")))
    game, _ = _game(root)
    assert "blue_one" in game.roles and game.tracks["blue_one"].source == "node reports"
    assert any("no log of blue_one" in w for w in game.warnings)
    ours = grid(game).query("role == 'blue_one'").set_index("time")
    ref = grid(small_rebuilt).query("role == 'blue_one'").set_index("time")
    common = ours.index.intersection(ref.index)
    assert len(common) > 6000
    err = np.hypot(ours.loc[common, "x"] - ref.loc[common, "x"], ours.loc[common, "y"] - ref.loc[common, "y"])
    assert np.nanmedian(err) < 1.0                      # node reports at ~1 Hz vs NAV_* at 5 Hz


def test_a_boat_clock_offset_is_found_and_corrected(small_game, tmp_path, small_rebuilt):
    """blue_two's clock runs 30 s ahead: its LOGSTART and every TIME= of its reports say so."""
    root = _copy(small_game, tmp_path)
    jing = _alog(root, "blue_two")
    text = jing.read_text()
    start = float(text.split("%% LOGSTART", 1)[1].split()[0])
    jing.write_text(text.replace(f"{start}", f"{start + 30.0}", 1))
    shore = _alog(root, "shoreside")
    out_lines = []
    for line in shore.read_text().split("\n"):
        if "NAME=blue_two," in line and ",TIME=" in line:
            head, tail = line.split(",TIME=", 1)
            value, rest = tail.split(",", 1)
            line = f"{head},TIME={float(value) + 30.0:.2f},{rest}"
        out_lines.append(line)
    shore.write_text("\n".join(out_lines))
    game, _ = _game(root)
    assert game.clock_offsets["blue_two"] == pytest.approx(30.0, abs=0.2)
    assert any(w.startswith("blue_two's clock runs +") and "onto the shoreside clock" in w for w in game.warnings)
    ours = grid(game).query("role == 'blue_two'").set_index("time")
    ref = grid(small_rebuilt).query("role == 'blue_two'").set_index("time")
    common = ours.index.intersection(ref.index)
    err = np.hypot(ours.loc[common, "x"] - ref.loc[common, "x"], ours.loc[common, "y"] - ref.loc[common, "y"])
    assert np.nanmedian(err) < 0.5


def test_duplicated_and_shuffled_lines_change_nothing(small_game, tmp_path):
    root = _copy(small_game, tmp_path)
    shore = _alog(root, "shoreside")
    header, body = [], []
    for line in shore.read_text().split("\n"):
        (header if line.startswith("%") else body).append(line)
    body = [b for b in body if b]
    rng = random.Random(0)
    body += rng.sample(body, len(body) // 3)              # pLogger-style repeats
    rng.shuffle(body)
    shore.write_text("\n".join(header + body) + "\n")
    reference, _ = _events(small_game)
    out, err = _events(root)
    assert err == ""
    assert [(e["time"], e["kind"], e["role"]) for e in out["events"]] == \
        [(e["time"], e["kind"], e["role"]) for e in reference["events"]]


def test_no_log_at_all_is_a_clear_error(tmp_path):
    result = _runner().invoke(field, ["events", str(tmp_path)])
    assert result.exit_code != 0 and "Traceback" not in result.output
    assert "no .alog" in result.stderr and "no readable log" in result.stderr


def test_safety_interventions_from_the_vehicle_logs(small_game, tmp_path):
    """pSplashAgent's POLICY_EVENT posts, and the helm holding the boat under the commanded speed."""
    from moos_missions.moos.alog import format_line
    root = _copy(small_game, tmp_path)
    kirk = _alog(root, "blue_one")
    kept = [line for line in kirk.read_text().split("\n") if " DESIRED_SPEED " not in line]
    kirk.write_text("\n".join(kept))     # this helm is ours: only the speeds below
    lines = [format_line(300.0, "POLICY_EVENT", "pSplashAgent", "safe command: NAV_X stale (2.1 s)")]
    for k in range(40):                     # 380-390 s (untagged): asked 2.0 m/s, the helm gives 0.5 for 3 s
        t = 380.0 + 0.25 * k
        lines.append(format_line(t, "RLA_SPEED", "pSplashAgent", 2.0))
        lines.append(format_line(t + 0.01, "DESIRED_SPEED", "pHelmIvP", 0.5 if 4 <= k < 16 else 2.0))
    with open(kirk, "a") as fh:
        fh.writelines(lines)
    out, _ = _events(root)
    found = [e for e in out["events"] if e["kind"] == "intervention"]
    offset = out["t0"] - 17971659820.11429      # kirk's times are from its own LOGSTART
    assert [(round(e["time"] + offset, 2), e["role"]) for e in found] == [(300.0, "blue_one"), (381.01, "blue_one")]
    assert "NAV_X stale" in found[0]["detail"] and out["interventions"] == {"blue": 2, "red": 0}
    assert "0.50 m/s below the commanded 2.00 m/s for 2.8 s" in found[1]["detail"]


def _edit_shore(root, drop=(), add=()):
    """Drop the shoreside lines of the variables in ``drop``; append ``add`` (time, var, src, value)."""
    from moos_missions.moos.alog import format_line
    shore = _alog(root, "shoreside")
    kept = [line for line in shore.read_text().split("\n") if not any(f" {v} " in line for v in drop)]
    shore.write_text("\n".join(kept).rstrip("\n") + "\n" + "".join(format_line(*row) for row in add))


def test_newer_managers_score_variables_give_the_captures(small_game, tmp_path):
    root = _copy(small_game, tmp_path)
    _edit_shore(root, drop=["CTF_GOAL"], add=[(477.81, "BLUE_SCORES", "uFldFlagManager", 1.0),
                                              (579.47, "BLUE_SCORES", "uFldFlagManager", 2.0),
                                              (0.5, "RED_SCORES", "uFldFlagManager", 0.0)])
    out, _ = _events(root)
    captures = [(round(e["time"], 2), e["role"]) for e in out["events"] if e["kind"] == "capture"]
    assert captures == [(477.81, "blue_one"), (579.47, "blue_one")]   # the carrier that let go then


def test_without_goal_posts_captures_are_inferred_from_the_flags(small_game, tmp_path):
    root = _copy(small_game, tmp_path)
    _edit_shore(root, drop=["CTF_GOAL"])
    out, _ = _events(root)
    captures = [(round(e["time"], 2), e["role"]) for e in out["events"] if e["kind"] == "capture"]
    assert captures == [(477.8, "blue_one"), (579.46, "blue_one")]    # 3 other flag losses follow tags
    assert out["grabs"] == {"blue": 3, "red": 2}


def test_a_tag_with_no_tag_result_is_a_boundary_tag(small_game, tmp_path):
    root = _copy(small_game, tmp_path)
    _edit_shore(root, add=[(600.0, "TAGGED_RED_ONE", "uFldTagManager", "true"),
                           (630.0, "TAGGED_RED_ONE", "uFldTagManager", "false")])
    out, _ = _events(root)
    assert out["boundary_tags"] == {"blue": 0, "red": 1} and sum(out["tags"].values()) == 18
    kinds = [(e["time"], e["kind"], e["role"]) for e in out["events"] if e["role"] == "red_one"]
    assert (600.0, "boundary_tag", "red_one") in kinds and (630.0, "untag", "red_one") in kinds
