"""A 4-seed `splash reward sweep` on the process pool and on a local Ray (both 2 workers), the same
runs and demonstrations: wall time, the runs' own seconds, and the executor's overhead.

    python benchmarks/reward_sweep.py [--seeds 0-3] [--games 3] [--unseen-games 2] [--max-time 60] [--out DIR]

overhead = wall - (sum of the runs' seconds) / workers: what the executor adds over a perfect split
of the same runs over its workers (process start, imports, scheduling, stragglers).
"""
import argparse
import json
import os
import shutil
import sys
import time

from splash.reward import sweep as sw


def one(executor: sw.Executor, specs, demos, out: str) -> dict:
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    summary = sw.run_sweep(specs, demos, out, executor)
    wall = time.perf_counter() - t0
    secs = []
    for s in specs:
        with open(os.path.join(out, "runs", s.name, sw.DONE)) as f:
            secs.append(json.load(f)["seconds"])
    return {"executor": executor.describe(), "wall_s": round(wall, 1), "runs": len(secs),
            "failed": summary["failed"], "run_seconds": secs, "sum_run_s": round(sum(secs), 1),
            "overhead_s": round(wall - sum(secs) / 2, 1), "efficiency": round(sum(secs) / (2 * wall), 3)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", default="0-3")
    ap.add_argument("--games", type=int, default=3)
    ap.add_argument("--unseen-games", type=int, default=2)
    ap.add_argument("--max-time", type=float, default=60.0, help="rollouts' and demonstrations' game length s")
    ap.add_argument("--demo-games", type=int, default=4)
    ap.add_argument("--out", default="out/bench_sweep")
    a = ap.parse_args()
    specs = sw.expand("small", sw.parse_seeds(a.seeds), sw.METHODS, ["heuristic:easy"], [2], ["splash2024"],
                      games=a.games, unseen_games=a.unseen_games, max_time=a.max_time)
    t0 = time.perf_counter()
    demos = sw.prepare_demos(a.out, specs, None, a.demo_games, a.max_time)
    print(f"demonstrations: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    rows = [one(sw.PoolExecutor(2), specs, demos, os.path.join(a.out, "pool"))]
    import ray

    t0 = time.perf_counter()
    sw.init_local_ray(num_cpus=2)
    ray_init = time.perf_counter() - t0
    try:
        rows.append(one(sw.RayExecutor("auto"), specs, demos, os.path.join(a.out, "ray")))
    finally:
        ray.shutdown()
    rows[1]["ray_init_s"] = round(ray_init, 1)
    print(json.dumps({"games": a.games, "unseen_games": a.unseen_games, "max_time": a.max_time, "seeds": a.seeds,
                      "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
