"""Simulator throughput: agent-steps per second, heuristic against heuristic, single thread.

Times the full tick a match or a rollout pays: ``observe`` + every agent's ``act`` + ``step``, for
one game and for batches, and a one-game-at-a-time loop (a fresh 1-game engine per game, as a
non-vectorized simulator would run them) as the baseline measured in the same run. The machine is
shared, so compare the ratios, not the absolute figures.

    python benchmarks/sim_throughput.py [--sizes 1,64,256,1024] [--ticks 200] [--profile FILE]
"""
import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"     # before numpy is imported: one core, as the goal is stated

import argparse  # noqa: E402
import cProfile  # noqa: E402
import platform  # noqa: E402
import pstats  # noqa: E402
import time  # noqa: E402
from typing import Dict, List  # noqa: E402

import numpy as np  # noqa: E402

from splash.ctf import CTFConfig  # noqa: E402
from splash.ctf.game import CTFGame  # noqa: E402
from splash.ctf.match import side_specs, team_policies  # noqa: E402

GOAL_RATE = 500_000      # agent-steps/s, batched
GOAL_RATIO = 100.0       # batched vs one game at a time


def timed_ticks(cfg: CTFConfig, blue: List[str], red: List[str], n_games: int, ticks: int,
                seed: int = 0) -> Dict[str, float]:
    """Seconds spent in observe / act / step over ``ticks`` ticks of ``n_games`` games (after warm-up)."""
    policies = team_policies(cfg, 0, blue, n_games, seed) + team_policies(cfg, 1, red, n_games, seed)
    game = CTFGame(cfg, n_games=n_games, seed=seed)
    game.reset()
    spent = {"observe": 0.0, "act": 0.0, "step": 0.0}
    clock = time.perf_counter
    for tick in range(ticks + 3):        # 3 warm-up ticks, not timed
        t0 = clock()
        raw = game.observe(normalized=False)
        t1 = clock()
        actions = np.stack([p.act(raw[:, i]) for i, p in enumerate(policies)], axis=1)
        t2 = clock()
        game.step(actions)
        t3 = clock()
        if tick >= 3:
            spent["observe"] += t1 - t0
            spent["act"] += t2 - t1
            spent["step"] += t3 - t2
    return spent


def one_at_a_time(cfg: CTFConfig, blue: List[str], red: List[str], n_games: int, ticks: int) -> float:
    """Seconds to run ``n_games`` games one after the other, each in its own 1-game engine."""
    t0 = time.perf_counter()
    for g in range(n_games):
        timed_ticks(cfg, blue, red, 1, ticks, seed=g)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--blue", default="heuristic:hard")
    parser.add_argument("--red", default="heuristic:medium")
    parser.add_argument("--sizes", default="1,64,256,1024", help="batch sizes (games)")
    parser.add_argument("--ticks", type=int, default=200, help="timed ticks per batch")
    parser.add_argument("--loop-games", type=int, default=8, help="games in the one-at-a-time baseline")
    parser.add_argument("--profile", metavar="FILE", help="cProfile the largest batch into FILE")
    args = parser.parse_args()
    cfg = CTFConfig()
    blue, red = side_specs(args.blue, cfg.team_size, "blue"), side_specs(args.red, cfg.team_size, "red")
    sizes = [int(s) for s in args.sizes.split(",")]

    print(f"simulator throughput, {cfg.profile} {cfg.team_size}v{cfg.team_size}, "
          f"{args.blue} vs {args.red}; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print(f"machine: {platform.machine()} {platform.processor() or ''} {os.cpu_count()} cpu(s), "
          f"Python {platform.python_version()}, numpy {np.__version__}, 1 thread")
    loop_s = one_at_a_time(cfg, blue, red, args.loop_games, args.ticks)
    loop_rate = args.loop_games * cfg.n_agents * (args.ticks + 3) / loop_s
    print(f"baseline, {args.loop_games} games one at a time: {loop_rate:,.0f} agent-steps/s\n")
    print(f"{'games':>6} {'ticks':>6} {'agent-steps/s':>14} {'x loop':>8} "
          f"{'observe':>8} {'act':>6} {'step':>6} {'us/tick':>8} {'step() only/s':>14}")
    best = 0.0
    for n in sizes:
        spent = timed_ticks(cfg, blue, red, n, args.ticks)
        total = sum(spent.values())
        rate = n * cfg.n_agents * args.ticks / total
        best = max(best, rate)
        share = {k: 100.0 * v / total for k, v in spent.items()}
        print(f"{n:>6} {args.ticks:>6} {rate:>14,.0f} {rate / loop_rate:>8.1f} "
              f"{share['observe']:>7.0f}% {share['act']:>5.0f}% {share['step']:>5.0f}% "
              f"{1e6 * total / args.ticks:>8.0f} {n * cfg.n_agents * args.ticks / spent['step']:>14,.0f}")
    print(f"\ngoal: >= {GOAL_RATE:,} agent-steps/s batched ({'met' if best >= GOAL_RATE else 'MISSED'}: "
          f"best {best:,.0f}), >= {GOAL_RATIO:.0f}x the loop "
          f"({'met' if best / loop_rate >= GOAL_RATIO else 'MISSED'}: {best / loop_rate:.0f}x)")
    if args.profile:
        cProfile.runctx("timed_ticks(cfg, blue, red, sizes[-1], args.ticks)", globals(),
                        {"cfg": cfg, "blue": blue, "red": red, "sizes": sizes, "args": args},
                        args.profile)
        pstats.Stats(args.profile).sort_stats("tottime").print_stats(20)


if __name__ == "__main__":
    main()
