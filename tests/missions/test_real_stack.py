"""Our launcher and game against the real MOOS-IvP field stack (MOOS-IvP 24.8, the Aquaticus managers,
BHV_RLAgent), every real process in a private network namespace.

They need the real binaries (``REAL_MOOS=DIR`` with DIR/bin and DIR/behaviors, or on PATH with
IVP_BEHAVIOR_DIRS) and ``unshare``; without them they skip and say which is missing.
"""
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import pytest

from moos_missions.launch.antler import SESSIONS_VAR, kill_registered
from moos_missions.launch.launch import render_shoreside, render_vehicle
from moos_missions.launch.realmoos import ALL_APPS, RLAGENT_LIBRARY, locate
from moos_missions.moos.alog import iter_records, read_header
from moos_missions.moos.nsplug import render
from tests import real_stack
from tests.missions.real_scenarios import processes_with

ROOT = Path(__file__).resolve().parents[2]
TEMPLATES = ROOT / "moos_missions" / "missions" / "templates"
PRESETS = ["charles-2025", "wp-2025", "popolopen", "jervis-2023"]


WHY_NOT = real_stack.missing(*ALL_APPS) or (
    "" if locate().behavior_dirs else "%s not found (IVP_BEHAVIOR_DIRS, REAL_MOOS/behaviors)" % RLAGENT_LIBRARY) \
    or real_stack.netns_missing()
needs_real = pytest.mark.skipif(bool(WHY_NOT), reason=WHY_NOT or "-")


def _scenario(name: str, args: dict, timeout: float) -> dict:
    """Run a scenario of real_scenarios.py in a namespace of its own; whatever pAntler sessions it
    started are killed afterwards, even when it timed out or died."""
    registry = tempfile.NamedTemporaryFile("w", prefix="splash_sessions_", delete=False)
    registry.close()
    os.environ[SESSIONS_VAR] = registry.name
    try:
        proc = real_stack.run_in_netns(real_stack.driver("tests.missions.real_scenarios", name, json.dumps(args)),
                                       timeout=timeout)
    finally:
        del os.environ[SESSIONS_VAR]
        kill_registered(registry.name)
    out = real_stack.last_json(proc)
    assert "result" in out, "scenario %s failed: %s\n%s" % (name, out.get("error"), out.get("trace", ""))
    return out["result"]


# ---- the real nsplug renders every template as ours does ------------------------------------------------
def _nsplug_cases(tmp_path):
    veh = render_vehicle(str(tmp_path / "v"), "abe", "blue_one", None, "heuristic:easy", sim=True, warp=4,
                         behavior_dirs="/opt/b", profile="heron", seed=3)
    boat = render_vehicle(str(tmp_path / "b"), "ned", "red_two", "192.168.1.199", "bc:/x/p.npz")
    shore = render_shoreside(str(tmp_path / "s"), "192.168.1.199")
    yield "meta_vehicle.moos", veh.macros
    yield "meta_vehicle.bhv", veh.macros
    yield "meta_vehicle.moos", boat.macros
    yield "meta_vehicle.bhv", boat.macros
    yield "meta_shoreside.moos", shore.macros
    for name in ("sim_vehicle.moos", "sim_shoreside.moos"):
        macros = dict(veh.macros, HOST="127.0.0.1", LOGDIR="/tmp/l", SHORE_PORT="9000", PLAYER="pSplashAgent",
                      SEED="0", DEPLOY_AT="5", GAME_TIME="60", NODES="4", CFXT="x=1,y=2", TAG_INTERVAL="30")
        yield name, macros


@pytest.mark.skipif(locate().which("nsplug") is None, reason="the real nsplug is not here (REAL_MOOS=DIR or PATH)")
def test_real_nsplug_renders_every_template_as_ours(tmp_path):
    nsplug = locate().which("nsplug")
    for i, (template, macros) in enumerate(_nsplug_cases(tmp_path)):
        out = tmp_path / ("real_%d_%s" % (i, template))
        args = [nsplug, str(TEMPLATES / template), str(out), "-f", "-s"] + ["%s=%s" % kv for kv in macros.items()]
        run = subprocess.run(args, capture_output=True, text=True, timeout=30)
        assert run.returncode == 0, (template, run.stdout, run.stderr)
        ours = render(str(TEMPLATES / template), macros, strict=True).text
        assert out.read_text() == ours, template


# ---- every field preset: the files parse, the helm builds every behaviour ---------------------------------
@pytest.fixture(scope="module")
def helm_runs(tmp_path_factory):
    if WHY_NOT:
        pytest.skip(WHY_NOT)
    out = tmp_path_factory.mktemp("presets")
    return out, _scenario("helm_presets", {"outdir": str(out), "fields": PRESETS}, timeout=240)


@needs_real
@pytest.mark.slow
@pytest.mark.parametrize("field_name", PRESETS)
def test_helm_builds_every_behaviour_on_each_preset(helm_runs, field_name):
    out, runs = helm_runs
    run = runs[field_name]
    bhv = next((out / field_name).glob("targ_*.bhv")).read_text()
    names = re.findall(r"^\s*name\s*=\s*(\S+)", bhv, re.M)
    templates = {n for n, block in zip(names, bhv.split("Behavior = ")[1:]) if "templating = spawn" in block}
    assert "MALCONFIG" not in run["states"] and "DRIVE" in run["states"], run
    assert set(names) - templates <= set(run["built"]), (run["built"], names)
    assert not run["errors"], run["errors"]
    log = Path(run["antler_log"]).read_text(errors="replace")
    assert re.search(r"BHV_RLAgent.*SUCCESS", log, re.S), "the helm did not load BHV_RLAgent"
    assert any("CONTROLLED" in m for m in run["modes"]), run["modes"]


# ---- safety --------------------------------------------------------------------------------------------
@needs_real
@pytest.mark.slow
def test_killed_agent_stops_the_boat_within_nostarve(tmp_path):
    r = _scenario("kill", {"outdir": str(tmp_path), "warp": 2}, timeout=300)
    # blue's policy is a runtime file named by its bare path: pSplashAgent loaded it and drove with it
    assert r["policy_model"] and "spec=%s" % r["policy_file"] in r["policy_model"] and r["options"], r
    assert r["moving"] and r["speed_before"] > 0.3, r
    assert r["stop_after"] is not None and r["stop_after"] <= r["nostarve"] + 1.0, r
    # then pDeadManPost hands the boat to DEFEND_E, a mode the .bhv defines, which drives it again
    assert "DEFEND_E" in r["actions"] and any("DEFENDING" in m for m in r["modes_after"]), r
    # preflight under warp 2: ages in MOOS seconds (not -5e9), and uProcessWatch never misses it
    ages = r["preflight_ages"]
    assert ages and all(-1.0 <= a < 600.0 for a in ages.values()) and ages["NAV_X"] < 5.0, ages
    assert r["watch_after_preflight"] and not any("uPreflight" in w for w in r["watch_after_preflight"]), r


@needs_real
@pytest.mark.slow
def test_collision_course_the_real_helm_turns_them_apart(tmp_path):
    r = _scenario("collision", {"outdir": str(tmp_path), "warp": 2}, timeout=300)
    assert r["start_distance"] > 50, r
    assert r["final_distance"] > 20, r                   # they passed each other
    assert r["min_distance"] > 4.0, r                    # without the helm's avoidance they meet head on
    assert r["max_heading_deviation"] > 10.0, r          # the helm, not the command, turned them
    assert r["avoid_spawns"], r                          # pContactMgrV20's alert spawned BHV_AvdColregsV22


# ---- the field day by hand: launch shoreside and boats with the CLI, deploy, stop ----------------------
@needs_real
@pytest.mark.slow
def test_launch_commands_fly_a_single_host_game_and_stop_clean(tmp_path):
    r = _scenario("launch_cli", {"outdir": str(tmp_path), "warp": 2}, timeout=300)
    assert r["acked"] and r["deploy_ok"], r          # pHostInfo + brokers: the shore knows the boat
    assert r["moving"] and r["helm"] == "DRIVE" and "CONTROLLED" in str(r["mode"]), r
    assert not r["left"] and r["stop_s"] < 30, r      # SIGTERM to each launcher stops its whole community


# ---- a whole 2v2 game on the real stack -----------------------------------------------------------------
def _alog_records(logdir: str):
    """(absolute MOOS time, record) of a log, repeated lines once."""
    alog = next(Path(logdir).glob("*.alog"))
    start = read_header(alog).logstart
    seen = set()
    for r in iter_records(alog):
        r = r._replace(value=str(r.value).strip())
        key = (r.time, r.var, r.src, r.value)
        if key not in seen:
            seen.add(key)
            yield start + r.time, r


@needs_real
@pytest.mark.slow
@pytest.mark.timeout(400)
def test_real_stack_game_matches_the_managers(tmp_path):
    run = subprocess.run([sys.executable, "-m", "splash.cli", "mission", "game", "--stack", "real", "--netns",
                          "--blue", "heuristic:hard", "--red", "heuristic:medium", "--warp", "4", "--duration",
                          "300", "--seed", "1", "--logdir", str(tmp_path), "--json"],
                         cwd=str(ROOT), capture_output=True, text=True, timeout=380)
    assert run.returncode == 0, run.stderr[-3000:]
    score = json.loads(run.stdout)
    assert score["stack"] == "real" and set(score["logdirs"]) == {"shoreside", "blue_one", "blue_two", "red_one",
                                                                   "red_two"}
    # the --stack python JSON, key for key
    assert set(score) == {"blue", "red", "duration", "warp", "seed", "blue_policy", "red_policy", "player", "boats",
                          "stack", "logdirs", "wall_s", "cpu_s"}, sorted(score)
    shore = [r for _, r in _alog_records(score["logdirs"]["shoreside"])]
    tags, grabs, captures = defaultdict(int), defaultdict(int), defaultdict(int)
    has_flag = {}
    for r in shore:
        if r.var.startswith("TAG_RESULT_") and r.var != "TAG_RESULT_VERBOSE" and "tagged=" in r.value \
                and "tagged=none" not in r.value:
            tags[dict(p.split("=") for p in r.value.strip().split(","))["team"]] += 1
        elif r.var.startswith("HAS_FLAG_"):
            now = r.value.strip() == "true"
            if now and not has_flag.get(r.var):
                grabs["blue" if "_BLUE_" in r.var else "red"] += 1
            has_flag[r.var] = now
        elif r.var == "CTF_GOAL":
            captures[dict(p.split("=") for p in r.value.strip().split(","))["vteam"]] += 1
    for team in ("blue", "red"):
        assert score[team] == {"tags": tags[team], "grabs": grabs[team], "captures": captures[team]}, (team, score)
    shore_abs = list(_alog_records(score["logdirs"]["shoreside"]))
    deploy = min(t for t, r in shore_abs if r.var == "DEPLOY_ALL" and r.value.strip() == "true")
    pause = max(t for t, r in shore_abs if r.var == "DEPLOY_ALL" and r.value.strip() == "false")
    assert pause - deploy >= 300 - 1, (deploy, pause)
    for name, logdir in score["logdirs"].items():
        recs = list(_alog_records(logdir))
        # no app AWOL while the game runs (the start-up and the shutdown aside)
        awol = [r.value for t, r in recs if r.var == "PROC_WATCH_SUMMARY" and "AWOL" in r.value and deploy < t < pause]
        assert not awol, (name, awol[:3])
        if name != "shoreside":
            states = {r.value.strip() for _, r in recs if r.var == "IVPHELM_STATE"}
            assert "MALCONFIG" not in states and "DRIVE" in states, (name, states)
            assert any(r.var == "POLICY_STATUS" for _, r in recs), "%s logged no POLICY_STATUS" % name
            assert any(r.var == "NAV_SPEED" and float(r.value) > 0.5 for _, r in recs), "%s never moved" % name
    # the safety behaviours engaged in play: pContactMgrV20's CONTACT_CLOSEST_* and alerts reach the helm
    active = [r.value for name in score["logdirs"] if name != "shoreside"
              for _, r in _alog_records(score["logdirs"][name]) if r.var == "IVPHELM_BHV_ACTIVE"]
    assert any("max_spd2" in a for a in active) and any("avdcol_" in a for a in active), sorted(set(active))[:10]
    assert sum(score[t]["tags"] + score[t]["grabs"] for t in ("blue", "red")) > 0, score
    assert os.path.isfile(os.path.join(str(tmp_path), "targ_blue_one.bhv"))


def _comm(pid: int) -> str:
    try:
        with open("/proc/%d/comm" % pid) as f:
            return f.read().strip()
    except OSError:
        return "?"


@needs_real
@pytest.mark.slow
def test_ctrl_c_stops_every_real_process(tmp_path):
    logdir = str(tmp_path / "game")
    proc = subprocess.Popen([sys.executable, "-m", "splash.cli", "mission", "game", "--stack", "real", "--netns",
                             "--warp", "4", "--duration", "600", "--logdir", logdir, "--json"],
                            cwd=str(ROOT), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            # as in a terminal, whatever this test runner inherited (a background job
                            # of a non-interactive shell has SIGINT ignored, and so would the game)
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len([p for p in processes_with(logdir)
                                                   if _comm(p) == "pHelmIvP"]) < 4:
            time.sleep(0.5)
        assert len(processes_with(logdir)) > 20, "the game never came up"
        proc.send_signal(signal.SIGINT)
        started = time.monotonic()
        proc.wait(90)
        took = time.monotonic() - started
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not processes_with(logdir), "left running: %s" % [_comm(p) for p in processes_with(logdir)]
    assert took < 30, took
