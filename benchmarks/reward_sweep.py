"""A 4-seed `splash reward sweep` of the small preset on the process pool and on a local Ray (both 2
workers; on Ray the runs and their rollout shards are tasks), the same runs and demonstrations: wall
time, the runs' own seconds, the executor's overhead, and whether both gave the same models.

    python benchmarks/reward_sweep.py [--seeds 0-3] [--games N] [--unseen-games N] [--max-time S]
                                      [--demo-games 10] [--rollout-workers 1] [--out DIR]

overhead = wall - (sum of the runs' seconds) / workers: what the executor adds over a perfect split
of the same runs over its workers (process start, imports, scheduling, stragglers).
"""
import argparse
import json
import os
import shutil
import sys
import time

from splash.executors import PoolExecutor, RayExecutor, init_local_ray
from splash.reward import sweep as sw


def one(executor, specs, demos, out: str) -> dict:
    shutil.rmtree(out, ignore_errors=True)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    summary = sw.run_sweep(specs, demos, out, executor)
    wall = time.perf_counter() - t0
    secs, shas = [], {}
    for s in specs:
        with open(os.path.join(out, "runs", s.name, sw.DONE)) as f:
            secs.append(json.load(f)["seconds"])
        with open(os.path.join(out, "runs", s.name, "training.json")) as f:
            shas[s.name] = {m: h["sha256"] for m, h in json.load(f).items()}
    return {"executor": executor.describe(), "wall_s": round(wall, 1), "runs": len(secs),
            "failed": summary["failed"], "run_seconds": secs, "sum_run_s": round(sum(secs), 1),
            "overhead_s": round(wall - sum(secs) / 2, 1), "efficiency": round(sum(secs) / (2 * wall), 3),
            "load_start_end": [round(load0, 1), round(os.getloadavg()[0], 1)], "sha256": shas}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", default="0-3")
    ap.add_argument("--games", type=int, help="rollouts a training bin (default: the preset's)")
    ap.add_argument("--unseen-games", type=int, help="rollouts an unseen bin (default: the preset's)")
    ap.add_argument("--max-time", type=float, help="rollouts' and demonstrations' game length s (default: the preset's)")
    ap.add_argument("--demo-games", type=int, default=10)
    ap.add_argument("--rollout-workers", type=int, default=1, help="rollout shards a run")
    ap.add_argument("--first", choices=("pool", "ray"), default="pool", help="which executor runs first")
    ap.add_argument("--out", default="out/bench_sweep")
    a = ap.parse_args()
    specs = sw.expand("small", sw.parse_seeds(a.seeds), sw.METHODS, ["heuristic:easy"], [2], ["splash2024"],
                      games=a.games, unseen_games=a.unseen_games, max_time=a.max_time,
                      rollout_workers=a.rollout_workers)
    sizes = specs[0].sizes()
    t0 = time.perf_counter()
    demos = sw.prepare_demos(a.out, specs, None, a.demo_games, sizes.max_time)
    print(f"demonstrations: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    rows = {}
    for which in ([a.first] + [w for w in ("pool", "ray") if w != a.first]):
        if which == "pool":
            rows["pool"] = one(PoolExecutor(2), specs, demos, os.path.join(a.out, "pool"))
        else:
            import ray

            t0 = time.perf_counter()
            init_local_ray(num_cpus=2)
            ray_init = time.perf_counter() - t0
            try:
                rows["ray"] = one(RayExecutor("auto"), specs, demos, os.path.join(a.out, "ray"))
            finally:
                ray.shutdown()
            rows["ray"]["ray_init_s"] = round(ray_init, 1)
        print(json.dumps({k: v for k, v in rows[which].items() if k != "sha256"}), file=sys.stderr)
    rows = [rows["pool"], rows["ray"]]
    same = rows[0].pop("sha256") == rows[1].pop("sha256")
    print(json.dumps({"games": sizes.games, "unseen_games": sizes.unseen_games, "max_time": sizes.max_time,
                      "demo_games": a.demo_games, "rollout_workers": a.rollout_workers, "seeds": a.seeds, "first": a.first,
                      "same_models": same, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
