"""GameTracker: the game state a vehicle builds from both game-manager generations' variables."""
import math

import pytest

from moos_missions.missions import gamevars as gv
from moos_missions.missions.field import FIELDS
from moos_missions.missions.tracker import GameTracker

PLAYERS = ["red_one", "blue_two", "red_two", "blue_one"]


def _tracker(**kw):
    field = FIELDS["popolopen"]()
    return GameTracker(field, field.sim_config(), "blue_one", PLAYERS, **kw)


def _feed_positions(t, when=0.0, me=(40.0, 50.0), others=None):
    others = others or {"blue_two": (40, 30), "red_one": (120, 50), "red_two": (120, 30)}
    t.handle("NAV_X", me[0], when)
    t.handle("NAV_Y", me[1], when)
    t.handle("NAV_HEADING", 90.0, when)
    for name, (x, y) in others.items():
        t.handle("NODE_REPORT_" + name.upper(),
                 gv.format_node_report(name, x, y, 1.0, 270.0, mode="MODE@ACTIVE:ATTACKING_EASY:UNTAGGED"), when)


def test_required_inputs_and_their_ages():
    t = _tracker()
    assert t.names == ["blue_one", "blue_two", "red_one", "red_two"] and t.slot == 0
    assert t.problems(0.0, 1.0, 2.0)[0] == "NAV_X (never)"
    _feed_positions(t)
    assert t.problems(0.5, 1.0, 2.0) == ["FLAG_SUMMARY (never)"]
    t.handle("FLAG_SUMMARY", "x=140,y=40,label=red # x=20,y=40,label=blue", 0.0)
    assert t.problems(0.5, 1.0, 2.0) == []
    assert t.problems(1.5, 1.0, 2.0) == ["NAV_X (1.5 s)", "NAV_Y (1.5 s)", "NAV_HEADING (1.5 s)"]
    assert t.problems(100.0, 1e9, 2.0)[0] == "NODE_REPORT_BLUE_TWO (100.0 s)"   # FLAG_SUMMARY never ages
    assert t.ages(3.0)["NAV_X"] == 3.0
    assert not t.handle("DEPLOY", "true", 0.0)
    with pytest.raises(gv.GameVarError, match="NAME=red_two is not red_one"):
        t.handle("NODE_REPORT_RED_ONE", gv.format_node_report("red_two", 1, 2, 0, 0), 0.0)


def test_old_generation_tags_flags_cooldown_and_counted_captures():
    t = _tracker(tag_min_interval=10.0)
    _feed_positions(t)
    t.handle("FLAG_SUMMARY", "x=140,y=40,label=red # x=20,y=40,label=blue", 0.0)
    players = {p.name: p for p in t.players(0.0)}
    assert not any(p.tagged or p.has_flag for p in players.values())
    assert all(p.cooldown == 30.0 for p in players.values())
    # the report's MODE says TAGGED until TAGGED_VEHICLES is heard; then TAGGED_VEHICLES rules
    t.handle("NODE_REPORT_RED_TWO", gv.format_node_report("red_two", 120, 30, 1, 270,
                                                          mode="MODE@ACTIVE:ATTACKING_EASY:TAGGED"), 1.0)
    assert t.is_tagged("red_two")
    t.handle("TAGGED_VEHICLES", "blue_two", 1.0)
    assert not t.is_tagged("red_two") and t.is_tagged("blue_two")
    assert not t.handle("TAGGED", "true", 2.0, "pHelmIvP:261:waypt_grab_medium")   # the helm's own
    assert not t.is_tagged("blue_one")
    t.handle("TAGGED", "true", 2.0, "uFldTagManager")   # own TAGGED newer than TAGGED_VEHICLES
    assert t.is_tagged("blue_one")
    t.handle("TAGGED_VEHICLES", "blue_two", 3.0)
    assert not t.is_tagged("blue_one")
    # own cooldown from CANTAG: 0 when it goes false, scaled to full over tag_min_interval
    t.handle("CANTAG", "false", 10.0)
    assert t.players(10.0)[0].cooldown == 0.0 and t.players(15.0)[0].cooldown == 15.0
    t.handle("CANTAG", "true", 20.0)
    assert t.players(20.0)[0].cooldown == 30.0
    # blue_one grabs the red flag, carries it home and lets go within the flag range: a capture
    t.handle("FLAG_SUMMARY", "x=140,y=40,owner=blue_one,label=red # x=20,y=40,label=blue", 30.0)
    assert t.has_flag("blue_one") and not t.teammate_has_flag()
    _feed_positions(t, 40.0, me=(25.0, 42.0))
    t.handle("FLAG_SUMMARY", "x=140,y=40,label=red # x=20,y=40,label=blue", 41.0)
    # red_two grabs the blue flag and is tagged far from its home: no capture
    t.handle("FLAG_SUMMARY", "x=140,y=40,label=red # x=20,y=40,owner=red_two,label=blue", 50.0)
    t.handle("FLAG_SUMMARY", "x=140,y=40,label=red # x=20,y=40,label=blue", 60.0)
    assert t.captures() == {"blue": 1, "red": 0}
    obs = t.observation(61.0)
    assert obs[0, 18] == 1 and obs[0, 19] == 0          # team / opponent score entries
    # the own HAS_FLAG wins when newer than FLAG_SUMMARY
    t.handle("HAS_FLAG", "true", 62.0)
    assert t.has_flag("blue_one")


def test_new_generation_cantag_summary_and_scores():
    t = _tracker(tag_min_interval=10.0)
    _feed_positions(t)
    t.handle("FLAG_SUMMARY", "x=140,y=40,label=red # x=20,y=40,label=blue", 0.0)
    t.handle("CANTAG_SUMMARY", "red_one=105,blue_one=102", 100.0)
    cooldown = {p.name: p.cooldown for p in t.players(100.0)}
    assert cooldown == {"blue_one": 24.0, "blue_two": 30.0, "red_one": 15.0, "red_two": 30.0}
    t.handle("BLUE_SCORES", 2.0, 100.0)
    t.handle("RED_SCORES", "1", 100.0)
    assert t.captures() == {"blue": 2, "red": 1}
    obs = t.observation(100.0)
    assert obs[0, 16] == 24.0 and obs[0, 18] == 2 and obs[0, 19] == 1
    assert math.isclose(obs[2, 16], 15.0)                # red_one's own row


def test_players_not_heard_from_are_named():
    t = _tracker()
    t.handle("NAV_X", 1.0, 0.0)
    with pytest.raises(ValueError, match="no NAV_Y, NAV_HEADING yet"):
        t.players(0.0)
    with pytest.raises(ValueError, match="expected 2 blue and 2 red"):
        field = FIELDS["popolopen"]()
        GameTracker(field, field.sim_config(), "blue_one", ["blue_one", "blue_two", "red_one"])


def test_replaying_a_real_vehicle_log_counts_the_two_blue_captures():
    """red_two's log of the real game (old generation: no score variables) fed in time order: the
    captures counted from FLAG_SUMMARY are the game's two, both by blue (README of the logs)."""
    import numpy as np
    from moos_missions.moos.alog_columns import read_columns
    from tests.data import REAL_CTF_GAME
    cols = read_columns(next(REAL_CTF_GAME.glob("C001_LOG_LUKE_RED_TWO_*/*.alog.gz"))).sorted_by_time()
    field = FIELDS["popolopen"]()
    t = GameTracker(field, field.sim_config(), "red_two", PLAYERS, tag_min_interval=10.0)
    codes = {cols.var_code(v): v for v in t.variables if cols.var_code(v) >= 0}
    text_index = np.cumsum(~cols.is_double) - 1
    tagged_seen = set()
    for r in np.flatnonzero(np.isin(cols.var, list(codes))):
        value = float(cols.double[r]) if cols.is_double[r] else cols.strings[int(text_index[r])]
        t.handle(codes[int(cols.var[r])], value, float(cols.time[r]), cols.src_names[int(cols.src[r])])
        if t.tagged_vehicles:
            tagged_seen |= t.tagged_vehicles
    assert t.captures() == {"blue": 2, "red": 0}
    assert tagged_seen == {"blue_one", "blue_two", "red_two"}
    assert t.problems(float(cols.time.max()), 1.5, 3.0) == []
    obs = t.observation(float(cols.time.max()))
    assert obs.shape == (4, 41) and obs[3, 18] == 0 and obs[3, 19] == 2   # red_two: 0 for us, 2 for them
