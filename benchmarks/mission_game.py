"""The simulated MOOS game against the array simulator, and its cost.

For each seed: one `splash mission game` (the MOOS communities over TCP, warp W) and the array
simulator's game with the same policies, configuration (heron profile, the field's 160 x 80 m,
30 s tag cooldown, the game time) and varied start for that seed. Prints per-game captures, grabs
and tags of both, their mean absolute difference and how often the winner agrees, and the wall
and CPU time of the MOOS games.

    python benchmarks/mission_game.py --seeds 0 1 2 3 --warp 10 --duration 300 --logdir /tmp/mg
"""
import argparse
import json
import os
import sys
import time

import numpy as np

from moos_missions.missions.field import FIELDS
from moos_missions.missions.game import run_game
from splash.ctf.match import run_match, side_specs


def sim_game(blue: str, red: str, duration: float, seed: int) -> dict:
    cfg = FIELDS["popolopen"]().sim_config(2, "heron", varied_start=True, max_time=duration)
    res = run_match(cfg, side_specs(blue, 2), side_specs(red, 2, "red"), n_games=1, seed=seed)
    return {team: {"captures": int(res.captures[0, k]), "grabs": int(res.grabs[0, k]), "tags": int(res.tags[0, k])}
            for k, team in enumerate(("blue", "red"))}


def rates(result: dict) -> dict:
    """Achieved MOOS-time rates in the vehicles' logs while deployed: the policy's decisions
    (RLA_SPEED; nominal 10 Hz, the agent's AppTick) and NAV_* (nominal 5 Hz), mean over vehicles."""
    from pathlib import Path
    from moos_missions.moos.alog import iter_records
    rla, nav = [], []
    for name, logdir in result["logdirs"].items():
        if name == "shoreside":
            continue
        recs = list(iter_records(next(Path(logdir).glob("*.alog"))))
        deploy = [r.time for r in recs if r.var == "DEPLOY" and r.value == "true"]
        end = [r.time for r in recs if r.var == "DEPLOY" and r.value == "false"]
        if not deploy or not end:
            continue
        span = end[-1] - deploy[0]
        rla.append(sum(1 for r in recs if r.var == "RLA_SPEED" and deploy[0] <= r.time <= end[-1]) / span)
        nav.append(sum(1 for r in recs if r.var == "NAV_X" and deploy[0] <= r.time <= end[-1]) / span)
    return {"decisions_hz": round(float(np.mean(rla)), 2) if rla else 0.0,
            "nav_hz": round(float(np.mean(nav)), 2) if nav else 0.0}


def winner(score: dict) -> int:
    b, r = score["blue"]["captures"], score["red"]["captures"]
    return (b > r) - (r > b)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--blue", default="heuristic:hard")
    ap.add_argument("--red", default="heuristic:easy")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--warp", type=float, default=10.0)
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--logdir", default="/tmp/mission_game")
    ap.add_argument("--no-sim", action="store_true", help="MOOS games only (a warp sweep)")
    args = ap.parse_args()
    rows = []
    for seed in args.seeds:
        t0 = time.monotonic()
        moos = run_game(args.blue, args.red, args.warp, args.duration, os.path.join(args.logdir, "s%d" % seed), seed)
        sim = sim_game(args.blue, args.red, args.duration, seed) if not args.no_sim else \
            {t: {"captures": 0, "grabs": 0, "tags": 0} for t in ("blue", "red")}
        rows.append((seed, moos, sim))
        print("seed %d  moos %s  sim %s  wall %.1f s cpu %.1f s (%.0f s total) rates %s  load %.1f" % (
            seed, json.dumps({t: moos[t] for t in ("blue", "red")}), json.dumps(sim), moos["wall_s"],
            moos["cpu_s"], time.monotonic() - t0, json.dumps(rates(moos)), os.getloadavg()[0]), flush=True)
    for key in ("captures", "grabs", "tags"):
        diff = [abs(m[t][key] - s[t][key]) for _, m, s in rows for t in ("blue", "red")]
        mm = [m[t][key] for _, m, _ in rows for t in ("blue", "red")]
        ss = [s[t][key] for _, _, s in rows for t in ("blue", "red")]
        print("%-8s mean moos %.2f sim %.2f  mean |diff| %.2f per team-game" % (key, np.mean(mm), np.mean(ss), np.mean(diff)))
    same = sum(winner(m) == winner(s) for _, m, s in rows)
    print("winner agrees in %d of %d games" % (same, len(rows)))
    print("wall per game %.1f s, cpu %.1f s (warp %g, %g s games)" % (
        np.mean([m["wall_s"] for _, m, _ in rows]), np.mean([m["cpu_s"] for _, m, _ in rows]),
        args.warp, args.duration))
    sys.stdout.flush()


if __name__ == "__main__":
    main()
