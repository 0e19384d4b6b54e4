"""The real game, read and rebuilt once per test session (it takes a few seconds)."""
import pytest

from tests.data import REAL_CTF_GAME


@pytest.fixture(scope="session")
def real_events():
    """``splash field events logs/real_ctf_game --json``, run once; (parsed JSON, stderr)."""
    import json

    from field_tools.cli import field
    from tests.moos.test_alogscan import _runner
    result = _runner().invoke(field, ["events", str(REAL_CTF_GAME), "--json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout), result.stderr


def rebuilt(root):
    from field_tools.discover import find_games
    from field_tools.game import rebuild
    games, warnings = find_games([str(root)])
    assert len(games) == 1
    return rebuild(games[0]), warnings


@pytest.fixture(scope="session")
def small_rebuilt(small_game):
    """The small copy of the real game, rebuilt (same events and tracks as the real logs)."""
    game, warnings = rebuilt(small_game)
    assert warnings == [] and game.warnings == []
    return game


def reference_events():
    """shoreside_events.txt as (time, var, source, value) rows."""
    rows = []
    for line in (REAL_CTF_GAME / "shoreside_events.txt").read_text().splitlines():
        parts = line.split(None, 3)
        if len(parts) == 4:
            try:
                rows.append((float(parts[0]), parts[1], parts[2], parts[3].strip()))
            except ValueError:
                continue
    return rows


# what the small copy of the real game keeps (every game input; not the helm's chatter)
KEEP = ("NAV_X", "NAV_Y", "NAV_HEADING", "NAV_SPEED", "DESIRED_SPEED", "MISSION_HASH", "DEPLOY", "DEPLOY_ALL",
        "TAGGED", "HAS_FLAG", "FLAG_SUMMARY", "TAGGED_VEHICLES", "CTF_GOAL", "FLAG_RESET", "FLAG_GRAB_REQUEST",
        "FLAG_GRAB_REPORT", "UNTAG_REQUEST", "NODE_REPORT", "NODE_REPORT_LOCAL", "VIEW_COMMS_PULSE",
        "PROC_WATCH_EVENT")
KEEP_PREFIX = ("TAGGED_", "HAS_FLAG_", "TAG_RESULT_", "NODE_REPORT_", "ONFIELD_")


def _kept(line: bytes) -> bool:
    if line.startswith(b"%"):
        return True
    parts = line.split(None, 2)
    if len(parts) < 2:
        return False
    var = parts[1].decode("utf-8", "replace")
    return var in KEEP or var.startswith(KEEP_PREFIX)


@pytest.fixture(scope="session")
def small_game(tmp_path_factory):
    """The real game's log folders with only the game variables, as plain .alog (fast to read)."""
    import gzip
    import shutil
    root = tmp_path_factory.mktemp("small_game")
    for folder in sorted(REAL_CTF_GAME.iterdir()):
        if not folder.is_dir():
            continue
        out = root / folder.name
        out.mkdir()
        for item in folder.iterdir():
            if item.name.endswith(".alog.gz"):
                with gzip.open(item, "rb") as src, open(out / item.name[:-3], "wb") as dst:
                    dst.writelines(line for line in src if _kept(line))
            else:
                shutil.copy(item, out / item.name)
    return root


def has_flag_reward(path, team_size=2):
    """A reward runtime file: +1 for each step an agent carries a flag, -1 otherwise (normalized has_flag)."""
    import numpy as np

    from moos_missions.missions.field import FIELDS
    from splash.ctf.observation import obs_index
    from splash.runtime import obs_layout, save_model
    cfg = FIELDS["popolopen"]().sim_config(team_size=team_size, profile="splash2024")
    w = np.zeros((cfg.obs_dim, 1))
    w[obs_index(team_size)["has_flag"], 0] = 1.0
    save_model(path, "reward", [(w, np.zeros(1))], [], obs_layout(cfg), {"test": "has_flag"})
    return path
