"""pSplashAgent decision latency: from the tick's mail to the last command posted, at 10 Hz.

A MOOSDB (ours) with a feeder posting what a 2v2 game gives a vehicle at 10 Hz (NAV_*, three
NODE_REPORT_<V>, FLAG_SUMMARY, TAGGED_VEHICLES; the players move along a recorded simulator game)
and a watcher, in a second process as on a boat, and pSplashAgent at AppTick 10 in this one, all on
127.0.0.1. Reports the app's own
decision latency (mail taken -> RLA_* posted: observe + decide + act) in wall time and in the app
thread's CPU time (which the machine's other load changes far less), and as
a baseline measured in the same run the same observe + decide work done in a bare loop, outside
MOOS (what the app costs over the bare computation is the ratio). Also the end-to-end delay from
the feeder's NAV_X post to RLA_SPEED arriving at a watcher, which includes the wait for the next
AppTick (up to 100 ms) and is given for context only.

    python benchmarks/psplashagent_latency.py [--seconds 30] [--policy heuristic:hard] [--json]
"""
import argparse
import json
import multiprocessing
import os
import platform
import sys
import threading
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from moos_missions.apps.psplashagent import SplashAgent  # noqa: E402
from moos_missions.missions import gamevars as gv  # noqa: E402
from moos_missions.missions.field import FIELDS  # noqa: E402
from moos_missions.moos import pymoos  # noqa: E402
from moos_missions.moos.db import MOOSDB  # noqa: E402
from moos_missions.moos.mission import MissionFile  # noqa: E402
from splash.ctf import CTFGame  # noqa: E402
from splash.ctf.policy import make_policy  # noqa: E402

NAMES = ["blue_one", "blue_two", "red_one", "red_two"]
GOAL_P99_MS = 5.0


def recorded_game(field, steps: int):
    """Positions/headings of a heuristic game, MOOS frame, one row per 0.1 s."""
    cfg = field.sim_config()
    game = CTFGame(cfg, n_games=1, seed=0)
    pols = [make_policy("heuristic:hard", cfg, a, 1, a) for a in range(4)]
    xs, ys, hs = [], [], []
    for _ in range(steps):
        raw = game.observe(normalized=False)
        game.step(np.stack([p.act(raw[:, a]) for a, p in enumerate(pols)], 1))
        if game.done[0]:
            game.reset()
        x, y = field.to_moos(game.pos[0, :, 0], game.pos[0, :, 1])
        xs.append(x)
        ys.append(y)
        hs.append(field.heading_to_moos(game.heading[0]))
    return np.array(xs), np.array(ys), np.array(hs)


def feed(comms, field, track, stop, posted):
    xs, ys, hs = track
    flags = "x=140,y=40,width=3,range=10,primary_color=red,type=circle,label=red # " \
            "x=20,y=40,width=3,range=10,primary_color=blue,type=circle,label=blue"
    k, next_at = 0, time.monotonic()
    while not stop.is_set():
        row = k % len(xs)
        for a, name in enumerate(NAMES[1:], 1):
            comms.notify("NODE_REPORT_" + name.upper(),
                         gv.format_node_report(name, xs[row, a], ys[row, a], 1.0, hs[row, a], group=name.split("_")[0]), -1)
        comms.notify("FLAG_SUMMARY", flags, -1)
        comms.notify("TAGGED_VEHICLES", "", -1)
        comms.notify("NAV_Y", float(ys[row, 0]), -1)
        comms.notify("NAV_HEADING", float(hs[row, 0]), -1)
        posted.append(time.monotonic())
        comms.notify("NAV_X", float(xs[row, 0]), -1)
        k += 1
        next_at += 0.1
        stop.wait(max(0.0, next_at - time.monotonic()))


def baseline(app, samples: int) -> np.ndarray:
    """The app's observe + decide on its own last state, in a bare loop (ms per call)."""
    now = app.moos_time()
    out = np.empty(samples)
    for i in range(samples):
        t0 = time.perf_counter()
        obs = app.tracker.observation(now)
        app.policy.act(obs[app.tracker.slot][None, :])
        out[i] = time.perf_counter() - t0
    return out * 1000.0


def community(field_name: str, seconds: float, port_out, result_out) -> None:
    """Child process: the MOOSDB, the feeder and the watcher (on a boat these are other processes)."""
    field = FIELDS[field_name]()
    track = recorded_game(field, int(seconds * 10) + 50)
    db = MOOSDB(port=0, community="blue_one")
    with db.running_in_thread() as port:
        arrivals = []
        watcher = pymoos.comms()
        watcher.set_on_connect_callback(lambda: watcher.register("RLA_SPEED", 0) or True)

        def on_mail():
            now = time.monotonic()
            arrivals.extend(now for m in watcher.fetch() if m.key() == "RLA_SPEED")
            return True

        watcher.set_on_mail_callback(on_mail)
        watcher.run("127.0.0.1", port, "watcher")
        feeder = pymoos.comms()
        feeder.set_on_connect_callback(lambda: True)
        feeder.run("127.0.0.1", port, "feeder")
        watcher.wait_until_connected(3000)
        feeder.wait_until_connected(3000)
        port_out.send(port)
        port_out.recv()                                 # the app is running
        stop, posted = threading.Event(), []
        feed_thread = threading.Thread(target=feed, args=(feeder, field, track, stop, posted), daemon=True)
        feed_thread.start()
        time.sleep(seconds)
        stop.set()
        feed_thread.join(2)
        time.sleep(0.3)
        feeder.close(True)
        watcher.close(True)
    result_out.send((posted, arrivals))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--policy", default="heuristic:hard")
    parser.add_argument("--field", default="charles-2025")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    ours, theirs = multiprocessing.Pipe()
    child = multiprocessing.Process(target=community, args=(args.field, args.seconds, theirs, theirs))
    child.start()
    try:
        port = ours.recv()
        text = ("ServerHost = 127.0.0.1\nServerPort = %d\nCommunity = blue_one\n\nProcessConfig = pSplashAgent\n"
                "{\n  AppTick = 10\n  field = %s\n  policy = %s\n}\n" % (port, args.field, args.policy))
        app = SplashAgent(MissionFile.read(text), pymoos=pymoos)
        app_thread = threading.Thread(target=app.run, daemon=True)
        app_thread.start()
        ours.send("go")
        posted, arrivals = ours.recv()
        app.stop()
        app_thread.join(5)
    finally:
        child.join(10)
        if child.is_alive():
            child.terminate()
    base = baseline(app, 2000)
    decision = np.asarray(app.latencies) * 1000.0
    cpu = np.asarray(app.decision_cpu) * 1000.0
    posts = np.asarray(posted)
    e2e = [1000.0 * (t - posts[np.searchsorted(posts, t) - 1]) for t in arrivals if np.searchsorted(posts, t) > 0]
    result = {
        "policy": args.policy, "field": args.field, "seconds": args.seconds, "commands": int(app.action_count),
        "decision_ms_p50": float(np.percentile(decision, 50)), "decision_ms_p99": float(np.percentile(decision, 99)),
        "decision_ms_max": float(decision.max()),
        "decision_cpu_ms_p50": float(np.percentile(cpu, 50)), "decision_cpu_ms_p99": float(np.percentile(cpu, 99)),
        "baseline_ms_p50": float(np.percentile(base, 50)), "baseline_ms_p99": float(np.percentile(base, 99)),
        "end_to_end_ms_p50": float(np.percentile(e2e, 50)), "end_to_end_ms_p99": float(np.percentile(e2e, 99)),
        "goal_p99_ms": GOAL_P99_MS, "python": platform.python_version(), "load": os.getloadavg()[0],
    }
    result["decision_over_baseline_p50"] = result["decision_ms_p50"] / result["baseline_ms_p50"]
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print("pSplashAgent at 10 Hz, %s on %s, %.0f s, %d commands, load %.1f"
          % (args.policy, args.field, args.seconds, result["commands"], result["load"]))
    print("decision latency (mail -> RLA_* posted): p50 %.3f ms  p99 %.3f ms  max %.3f ms  (goal p99 < %g ms: %s)"
          % (result["decision_ms_p50"], result["decision_ms_p99"], result["decision_ms_max"], GOAL_P99_MS,
             "met" if result["decision_ms_p99"] < GOAL_P99_MS else "NOT met"))
    print("decision CPU time of the app thread (load-independent): p50 %.3f ms  p99 %.3f ms"
          % (result["decision_cpu_ms_p50"], result["decision_cpu_ms_p99"]))
    print("baseline, observe + decide in a bare loop: p50 %.3f ms  p99 %.3f ms  (app / baseline p50 %.2fx)"
          % (result["baseline_ms_p50"], result["baseline_ms_p99"], result["decision_over_baseline_p50"]))
    print("end to end, NAV_X posted -> RLA_SPEED received (includes the AppTick wait): p50 %.1f ms  p99 %.1f ms"
          % (result["end_to_end_ms_p50"], result["end_to_end_ms_p99"]))


if __name__ == "__main__":
    main()
