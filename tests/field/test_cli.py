"""`splash field` commands one by one, their help, and the names read from log directories."""
import json

import pytest

from field_tools.cli import field
from field_tools.discover import names_from_stem
from splash.trajectory import load_trajectories
from tests.moos.test_alogscan import _runner


@pytest.mark.parametrize("stem, expected", [
    ("C001_LOG_KIRK_BLUE_ONE", ("blue_one", "kirk")),
    ("LOG_ABE_RED_ONE", ("red_one", "abe")),
    ("C001_LOG_SHORESIDE", ("shoreside", "")),
    ("LOG_RED_THREE", ("red_three", "")),
    ("M1_HELM", ("m1_helm", "")),
])
def test_names_from_log_stems(stem, expected):
    assert names_from_stem(stem) == expected


@pytest.mark.parametrize("command", ["events", "export", "plot", "trajectories", "analyze"])
def test_help_explains(command):
    result = _runner().invoke(field, [command, "--help"])
    assert result.exit_code == 0 and "LOGDIR..." in result.output and "--game" in result.output


@pytest.mark.slow
def test_export_plot_and_trajectories_alone(small_game, tmp_path):
    out = tmp_path / "parts"
    result = _runner().invoke(field, ["trajectories", str(small_game), "--rate", "2", "--out", str(out / "t.npz")])
    assert result.exit_code == 0, result.output
    blue, red = load_trajectories(str(out / "t.npz"))
    assert blue.meta["roles"] == ["blue_one", "blue_two"] and red.meta["roles"] == ["red_one", "red_two"]
    assert blue.meta["rate"] == 2.0 and len(blue) == len(red) == int((725.36 - 50.21) * 2) + 1
    result = _runner().invoke(field, ["plot", str(small_game), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert {p.name for p in out.glob("*.png")} == {"tracks.png", "tracks_latlon.png", "timeline.png", "speeds.png"}
    result = _runner().invoke(field, ["export", str(small_game), "--rate", "1", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert {p.name for p in out.glob("*.parquet")} == {"export.parquet", "grid.parquet"}


def test_a_bad_reward_file_is_named(small_game, tmp_path):
    bad = tmp_path / "reward.npz"
    bad.write_bytes(b"not a zip")
    result = _runner().invoke(field, ["analyze", str(small_game), "--reward", str(bad), "--out", str(tmp_path / "r")])
    assert result.exit_code != 0 and str(bad) in result.stderr and "Traceback" not in result.output


def test_logs_that_are_not_a_game_still_give_what_they_can(tmp_path):
    """Two lone vehicles (logs/real_moos): no MISSION_HASH, no shoreside, no teams: warnings, the
    export, grid, events and report; no trajectories or scores, and no traceback."""
    from tests.data import REAL_MOOS
    from tests.field.conftest import has_flag_reward
    reward = has_flag_reward(str(tmp_path / "reward.npz"))
    result = _runner().invoke(field, ["analyze", str(REAL_MOOS), "--reward", reward, "--out", str(tmp_path / "r")])
    assert result.exit_code == 0, result.output
    assert "no MISSION_HASH" in result.stderr and "no scores" in result.stderr and "no trajectories" in result.stderr
    assert {p.name for p in (tmp_path / "r").iterdir()} == {"export.parquet", "export.csv", "grid.parquet",
                                                           "grid.csv", "events.json", "report.html"}


def test_several_games_are_told_apart_by_mission_hash(small_game):
    from tests.data import REAL_MOOS
    result = _runner().invoke(field, ["events", str(small_game), str(REAL_MOOS), "--json"])
    assert result.exit_code == 0, result.output
    assert "the logs hold 2 games (261213-1246Y-RUDE-HUGO, (no MISSION_HASH))" in result.stderr
    assert json.loads(result.stdout)["mission_hash"] == "261213-1246Y-RUDE-HUGO"
    result = _runner().invoke(field, ["events", str(small_game), str(REAL_MOOS), "--game", "(no MISSION_HASH)",
                                      "--json"])
    assert json.loads(result.stdout)["roles"] == {"alpha": "", "pyboat": ""}
    result = _runner().invoke(field, ["events", str(small_game), "--game", "NOPE"])
    assert result.exit_code != 0 and "no game with MISSION_HASH NOPE; the logs hold: 261213-1246Y-RUDE-HUGO" \
        in result.stderr
