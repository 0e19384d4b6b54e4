"""A short simulated 2v2 MOOS game over TCP (warp 10): every community logged, the shoreside's events
agree with the vehicles' logs and with the printed score."""
import json
import re
from collections import defaultdict
from pathlib import Path

import pytest
from click.testing import CliRunner

from moos_missions.apps.game_rules import Flag, FlagRules, TagRules
from moos_missions.missions.game import render_missions
from moos_missions.moos.alog import iter_records, read_header
from moos_missions.moos.mission import MissionFile
from splash.cli import main as splash_main

LOG_NAME = re.compile(r"^LOG_(SHORESIDE|[A-Z]+_(BLUE|RED)_(ONE|TWO))_\d{1,2}_\d{1,2}_\d{4}_____\d\d_\d\d_\d\d$")


def _records(logdir: str):
    alog = next(Path(logdir).glob("*.alog"))
    start = read_header(alog).logstart
    return start, list(iter_records(alog))


def test_missions_render_with_the_field_and_ports(tmp_path):
    missions, boats = render_missions(str(tmp_path), "heuristic:easy", "noop", 10.0, 60.0, 3)
    assert sorted(missions) == ["blue_one", "blue_two", "red_one", "red_two", "shoreside"]
    assert boats == {"blue_one": "abe", "blue_two": "ben", "red_one": "cal", "red_two": "deb"}
    ports = {port for _, port in missions.values()}
    assert len(ports) == 5
    shore = MissionFile.read(missions["shoreside"][0], strict=True)
    assert shore.process_config("uFldTagManager")["zone_one"] == "pts={80,0:80,80:160,80:160,0}"
    vehicle = MissionFile.read(missions["red_two"][0], strict=True)
    assert vehicle.value("Community") == "red_two"
    assert vehicle.process_config("pLogger")["File"] == "LOG_DEB_RED_TWO"
    assert vehicle.process_config("pHelmSplash")["own_flag"] == "x=140,y=40"
    assert vehicle.process_config("uFldNodeBroker")["try_shore_host"] == \
        "pshare_route=127.0.0.1:%d" % missions["shoreside"][1]


def test_a_team_may_give_one_policy_per_boat(tmp_path):
    """--blue a,b: blue_one flies a, blue_two b (role order, as `splash sim play` and an RL run's
    per-agent files); a wrong count is refused by name before anything runs."""
    missions, _ = render_missions(str(tmp_path), "option:attack, option:guard", "noop", 10.0, 60.0, 3)
    policy = {role: MissionFile.read(missions[role][0], strict=True).process_config("pSplashAgent")["policy"]
              for role in ("blue_one", "blue_two", "red_one", "red_two")}
    assert policy == {"blue_one": "option:attack", "blue_two": "option:guard", "red_one": "noop", "red_two": "noop"}
    res = CliRunner().invoke(splash_main, ["mission", "game", "--blue", "noop,noop,noop", "--logdir", str(tmp_path)])
    assert res.exit_code == 2 and "--blue: 3 policies given for a team of 2" in res.output, res.output


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_short_game_logs_agree(tmp_path):
    result = CliRunner().invoke(splash_main, [
        "mission", "game", "--blue", "heuristic:hard", "--red", "heuristic:easy", "--warp", "10",
        "--duration", "120", "--logdir", str(tmp_path), "--seed", "1", "--json"])
    assert result.exit_code == 0, result.output
    score = json.loads(result.output)
    assert score["warp"] == 10 and score["duration"] == 120 and score["stack"] == "python"
    assert set(score["logdirs"]) == {"shoreside", "blue_one", "blue_two", "red_one", "red_two"}
    logs = {}
    for name, logdir in score["logdirs"].items():
        assert LOG_NAME.match(Path(logdir).name), logdir
        assert list(Path(logdir).glob("*._moos")), "no mission copy in %s" % logdir
        logs[name] = _records(logdir)
    # one mission hash in every community's log (bridged from the shore)
    hashes = {name: {r.value.split(",")[0] for r in recs if r.var == "MISSION_HASH"}
              for name, (_, recs) in logs.items()}
    assert all(len(h) == 1 for h in hashes.values()) and len(set.union(*hashes.values())) == 1, hashes

    shore_start, shore = logs["shoreside"]
    # the printed score is the shoreside log's: tags by TAG_RESULT, grabs by HAS_FLAG, captures by CTF_GOAL
    tags, grabs, captures = defaultdict(int), defaultdict(int), defaultdict(int)
    for r in shore:
        if r.var.startswith("TAG_RESULT_") and r.var != "TAG_RESULT_VERBOSE" and "tagged=" in r.value \
                and not r.value.endswith("tagged=none"):
            tags[dict(p.split("=") for p in r.value.split(","))["team"]] += 1
        elif r.var.startswith("HAS_FLAG_") and r.value == "true":
            grabs["blue" if "_BLUE_" in r.var else "red"] += 1
        elif r.var == "CTF_GOAL":
            captures[dict(p.split("=") for p in r.value.split(","))["vteam"]] += 1
    for team in ("blue", "red"):
        assert score[team] == {"tags": tags[team], "grabs": grabs[team], "captures": captures[team]}
    # the deploy reached every vehicle, every vehicle's reports reached the shore, and node reports
    # of the others reached every vehicle, renamed by source
    shore_reports = {r.value for r in shore if r.var == "NODE_REPORT"}
    for name, (start, recs) in logs.items():
        if name == "shoreside":
            continue
        assert any(r.var == "DEPLOY" and r.value == "true" for r in recs), name
        local = [r.value for r in recs if r.var == "NODE_REPORT_LOCAL"]
        assert sum(v in shore_reports for v in local) >= 0.5 * len(local), name
        seen = {r.var for r in recs if r.var.startswith("NODE_REPORT_") and r.src == "pNodeReportParse"}
        assert seen == {"NODE_REPORT_" + o.upper() for o in score["logdirs"] if o not in ("shoreside", name)}
        assert any(r.var == "RLA_SPEED" for r in recs), name
        # what the shore told this vehicle (TAGGED_<V>, HAS_FLAG_<V>) is in its log as TAGGED / HAS_FLAG,
        # at the same absolute time (bridged mail keeps its time)
        for qvar, var in (("TAGGED_" + name.upper(), "TAGGED"), ("HAS_FLAG_" + name.upper(), "HAS_FLAG")):
            sent = [(round(shore_start + r.time, 3), r.value) for r in shore if r.var == qvar]
            got = {(round(start + r.time, 3), r.value) for r in recs if r.var == var}
            assert all(s in got for s in sent), (name, qvar, sent, sorted(got))


def test_rules_count_tags_grabs_and_captures_per_team():
    tag = TagRules({"red": [(80, 0), (80, 80), (160, 80), (160, 0)], "blue": [(0, 0), (0, 80), (80, 80), (80, 0)]})
    tag.node_report("NAME=red_one,X=100,Y=40,SPD=0,HDG=0,GROUP=red")
    tag.node_report("NAME=blue_one,X=105,Y=40,SPD=0,HDG=0,GROUP=blue")
    posts = tag.request("red_one", 100.0)
    assert ("TAG_RESULT_RED_ONE", "event=1,src=red_one,team=red,tagged=blue_one") in posts
    assert ("TAGGED_BLUE_ONE", "true") in posts and tag.tags == {"red": 1}
    assert ("CANTAG_SUMMARY", "red_one=110.00") in posts  # the newer generation: when it may tag again
    assert tag.request("red_one", 105.0)[-1] == ("TAG_RESULT_RED_ONE", "event=2,src=red_one,team=red,rejected=freq")
    tag.node_report("NAME=blue_one,X=170,Y=40,SPD=0,HDG=0,GROUP=blue")  # untagged off the field: boundary tag
    tag.untag("blue_one", 107.0)
    boundary = tag.tick(108.0)
    assert ("TAGGED_BLUE_ONE", "true") in boundary and ("ONFIELD_BLUE_ONE", "false") in boundary
    assert tag.tags == {"red": 1}  # a boundary tag is nobody's
    flags = FlagRules([Flag("red", 140, 40), Flag("blue", 20, 40)])
    assert ("BLUE_SCORES", 0.0) in flags.startup()
    flags.node_report("NAME=blue_one,X=135,Y=40,SPD=0,HDG=0,GROUP=blue")
    assert flags.grab("blue_one", "red_one")[-1] == ("FLAG_GRAB_REPORT", "Nothing grabbed - invalid_vehicle_name")
    assert flags.grab("blue_one", "blue_one")[-1] == ("FLAG_GRAB_REPORT", "grabbed=red")
    flags.node_report("NAME=blue_one,X=25,Y=40,SPD=0,HDG=0,GROUP=blue")
    posts = flags.tick(200.0)
    assert ("CTF_GOAL", "vname=BLUE_ONE,vteam=blue,flag=red,time=200.00") in posts
    assert ("BLUE_SCORES", 1.0) in posts and flags.scores == {"red": 0, "blue": 1} and flags.grabs == {"blue": 1}


@pytest.mark.slow
@pytest.mark.timeout(90)
@pytest.mark.parametrize("how", ["ctrl-c", "sigterm-to-the-group"])
def test_ctrl_c_leaves_nothing_running(tmp_path, how):
    """Ctrl-C, or SIGTERM to the whole process group as `timeout` sends it (the communities got it
    too and had hung the game in its clean-up), stop the game and every community."""
    import os
    import signal
    import subprocess
    import sys
    import time

    # started as a shell starts it: SIGINT at its default, whatever an earlier test left in this
    # process (an ignored SIGINT is inherited through exec and Python then never raises Ctrl-C)
    proc = subprocess.Popen([sys.executable, "-m", "splash.cli", "mission", "game", "--duration", "300",
                             "--logdir", str(tmp_path)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL), start_new_session=True)
    try:
        deadline = time.monotonic() + 30
        while not list(tmp_path.glob("LOG_SHORESIDE_*")) and time.monotonic() < deadline:
            time.sleep(0.2)  # every community has started once the shoreside logs
        kids = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True).stdout.split()
        assert len(kids) >= 5
        if how == "ctrl-c":
            proc.send_signal(signal.SIGINT)
        else:
            os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    deadline = time.monotonic() + 10
    while any(os.path.exists("/proc/%s" % k) for k in kids) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not [k for k in kids if os.path.exists("/proc/%s" % k)]
