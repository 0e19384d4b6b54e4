"""Game-variable parsers against the lines the real game managers wrote (logs/real_ctf_game)."""
import numpy as np
import pytest

from moos_missions.missions import gamevars as gv
from moos_missions.missions.field import FIELDS
from moos_missions.moos.alog_columns import read_columns
from tests.data import REAL_CTF_GAME


def _strings(log_glob, var):
    cols = read_columns(next(REAL_CTF_GAME.glob(log_glob)))
    rows = np.flatnonzero(cols.var[cols.string_rows] == cols.var_code(var))
    return [cols.strings[int(i)] for i in rows]


@pytest.fixture(scope="module")
def red_two():
    cols = read_columns(next(REAL_CTF_GAME.glob("C001_LOG_LUKE_RED_TWO_*/*.alog.gz")))
    by_var = {}
    codes = cols.var[cols.string_rows]
    for k, text in enumerate(cols.strings):
        by_var.setdefault(cols.var_names[codes[k]], []).append(text)
    return by_var


def test_every_node_report_of_the_real_vehicle_log_parses(red_two):
    names = [v for v in red_two if v.startswith("NODE_REPORT")]
    assert {"NODE_REPORT_LOCAL", "NODE_REPORT_BLUE_ONE", "NODE_REPORT_BLUE_TWO", "NODE_REPORT_RED_ONE"} <= set(names)
    for var in names:
        for text in red_two[var]:
            report = gv.parse_node_report(text, var)
            if var.startswith("NODE_REPORT_") and not var.startswith("NODE_REPORT_LOCAL"):
                assert report.name == var[len("NODE_REPORT_"):].lower()   # keyed by subject on a vehicle
    field = FIELDS["popolopen"]()
    xs = np.array([gv.parse_node_report(t).x for t in red_two["NODE_REPORT_LOCAL"]])
    ys = np.array([gv.parse_node_report(t).y for t in red_two["NODE_REPORT_LOCAL"]])
    assert (field.boundary_distance(xs, ys) > -15).all()                  # the boat stayed near the field


def test_node_report_fields():
    line = ("NAME=red_two,X=139.08,Y=34.55,SPD=2.05,HDG=247.03,COG=243.94,DEP=0,LAT=41.35509755,"
            "LON=-74.0534331,TYPE=kayak,COLOR=red,GROUP=red,MODE=MODE@ACTIVE:ATTACKING_EASY:UNTAGGED,"
            "ALLSTOP=clear,INDEX=61,YAW=-2.7406116,TIME=17971659856.11,LENGTH=4 ")
    r = gv.parse_node_report(line)
    assert (r.name, r.x, r.y, r.speed, r.heading, r.group, r.time) == \
        ("red_two", 139.08, 34.55, 2.05, 247.03, "red", 17971659856.11)
    assert r.tagged is False and r.fields["COG"] == "243.94"
    assert gv.parse_node_report("NAME=blue_one,X=20,Y=45,SPD=0,HDG=60,MODE=PARK").tagged is None
    out = gv.format_node_report("blue_one", 20.0, 45.123, 0.0, 60.0, group="blue",
                                mode="MODE@ACTIVE:CONTROLLED:TAGGED", time=17971660619.891, TYPE="kayak")
    assert out == "NAME=blue_one,X=20,Y=45.12,SPD=0,HDG=60,TYPE=kayak,GROUP=blue," \
                  "MODE=MODE@ACTIVE:CONTROLLED:TAGGED,TIME=17971660619.89"
    assert gv.parse_node_report(out).tagged is True
    with pytest.raises(gv.GameVarError, match="NODE_REPORT_RED_ONE: field X='abc' is not a number"):
        gv.parse_node_report("NAME=red_one,X=abc,Y=1,SPD=0,HDG=0", "NODE_REPORT_RED_ONE")
    with pytest.raises(gv.GameVarError, match="field HDG is missing"):
        gv.parse_node_report("NAME=red_one,X=1,Y=1,SPD=0")
    with pytest.raises(gv.GameVarError, match="field NAME is missing"):
        gv.parse_node_report("X=1,Y=1,SPD=0,HDG=0")


def test_flag_summaries_of_the_real_game(red_two):
    shore = _strings("C001_LOG_SHORESIDE_*/*.alog.gz", "FLAG_SUMMARY")
    holders = set()
    for text in shore + red_two["FLAG_SUMMARY"]:
        flags = gv.parse_flag_summary(text)
        assert [f.label for f in flags] == ["red", "blue"]
        assert [(f.x, f.y, f.range) for f in flags] == [(140, 40, 10), (20, 40, 10)]
        holders |= set(gv.flag_holders(flags))
        assert gv.format_flag_summary(flags) == text.strip()        # byte for byte, owner before label
    assert holders == {"blue_one", "blue_two", "red_two"}
    flags = gv.parse_flag_summary("x=140,y=40,width=3,range=10,primary_color=red,type=circle,owner=blue_two,"
                                  "label=red # x=20,y=40,width=3,range=10,primary_color=blue,type=circle,label=blue")
    assert gv.flag_holders(flags) == {"blue_two": "red"}
    with pytest.raises(gv.GameVarError, match="FLAG_SUMMARY: flag 1 has no label"):
        gv.parse_flag_summary("x=1,y=2,label=red # x=3,y=4")


def test_tagged_vehicles_and_booleans_of_the_real_game(red_two):
    seen = set()
    for text in red_two["TAGGED_VEHICLES"]:
        names = gv.parse_names(text)
        assert names == sorted(names)
        assert gv.format_names(names) == text.strip()
        seen |= set(names)
    assert seen == {"blue_one", "blue_two", "red_two"}          # red_one, the defender, never was
    assert gv.parse_names(" ") == []
    for var in ("TAGGED", "HAS_FLAG", "CANTAG", "ONFIELD", "DEPLOY", "AGGRESSIVE"):
        for text in red_two.get(var, []):
            assert gv.parse_bool(text, var) in (True, False)
    assert gv.parse_bool("TRUE") and not gv.parse_bool("false ") and gv.parse_bool(1.0)
    with pytest.raises(gv.GameVarError, match="TAGGED: 'maybe' is not true or false"):
        gv.parse_bool("maybe", "TAGGED")
    with pytest.raises(gv.GameVarError, match="not a comma list"):
        gv.parse_names("a=b")


def test_requests_and_mission_hash_of_the_real_game(red_two):
    for var in ("FLAG_GRAB_REQUEST", "TAG_REQUEST"):
        assert {gv.parse_vname(t, var) for t in red_two[var]} == {"red_two"}
    for text in _strings("C001_LOG_SHORESIDE_*/*.alog.gz", "FLAG_RESET"):
        assert gv.parse_vname(text, "FLAG_RESET") in ("red_one", "red_two", "blue_one", "blue_two", "all")
    assert gv.parse_vname("all") == "all" and gv.format_vname("RED_ONE") == "vname=red_one"
    mhash, utc = gv.parse_mission_hash(red_two["MISSION_HASH"][0])
    assert mhash == "261213-1246Y-RUDE-HUGO" and utc == 1797165980.76
    with pytest.raises(gv.GameVarError, match="FLAG_GRAB_REQUEST: field vname is missing"):
        gv.parse_vname("name=red_two", "FLAG_GRAB_REQUEST")


def test_newer_generation_cantag_summary_and_scores():
    assert gv.parse_cantag_summary("") == {}
    times = gv.parse_cantag_summary("blue_one=1797166100.5,RED_TWO=1797166090")
    assert times == {"blue_one": 1797166100.5, "red_two": 1797166090.0}
    assert gv.parse_cantag_summary(gv.format_cantag_summary(times)) == times
    assert gv.cooldown_from_cantag(None, 100.0, 30.0) == 30.0
    assert gv.cooldown_from_cantag(110.0, 100.0, 30.0) == 20.0     # 10 s to go: 20 of 30 recharged
    assert gv.cooldown_from_cantag(200.0, 100.0, 30.0) == 0.0
    assert gv.cooldown_from_cantag(90.0, 100.0, 30.0) == 30.0
    assert gv.cooldown_from_cantag(105.0, 100.0, 30.0, interval=10.0) == 15.0   # half of 10 s to go
    assert gv.cooldown_from_cantag(100.0, 100.0, 30.0, interval=10.0) == 30.0
    assert gv.parse_number(2.0) == 2.0 and gv.parse_number("3 ") == 3.0
    with pytest.raises(gv.GameVarError, match="CANTAG_SUMMARY: field blue_one='soon' is not a number"):
        gv.parse_cantag_summary("blue_one=soon")
    with pytest.raises(gv.GameVarError, match="BLUE_SCORES: nan is not finite"):
        gv.parse_number(float("nan"), "BLUE_SCORES")


def test_geometry_strings():
    assert gv.parse_pts("pts={ 80,0 : 80,80 : 160,80 : 160,0 }") == [(80, 0), (80, 80), (160, 80), (160, 0)]
    zone = gv.parse_pts("pts={80,0:80,80:160,80:160,0},label=red,edge_color=gray50")
    assert gv.parse_pts(gv.format_pts(zone)) == zone
    assert gv.parse_point("x=140,y=40, color=red, label=red") == (140, 40)
    assert gv.parse_point("58.78,-34.7") == (58.78, -34.7)
    with pytest.raises(gv.GameVarError, match="vertex 1 '80' is not x,y"):
        gv.parse_pts("pts={80,0:80}")
    with pytest.raises(gv.GameVarError, match="not closed"):
        gv.parse_pts("pts={80,0")
    assert gv.format_number(140.0) == "140" and gv.format_number(-0.0) == "0" and gv.format_number(2.05) == "2.05"


def test_tag_verbose_round_trips_nearest_first():
    assert gv.parse_tag_verbose("event=34,src=red_two,ranges=blue_one:14.7#blue_two:9.1") == \
        (34, "red_two", [("blue_two", 9.1), ("blue_one", 14.7)])
    assert gv.parse_tag_verbose("event=7,src=red_two,ranges=") == (7, "red_two", [])
    text = gv.format_tag_verbose(3, "blue_one", [("red_one", 4.25)])
    assert gv.parse_tag_verbose(text) == (3, "blue_one", [("red_one", 4.2)])
    with pytest.raises(gv.GameVarError, match="ranges"):
        gv.parse_tag_verbose("event=7,src=red_two,ranges=blue_one:far")
