"""Scenarios on the real MOOS-IvP stack, run by tests/missions/test_real_stack.py in a private network
namespace (``python -m tests.missions.real_scenarios NAME JSON``): each starts real communities under
pAntler from our templates, watches them with our own MOOS clients (the clients must share the
DBs' namespace, hence a process of their own), stops everything, and prints one JSON line of what it
measured for the test to judge.
"""
import json
import math
import os
import sys
import threading
import time
from typing import Any, Dict, List, Optional, Tuple

from moos_missions.launch import netns
from moos_missions.launch.antler import Antler
from moos_missions.launch.launch import ROLES, render_vehicle
from moos_missions.launch.preflight import read_vars
from moos_missions.launch.realmoos import locate
from moos_missions.missions.real_game import DEPLOY_POSTS, RealStack, render_real_missions
from moos_missions.moos import pymoos


class Probe:
    """Our client in one community's MOOSDB, recording (MOOS time, var, value) of what it registers."""

    def __init__(self, port: int, name: str, names: List[str]) -> None:
        self.names = names
        self.records: List[Tuple[float, str, Any]] = []
        self.lock = threading.Lock()
        self.comms = pymoos.comms()
        self.comms.set_on_connect_callback(self._on_connect)
        self.comms.set_on_mail_callback(self._on_mail)
        self.comms.run("localhost", port, name)
        if not self.comms.wait_until_connected(30000):
            raise RuntimeError("no MOOSDB on port %d" % port)

    def _on_connect(self) -> bool:
        for name in self.names:
            self.comms.register(name, 0)
        return True

    def _on_mail(self) -> bool:
        for msg in self.comms.fetch():
            value = msg.double() if msg.is_double() else msg.string()
            with self.lock:
                self.records.append((msg.time(), msg.key(), value))
        return True

    def values(self, var: str, since: float = -math.inf) -> List[Tuple[float, Any]]:
        with self.lock:
            return [(t, v) for t, k, v in self.records if k == var and t >= since]

    def latest(self, var: str) -> Optional[Any]:
        found = self.values(var)
        return found[-1][1] if found else None

    def post(self, var: str, value: Any) -> None:
        self.comms.notify(var, value)

    def close(self) -> None:
        self.comms.close(True)


def processes_with(text: str) -> List[int]:
    """PIDs whose command line contains ``text`` (a game's log directory: what it started)."""
    found = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open("/proc/%s/cmdline" % pid, "rb") as f:
                if text.encode() in f.read():
                    found.append(int(pid))
        except OSError:
            continue
    return found


def wait_for(predicate, limit: float, step: float = 0.1) -> bool:
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step)
    return predicate()


HELM_VARS = ["IVPHELM_STATE", "IVPHELM_BHV_ACTIVE", "IVPHELM_BHV_RUNNING", "IVPHELM_BHV_IDLE",
             "IVPHELM_LIFE_EVENT", "BHV_ERROR", "IVPHELM_BHVSET_WARNING", "PROC_WATCH_SUMMARY",
             "DESIRED_SPEED", "DESIRED_HEADING", "MODE"]


def helm_presets(args: Dict[str, Any]) -> Dict[str, Any]:
    """One vehicle per field preset, all at once (distinct roles, so distinct ports), deployed by hand:
    the helm's state and the behaviours it built."""
    out, warp = args["outdir"], 2.0
    real = locate()
    roles = ["blue_one", "blue_two", "red_one", "red_two"]
    antlers, probes, result = {}, {}, {}
    env = real.environment()
    try:
        for field_name, role, boat in zip(args["fields"], roles, ("abe", "ben", "cal", "deb")):
            folder = os.path.join(out, field_name)
            r = render_vehicle(folder, boat, role, "localhost", "heuristic:easy", sim=True, warp=warp,
                               field_name=field_name, logpath=folder, players=",".join(roles),
                               behavior_dirs=":".join(real.behavior_dirs))
            antlers[field_name] = Antler(r.command[-1], env=env, log=os.path.join(folder, "antler.log")).start()
        for field_name, role in zip(args["fields"], roles):
            probes[field_name] = Probe(ROLES[role], "uSplashProbe", HELM_VARS)
        wait_for(lambda: all(p.latest("IVPHELM_STATE") for p in probes.values()), 40.0)
        for p in probes.values():
            for var, value in (("DEPLOY", "true"), ("MOOS_MANUAL_OVERRIDE", "false"), ("ACTION", "CONTROL")):
                p.post(var, value)
        time.sleep(8.0 / warp + 2.0)
        for field_name, p in probes.items():
            built = set()
            for var in ("IVPHELM_BHV_ACTIVE", "IVPHELM_BHV_RUNNING", "IVPHELM_BHV_IDLE"):
                for _, value in p.values(var):
                    built.update(b.split("(")[0].strip() for b in str(value).split(",") if b.strip())
            result[field_name] = {
                "states": sorted({str(v) for _, v in p.values("IVPHELM_STATE")}),
                "built": sorted(built - {""}),
                "errors": [str(v) for _, v in p.values("BHV_ERROR")],
                "warnings": [str(v) for _, v in p.values("IVPHELM_BHVSET_WARNING")],
                "modes": sorted({str(v) for _, v in p.values("MODE")}),
                "antler_log": antlers[field_name].log}
    finally:
        for p in probes.values():
            p.close()
        for a in antlers.values():
            a.stop()
    return result


def _game_stack(args: Dict[str, Any], players: bool, start: Optional[Dict[str, str]] = None):
    warp = float(args.get("warp", 4.0))
    missions, boats = render_real_missions(args["outdir"], args.get("blue", "heuristic:hard"),
                                           args.get("red", "heuristic:hard"), warp, int(args.get("seed", 0)),
                                           int(args.get("team_size", 1)), players=players, start=start)
    return RealStack(missions, list(boats), warp), missions, warp


def options_policy_file(outdir: str, team_size: int, field_name: str = "popolopen") -> str:
    """A runtime options-policy file (random weights) for the game's field and team size: blue's
    policy, passed to pSplashAgent as a bare path as the README does."""
    import numpy as np
    from moos_missions.missions.field import FIELDS
    from splash import runtime
    from splash.options import OPTIONS
    cfg = FIELDS[field_name]().sim_config(team_size=team_size, profile="heron")
    rng = np.random.default_rng(0)
    layers = [(rng.normal(0, 0.3, (cfg.obs_dim, 16)), rng.normal(0, 0.1, 16)),
              (rng.normal(0, 0.3, (16, len(OPTIONS))), rng.normal(0, 0.1, len(OPTIONS)))]
    path = os.path.join(outdir, "options_bc.npz")
    runtime.save_model(path, "options_policy", layers, ["tanh"], runtime.obs_layout(cfg), {"test": True})
    return path


def kill(args: Dict[str, Any]) -> Dict[str, Any]:
    """A 1v1 game, blue driven by an options-policy runtime file given as a bare path; SIGKILL its
    pSplashAgent while it drives: when does its helm post DESIRED_SPEED 0, and what drives the boat
    after the dead-man's ACTION?"""
    os.makedirs(args["outdir"], exist_ok=True)
    args = dict(args, blue=options_policy_file(args["outdir"], int(args.get("team_size", 1))))
    stack, missions, warp = _game_stack(args, players=True)
    with stack:
        probe = Probe(missions["blue_one"][1], "uSplashProbe", ["DESIRED_SPEED", "MODE", "ACTION", "RLA_SPEED",
                                                                 "POLICY_HEARTBEAT", "PROC_WATCH_SUMMARY",
                                                                 "POLICY_MODEL", "SPLASH_OPTION"])
        try:
            stack.wait_nodes(120.0)
            stack.watcher.post(DEPLOY_POSTS)
            moving = wait_for(lambda: (probe.latest("DESIRED_SPEED") or 0) > 0.3, 60.0)
            # the backseat preflight on the warped vehicle DB: ages in MOOS s, and no AWOL once it has gone
            values = read_vars("localhost", missions["blue_one"][1], wait=1.0, pymoos=pymoos, warp=warp)
            ages = {k: age for k, (_, age) in values.items()}
            t_preflight = pymoos.time()
            stack.sleep_moos(16.0)
            watch = [str(probe.latest("PROC_WATCH_SUMMARY"))] + \
                [str(v) for _, v in probe.values("PROC_WATCH_SUMMARY", since=t_preflight)]
            agent = stack.antlers["blue_one"].find("pSplashAgent")
            before = probe.latest("DESIRED_SPEED")
            t_kill = pymoos.time()
            os.kill(agent, 9)
            stack.sleep_moos(12.0)
            after = probe.values("DESIRED_SPEED", since=t_kill)
            stopped = [t for t, v in after if float(v) == 0.0]
            modes = [str(v) for t, v in probe.values("MODE", since=t_kill)]
            last_beat = probe.values("POLICY_HEARTBEAT")
            return {"moving": moving, "speed_before": before, "killed_pid": agent,
                    "stop_after": (stopped[0] - t_kill) if stopped else None,
                    "last_heartbeat_before_kill": (t_kill - last_beat[-1][0]) if last_beat else None,
                    "moved_again": any(float(v) > 0 for t, v in after if stopped and t > stopped[0]),
                    "actions": sorted({str(v) for _, v in probe.values("ACTION", since=t_kill)}),
                    "modes_after": sorted(set(modes)), "nostarve": 2.0,
                    "preflight_ages": ages, "watch_after_preflight": sorted(set(watch)),
                    "policy_model": probe.latest("POLICY_MODEL"), "policy_file": args["blue"],
                    "options": sorted({str(v) for _, v in probe.values("SPLASH_OPTION")})}
        finally:
            probe.close()


def collision(args: Dict[str, Any]) -> Dict[str, Any]:
    """Two blue boats head-on along y=60 of popolopen, driven through BHV_RLAgent straight at each
    other (RLA_* at 4 Hz from this process, no pSplashAgent): their closest approach, and how far
    the real helm's heading departed from the commanded one."""
    start = {"blue_one": "x=8,y=60,heading=90", "blue_two": "x=72,y=60,heading=270"}
    args = dict(args, team_size=2)
    stack, missions, warp = _game_stack(args, players=False, start=start)
    # 2 a side: the red pair sits in its own half, out of the way
    with stack:
        probes = {r: Probe(missions[r][1], "uSplashProbe", ["NAV_X", "NAV_Y", "DESIRED_HEADING", "IVPHELM_LIFE_EVENT",
                                                             "CONTACT_CLOSEST_RANGE", "IVPHELM_STATE", "DESIRED_SPEED"])
                  for r in ("blue_one", "blue_two")}
        try:
            stack.wait_nodes(120.0)
            commands = {"blue_one": 90.0, "blue_two": 270.0}
            for r, p in probes.items():
                p.post("ACTION", "CONTROL")
            stack.watcher.post(DEPLOY_POSTS)
            t0 = pymoos.time()
            track: List[Tuple[float, float]] = []
            deviation = 0.0
            close_speeds: List[float] = []   # the helm's DESIRED_SPEED while the other is within 20 m
            # until they have passed each other and opened 20 m again (or 90 MOOS s)
            while pymoos.time() - t0 < 90.0 and not (track and track[-1][1] > 20.0
                                                     and track[-1][1] > min(d for _, d in track) + 10.0):
                for r, p in probes.items():
                    p.post("RLA_SPEED", 1.5)
                    p.post("RLA_HEADING", commands[r])
                a, b = probes["blue_one"], probes["blue_two"]
                if all(p.latest("NAV_X") is not None for p in (a, b)):
                    track.append((pymoos.time() - t0, math.hypot(a.latest("NAV_X") - b.latest("NAV_X"),
                                                                 a.latest("NAV_Y") - b.latest("NAV_Y"))))
                if track and track[-1][1] < 20.0:
                    close_speeds += [float(p.latest("DESIRED_SPEED")) for p in probes.values()
                                     if p.latest("DESIRED_SPEED") is not None]
                for r, p in probes.items():
                    h = p.latest("DESIRED_HEADING")
                    if h is not None and p.latest("NAV_X") is not None and 15 < p.latest("NAV_X") < 65:
                        deviation = max(deviation, abs((float(h) - commands[r] + 180) % 360 - 180))
                stack.check()
                time.sleep(0.25 / warp)
            spawned = sorted({str(v) for p in probes.values() for _, v in p.values("IVPHELM_LIFE_EVENT")
                              if "event=spawn" in str(v) and "BHV_AvdColregsV22" in str(v)})
            samples = []
            for t, d in track:
                if not samples or t - samples[-1][0] >= 2.0:
                    samples.append((round(t, 1), round(d, 1)))
            return {"min_distance": min(d for _, d in track) if track else None, "track": samples,
                    "headings": {r: sorted({round(float(v)) for _, v in p.values("DESIRED_HEADING")})
                                 for r, p in probes.items()},
                    "start_distance": track[0][1] if track else None,
                    "final_distance": track[-1][1] if track else None,
                    "max_heading_deviation": deviation, "avoid_spawns": spawned, "took": pymoos.time() - t0,
                    "close_speeds": sorted(set(round(v, 2) for v in close_speeds)),
                    "closest_range_seen": min((float(v) for p in probes.values()
                                               for _, v in p.values("CONTACT_CLOSEST_RANGE")), default=None)}
        finally:
            for p in probes.values():
                p.close()


def launch_cli(args: Dict[str, Any]) -> Dict[str, Any]:
    """The field day by hand on one machine: `splash mission launch shoreside --sim` and one
    `launch vehicle --sim` per player (real pAntler), `splash mission deploy`, then SIGTERM to each
    launcher: did the boats drive, and is anything left?"""
    import signal
    import subprocess
    out, warp = args["outdir"], float(args.get("warp", 2.0))
    splash = [sys.executable, "-m", "splash.cli", "mission"]
    common = ["--sim", "--warp", "%g" % warp, "--field", "popolopen", "--outdir", out, "--logpath", out]
    players = "blue_one,red_one"
    launchers = [subprocess.Popen(splash + ["launch", "shoreside"] + common, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL)]
    time.sleep(2.0)
    for boat, role, policy in (("abe", "blue_one", "heuristic:hard"), ("cal", "red_one", "heuristic:easy")):
        launchers.append(subprocess.Popen(splash + ["launch", "vehicle", "--boat", boat, "--role", role, "--players",
                                                    players, "--policy", policy] + common,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    probe = None
    try:
        probe = Probe(ROLES["blue_one"], "uSplashProbe", ["NAV_SPEED", "MODE", "NODE_BROKER_ACK", "IVPHELM_STATE"])
        acked = wait_for(lambda: "status=ok" in str(probe.latest("NODE_BROKER_ACK") or ""), 90.0)
        deploy = subprocess.run(splash + ["deploy", "--shore", "localhost", "--all", "--json"], capture_output=True,
                                text=True, timeout=60)
        moving = wait_for(lambda: (probe.latest("NAV_SPEED") or 0) > 0.5, 60.0)
        result = {"acked": acked, "deploy_ok": deploy.returncode == 0, "moving": moving,
                  "mode": probe.latest("MODE"), "helm": probe.latest("IVPHELM_STATE")}
    finally:
        if probe is not None:
            probe.close()
        started = time.monotonic()
        for proc in launchers:
            proc.send_signal(signal.SIGTERM)
        codes = []
        for proc in launchers:
            try:
                codes.append(proc.wait(60))
            except subprocess.TimeoutExpired:
                proc.kill()
                codes.append(None)
    left = [pid for pid in processes_with(out) if pid != os.getpid()]
    result.update(stop_s=time.monotonic() - started, left=left, exit_codes=codes)
    return result


SCENARIOS = {"helm_presets": helm_presets, "kill": kill, "collision": collision, "launch_cli": launch_cli}


def main() -> int:
    name, args = sys.argv[1], json.loads(sys.argv[2])
    if netns.inside():
        netns.loopback_up()
    pymoos.set_moos_timewarp(float(args.get("warp", 2.0 if name == "helm_presets" else 4.0)))
    try:
        result = SCENARIOS[name](args)
        print(json.dumps({"result": result}))
        return 0
    except Exception as exc:  # noqa: BLE001 - said to the test
        import traceback
        print(json.dumps({"error": "%s: %s" % (type(exc).__name__, exc), "trace": traceback.format_exc()}))
        return 1


if __name__ == "__main__":
    sys.exit(main())
