"""The real game, read and rebuilt once per test session (it takes a few seconds)."""
import pytest

from tests.data import REAL_CTF_GAME


@pytest.fixture(scope="session")
def real_game():
    from field_tools.discover import find_games
    from field_tools.game import rebuild
    games, warnings = find_games([str(REAL_CTF_GAME)])
    assert warnings == [] and len(games) == 1
    return rebuild(games[0])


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
