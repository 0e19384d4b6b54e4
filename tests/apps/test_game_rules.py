"""The game managers' rules against the real 2v2 game (logs/real_ctf_game): same requests, same replies.

The real managers answer at their own ticks (the shoreside's TAGGED_VEHICLES times, about 4 Hz) with
the node reports and requests that have reached them over pShare; the log keeps posting times, not
arrival times, so the replay assumes one bridge latency (0.25 s MOOS) for every vehicle message.
"""
from typing import Dict, List

import pytest

from moos_missions.apps.game_rules import Flag, FlagRules, TagRules, inside
from moos_missions.missions.gamevars import parse_pts
from moos_missions.moos.alog import iter_records
from tests.data import REAL_CTF_GAME

LATENCY = 0.25
RED_ZONE = "pts={80,0:80,80:160,80:160,0}"
BLUE_ZONE = "pts={0,0:0,80:80,80:80,0}"


def kv(text: str) -> Dict[str, str]:
    return dict(part.split("=", 1) for part in text.split(",") if "=" in part)


@pytest.fixture(scope="module")
def shore() -> List:
    path = next(REAL_CTF_GAME.glob("C001_LOG_SHORESIDE*/*.alog.gz"))
    seen, records = set(), []
    for r in iter_records(path):  # pLogger's wildcard duplicates removed (README §6.1)
        key = (r.time, r.var, r.src, r.value)
        if key not in seen:
            seen.add(key)
            records.append(r)
    records.sort(key=lambda r: r.time)
    return records


def test_zones_and_formats():
    red = parse_pts(RED_ZONE)
    assert inside(red, 80, 40) and inside(red, 120, 80) and not inside(red, 79.9, 40)
    rot = [(0, 0), (10, 10), (0, 20), (-10, 10)]  # a rotated square
    assert inside(rot, 0, 10) and not inside(rot, 9, 1)
    flags = FlagRules([Flag("red", 140, 40), Flag("blue", 20, 40)])
    assert flags.summary() == ("x=140,y=40,width=3,range=10,primary_color=red,type=circle,label=red # "
                               "x=20,y=40,width=3,range=10,primary_color=blue,type=circle,label=blue")
    flags.flags[0].owner = "blue_two"
    assert "type=circle,owner=blue_two,label=red #" in flags.summary()


def test_tag_replies_match_the_real_tag_manager(shore):
    ticks = sorted({r.time for r in shore if r.var == "TAGGED_VEHICLES"})
    inputs = [r for r in shore if r.var in ("NODE_REPORT", "TAG_REQUEST", "UNTAG_REQUEST")]
    logged = {int(kv(r.value)["event"]): (r.var, r.value) for r in shore
              if r.var.startswith("TAG_RESULT_") and r.var != "TAG_RESULT_VERBOSE"}
    rules = TagRules({"red": parse_pts(RED_ZONE), "blue": parse_pts(BLUE_ZONE)}, tag_min_interval=10)
    ours, i = {}, 0
    for t in ticks:
        requests = []
        while i < len(inputs) and inputs[i].time + LATENCY <= t:
            r = inputs[i]
            i += 1
            if r.var == "NODE_REPORT":
                rules.node_report(r.value)
            elif r.var == "UNTAG_REQUEST":
                rules.untag(kv(r.value)["vname"], t)
            else:
                requests.append(kv(r.value)["vname"])
        for vname in requests:  # answered after the tick's mail, untags included
            for var, value in rules.request(vname, t):
                if var.startswith("TAG_RESULT_") and var != "TAG_RESULT_VERBOSE":
                    ours[int(kv(value)["event"])] = (var, value)
        rules.tick(t)
    # every request from a known vehicle counts an event, as in the real manager
    assert max(ours) == max(logged)
    same = sum(ours.get(e) == reply for e, reply in logged.items())
    assert same / len(logged) >= 0.96, "%d of %d replies equal" % (same, len(logged))
    real_tags = [e for e, (_, v) in logged.items() if "tagged=" in v and not v.endswith("=none")]
    assert len(real_tags) == 18
    assert sum(ours.get(e) == logged[e] for e in real_tags) >= 12


def test_flag_replies_match_the_real_flag_manager(shore):
    rules = FlagRules([Flag("red", 140, 40), Flag("blue", 20, 40)])
    rules.startup()
    wanted = ("FLAG_GRAB_REPORT", "CTF_GOAL", "UNTAG_REQUEST")
    logged = [(r.var, r.value) for r in shore if r.var in wanted or r.var.startswith("HAS_FLAG_")]
    local = ("TAGGED_VEHICLES", "FLAG_RESET")  # shoreside mail: no bridge latency
    inputs = sorted(((r.time + (0.1 if r.var in local else 0.1), r) for r in shore
                     if r.var in ("NODE_REPORT", "FLAG_GRAB_REQUEST") + local), key=lambda p: p[0])
    keep = lambda posts: [(v, x) for v, x in posts if v in wanted or v.startswith("HAS_FLAG_")]  # noqa: E731
    ours, untags, i, tick = [], [], 0, 0.0
    while i < len(inputs):
        tick += 0.5
        while i < len(inputs) and inputs[i][0] <= tick:
            r = inputs[i][1]
            i += 1
            if r.var == "NODE_REPORT":
                rules.node_report(r.value)
            elif r.var == "TAGGED_VEHICLES":
                rules.tagged_vehicles(r.value)
            elif r.var == "FLAG_RESET" and r.src == "uFldTagManager":
                ours += keep(rules.reset(r.value))
            elif r.var == "FLAG_GRAB_REQUEST":
                ours += keep(rules.grab(kv(r.value)["vname"], ""))
        posts = rules.tick(tick)
        ours += keep(posts)
        untags += [(x, tick) for v, x in posts if v == "UNTAG_REQUEST"]
    strip = lambda seq: [(v, x.split(",time=")[0]) for v, x in seq]  # noqa: E731
    # the first grab report of the game was never logged (README §6.2): compare without it
    ours_reports = [x for v, x in ours if v == "FLAG_GRAB_REPORT"]
    assert ours_reports[1:] == [x for v, x in logged if v == "FLAG_GRAB_REPORT"]
    assert [x for v, x in strip(ours) if v == "CTF_GOAL"] == ["vname=BLUE_ONE,vteam=blue,flag=red"] * 2
    assert [(v, x) for v, x in ours if v.startswith("HAS_FLAG_")] == \
        [(v, x) for v, x in logged if v.startswith("HAS_FLAG_")]
    # untag at home: the same vehicles at the same moments (within one flag-manager tick or two)
    real = [(r.value, r.time) for r in shore if r.var == "UNTAG_REQUEST"][::2]
    found = sum(any(x == name and abs(t - when) <= 1.0 for x, t in untags[::2]) for name, when in real)
    assert len(real) == 16 and found >= 14, "%d of %d untags found" % (found, len(real))
    assert rules.scores == {"blue": 2, "red": 0} and rules.grabs == {"blue": 3, "red": 2}  # README: 5 grabs, 2 captures


def test_manager_formats_round_trip_through_the_parsers():
    from moos_missions.missions import gamevars as gv
    line = gv.format_tag_result(9, "red_two", "red", tagged="blue_two")
    assert line == "event=9,src=red_two,team=red,tagged=blue_two"
    assert gv.parse_tag_result(line) == gv.TagResult(9, "red_two", "red", "blue_two", "")
    assert gv.parse_tag_result(gv.format_tag_result(8, "red_two", "red", rejected="selftagged")).rejected == "selftagged"
    assert gv.format_tag_verbose(34, "red_two", [("blue_one", 14.66), ("blue_two", 9.1)]) == \
        "event=34,src=red_two,ranges=blue_one:14.7#blue_two:9.1"
    assert gv.format_tag_release("red_two", 95.18187) == "vname=red_two,time=95.18187"
    assert gv.format_grab_report(reason="no one in range") == "Nothing grabbed - no one in range"
    goal = gv.format_goal("blue_one", "blue", "red", 17971660282.764)
    assert goal == "vname=BLUE_ONE,vteam=blue,flag=red,time=17971660282.76"
    assert gv.parse_goal(goal) == gv.Goal("blue_one", "blue", "red", 17971660282.76)
    with pytest.raises(ValueError):
        gv.format_tag_result(1, "a", "red")
