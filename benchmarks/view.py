"""The browser view's figures (issue 24), in a real headless chromium.

1. live: a 4-boat `splash mission game` at warp 4 watched by `splash mission watch`. Latency from a
   NODE_REPORT post to the boat moving on the page: the page notes, one animation frame after it
   moved a boat, the wall time and which report it drew; the post time is the report's own MOOS
   time over the warp (every community runs on this host's clock). Also from the report's arrival
   at a monitor client of the shoreside DB (what the view's own client sees). The watch server's
   CPU (user + system, all threads) over the game. Events: from the post of the game variable
   that made each (its arrival at the monitor) to the event on the page.
2. replay: a generated 15-minute 3v3 game (benchmarks/field_analysis.py's logs) served by
   `splash field replay`: time from the command's start to the page's first frame, and seeks to
   random times: slider input to the frame painted (two animation frames), p50 / p99 / max.

Run: ``.venv/bin/python benchmarks/view.py [--live-duration 240] [--seeks 200] [--skip-live|--skip-replay]``.
"""
import argparse
import json
import os
import random
import shutil
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "benchmarks"))
from tests.field.view.browser import chromium, missing  # noqa: E402
from tests.field.view.conftest import Served  # noqa: E402
from tests.field.view.test_live import Monitor, _js_number, _port_of  # noqa: E402
from tests.field.view.test_replay import wait_for  # noqa: E402


def _pct(values, qs=(50, 99)):  # noqa: ANN001, ANN202
    return [round(float(np.percentile(values, q)), 1) for q in qs]


def live(duration: float, warp: float = 4.0) -> dict:
    import psutil
    work = tempfile.mkdtemp(prefix="splash-view-bench-")
    game = Served(["mission", "game", "--warp", str(warp), "--duration", str(duration), "--logdir",
                   os.path.join(work, "g"), "--json"])
    view = None
    monitor = None
    try:
        mission = os.path.join(work, "g", "targ_shoreside.moos")
        port = _port_of(mission)
        monitor = Monitor(port)
        view = Served(["mission", "watch", "--shore", "127.0.0.1:%d" % port, "--mission", mission, "--port", "0"])
        url = view.wait_url()
        proc = psutil.Process(view.proc.pid)
        with chromium() as driver:
            driver.get(url)
            wait_for(driver, "window.splashView && window.splashView.firstFrameAt")
            wait_for(driver, "Object.keys(splashView.boats).length === 4", 300)
            wait_for(driver, "splashView.clock && splashView.clock.deployed", 300)
            driver.execute_script("splashView.applied = []")
            cpu0, wall0 = sum(proc.cpu_times()[:2]), time.monotonic()
            for child in proc.children(recursive=True):
                cpu0 += sum(child.cpu_times()[:2])
            origin = driver.execute_script("return splashView.origin")
            game.proc.wait(duration / warp + 300)
            cpu1, wall1 = sum(proc.cpu_times()[:2]), time.monotonic()
            applied = driver.execute_script("return splashView.applied")
            time.sleep(1.5)   # the last events reach the page
            seen = driver.execute_script("return {events: splashView.events, seen: splashView.seen}")
        with monitor.lock:
            arrivals = {(round(t, 3), k): w for k, v, t, w in monitor.mail if k == "NODE_REPORT"}
        from_post, from_arrival = [], []
        for role, x, y, t_rel, shown in applied:
            moos_t = t_rel + origin
            from_post.append(shown - moos_t / warp * 1000.0)
            hits = [w for (t, k), w in arrivals.items() if abs(t - moos_t) < 2e-3]
            if hits:
                from_arrival.append(shown - min(hits) * 1000.0)
        event_lags = []
        for e in seen["events"]:
            arrived = monitor.arrival(e["time"] + origin)
            key = "%s|%s|%s" % (_js_number(e["time"]), e["kind"], e["role"])
            if arrived is not None and key in seen["seen"]:
                event_lags.append(seen["seen"][key] - arrived * 1000.0)
        return {"reports_drawn": len(applied), "post_to_page_ms_p50_p99": _pct(from_post),
                "events": len(seen["events"]), "event_post_to_page_ms_p50_max":
                    [_pct(event_lags, (50,))[0], round(max(event_lags), 1)] if event_lags else None,
                "arrival_to_page_ms_p50_p99": _pct(from_arrival) if from_arrival else None,
                "server_cpu_percent_of_one_core": round(100.0 * (cpu1 - cpu0) / (wall1 - wall0), 1),
                "server_rss_mb": round(proc.memory_info().rss / 2 ** 20, 1) if proc.is_running() else None,
                "game_wall_s": round(wall1 - wall0, 1), "warp": warp, "game_duration_moos_s": duration}
    finally:
        if monitor is not None:
            monitor.close()
        if view is not None:
            view.stop()
        game.stop()
        shutil.rmtree(work, ignore_errors=True)


def replay(seeks: int, minutes: float = 15.0, team_size: int = 3) -> dict:
    from field_analysis import generate
    work = tempfile.mkdtemp(prefix="splash-view-bench-")
    try:
        logs = os.path.join(work, "logs")
        generate(logs, minutes, team_size)
        size = sum(os.path.getsize(os.path.join(r, f)) for r, _, fs in os.walk(logs) for f in fs)
        started = time.time()
        view = Served(["field", "replay", logs, "--port", "0"])
        try:
            url = view.wait_url(600)
            ready = time.time()
            with chromium() as driver:
                driver.get(url)
                first = wait_for(driver, "window.splashView && window.splashView.firstFrameAt", 120) / 1000.0
                start, end = driver.execute_script("return [splashView.bundle.start, splashView.bundle.end]")
                bundle_kb = driver.execute_script("return JSON.stringify(splashView.bundle).length") / 1024
                rng = random.Random(0)
                painted = []
                for _ in range(seeks):
                    t = rng.uniform(start, end)
                    painted.append(driver.execute_async_script(
                        "const done = arguments[arguments.length - 1], s = document.getElementById('slider');"
                        "const t0 = performance.now(); s.value = %r; s.dispatchEvent(new Event('input'));"
                        "requestAnimationFrame(() => requestAnimationFrame(() => done(performance.now() - t0)));" % t))
                compute = driver.execute_script("return splashView.seeks")
        finally:
            view.stop()
        return {"logs_mb": round(size / 2 ** 20, 1), "game_s": round(end - start, 1),
                "server_ready_s": round(ready - started, 2), "first_frame_s": round(first - started, 2),
                "bundle_kb_json": round(bundle_kb), "seeks": seeks,
                "seek_to_paint_ms_p50_p99_max": _pct(painted) + [round(max(painted), 1)],
                "seek_render_ms_p50_p99": _pct(compute)}
    finally:
        shutil.rmtree(work, ignore_errors=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--live-duration", type=float, default=240.0, help="MOOS s of the live game (warp 4)")
    parser.add_argument("--seeks", type=int, default=200)
    parser.add_argument("--skip-live", action="store_true")
    parser.add_argument("--skip-replay", action="store_true")
    args = parser.parse_args()
    why = missing()
    if why:
        sys.exit("cannot run: " + why)
    out = {}
    if not args.skip_replay:
        out["replay_15min_3v3"] = replay(args.seeks)
        print(json.dumps(out["replay_15min_3v3"]), flush=True)
    if not args.skip_live:
        out["live_2v2_warp4"] = live(args.live_duration)
        print(json.dumps(out["live_2v2_warp4"]), flush=True)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
