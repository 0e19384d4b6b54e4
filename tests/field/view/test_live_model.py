"""The live view's game model: the shoreside's mail in, the field tools' events out."""
import math

import pytest

from field_tools.discover import find_games
from field_tools.game import rebuild
from field_tools.geometry import geometry_from_missions
from field_tools.rows import LogRows
from field_tools.view.live import LiveGame


def shore_mail(root):
    """The real game's shoreside log as the mail a client of that DB received: (var, value, MOOS time, src)."""
    games, _ = find_games([str(root)])
    shore = games[0].shoreside
    rows = LogRows(shore, shore.logstart)
    values = list(rows.value_strings())
    out = []
    for i in range(len(rows.cols)):
        var = rows.cols.var_names[rows.cols.var[i]]
        value = float(rows.cols.double[i]) if rows.cols.is_double[i] else values[i]
        out.append((var, value, shore.logstart + float(rows.time[i]), rows.cols.src_names[rows.cols.src[i]]))
    return games[0], out


@pytest.fixture(scope="module")
def fed(small_game):
    game, mail = shore_mail(small_game)
    geometry, _ = geometry_from_missions([game.shoreside.moos])
    live = LiveGame(geometry, "test")
    published = []
    live.publish = lambda kind, payload: published.append(kind)
    for var, value, t, src in mail:
        live.handle(var, value, t, src)
    live.rebuild()
    return game, mail, live, published


def test_live_events_are_the_logs_events(fed):
    game, mail, live, published = fed
    shore_only = type(game)(game.mission_hash, [game.shoreside])
    want = [e for e in rebuild(shore_only).events if e.kind != "intervention"]
    got = live.events
    assert [(e.kind, e.role, e.detail) for e in got] == [(e.kind, e.role, e.detail) for e in want]
    shift = game.shoreside.logstart - live.origin          # log clock -> the view's clock
    assert all(abs(a.time - (b.time + shift)) < 1e-3 for a, b in zip(got, want))
    assert live.score() == {"blue": 2, "red": 0}
    assert published.count("events") == 1 and "boat" in published


def test_live_boats_are_the_last_node_reports(fed):
    game, mail, live, _ = fed
    last = {}
    from moos_missions.missions.gamevars import parse_node_report
    for var, value, t, _ in mail:
        if var == "NODE_REPORT":
            r = parse_node_report(value)
            last[r.name] = (r.x, r.y, t)
    assert set(last) == set(live.boats) == {"blue_one", "blue_two", "red_one", "red_two"}
    for role, (x, y, t) in last.items():
        report = live.boats[role].report
        assert (report.x, report.y, live.boats[role].time) == (x, y, t)
    state = live.snapshot()
    assert state["boats"]["blue_one"]["x"] == pytest.approx(last["blue_one"][0], abs=0.01)
    # DEPLOY_ALL=true at 50.21 s (again at 70.21 s: the clock runs from the first) to the last mail
    assert state["clock"]["deployed"] is True
    assert state["clock"]["played"] == pytest.approx(mail[-1][2] - (game.shoreside.logstart + 50.21), abs=0.1)


def test_bad_mail_is_counted_not_fatal():
    from field_tools.geometry import geometry_from_missions
    geometry, _ = geometry_from_missions([])
    live = LiveGame(geometry, "test")
    live.handle("NODE_REPORT", "NAME=blue_one,X=oops,Y=2,SPD=0,HDG=0", 10.0)
    live.handle("NODE_REPORT", "NAME=blue_one,X=1,Y=2,SPD=0,HDG=0", 11.0)
    live.handle("SPLASH_REWARD_BLUE_ONE", 0.25, 11.5)
    live.handle("POLICY_STATUS_BLUE_ONE", "state=stale,age_NAV_X=never", 11.6)
    assert live.bad_mail == 1 and "field X='oops' is not a number" in live.warnings[0]
    assert live.boats["blue_one"].report.x == 1.0
    tick = live.tick(20.0)
    health = tick["health"]["blue_one"]
    assert health["report_age"] == pytest.approx(9.0) and "policy stale" in health["stale"]
    assert "no heartbeat" in health["stale"] and "never got NAV_X" in health["stale"]
    assert list(live.rewards["blue"]) == [(1.5, 0.25)] and not math.isinf(tick["now"])


def test_a_new_mission_hash_starts_the_view_over():
    geometry, _ = geometry_from_missions([])
    live = LiveGame(geometry, "test")
    published = []
    live.publish = lambda kind, payload: published.append((kind, payload))
    live.handle("MISSION_HASH", "mhash=261224-1200A-ONE-GAME,utc=1", 10.0)
    live.handle("NODE_REPORT", "NAME=blue_one,X=1,Y=2,SPD=0,HDG=0", 11.0)
    live.handle("DEPLOY_ALL", "true", 12.0)
    live.handle("MISSION_HASH", "mhash=261224-1200A-ONE-GAME,utc=1", 13.0)    # re-posted: the same game
    assert set(live.boats) == {"blue_one"} and live.deploy_time == 12.0
    live.handle("MISSION_HASH", "mhash=261224-1300B-TWO-GAME,utc=2", 20.0)
    assert live.boats == {} and live.deploy_time is None and live.origin == 20.0
    assert live.mission_hash == "261224-1300B-TWO-GAME" and "a new game" in live.warnings[-1]
    kind, snapshot = published[-1]
    assert kind == "snapshot" and snapshot["boats"] == {} and snapshot["clock"]["mission_hash"] == "261224-1300B-TWO-GAME"
