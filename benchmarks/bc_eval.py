"""BC evaluation speed, the numpy runtime's decision latency, and the cost of normalized observations.

Three figures, single thread, measured against baselines in the same run (the machine is shared,
so compare the ratios, not the absolute figures):
  1. evaluation games per second: ``--games`` games of a BC policy file against ``--opponent``,
     batched through the engine (as `splash bc eval` plays them), at the demonstrations' settings;
  2. the runtime's decision latency, p50 / p99: one agent (one observation -> one option or action)
     and one batch of ``--batch`` observations, network alone and full ``act`` (with the option's
     command);
  3. ``observe(normalized=True)`` against ``observe(normalized=False)`` at 1024 games, interleaved
     rounds, median of the per-round ratios; both in a tight loop of observe calls and in the tick a
     rollout pays (step, then observe).

    python benchmarks/bc_eval.py --policy options_bc.npz [--games 100] [--opponent heuristic:easy]

Without ``--policy`` an untrained network of the paper's shape stands in (its games last longer
than a trained policy's, so games/s is then a lower bound).
"""
import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"     # before numpy is imported: one core

import argparse  # noqa: E402
import platform  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from typing import Dict, List  # noqa: E402

import numpy as np  # noqa: E402

from splash.bc.evaluate import EVAL_MAX_SCORE, EVAL_MAX_TIME, evaluate_bc  # noqa: E402
from splash.ctf import CTFConfig, CTFGame  # noqa: E402
from splash.ctf.policy import make_policy  # noqa: E402
from splash.runtime import load_model, obs_layout, save_model  # noqa: E402
from splash.runtime.policy import choose  # noqa: E402

GOAL_RATIO = 1.2   # observe(normalized=True) / observe(normalized=False) at 1024 games


def untrained_policy(path: str, cfg: CTFConfig, seed: int = 0) -> str:
    """An options policy file with random weights of the paper's architecture (2 x 256 Tanh, 7 out)."""
    rng = np.random.default_rng(seed)
    sizes = [cfg.obs_dim, 256, 256, 7]
    layers = [(rng.normal(0, 1 / np.sqrt(a), (a, b)).astype(np.float32), np.zeros(b, np.float32))
              for a, b in zip(sizes[:-1], sizes[1:])]
    save_model(path, "options_policy", layers, ["tanh", "tanh"], obs_layout(cfg), {"note": "untrained"})
    return path


def percentiles(samples: List[float]) -> Dict[str, float]:
    arr = np.asarray(samples) * 1e6
    return {"p50_us": float(np.percentile(arr, 50)), "p99_us": float(np.percentile(arr, 99))}


def latency(fn, reps: int) -> Dict[str, float]:
    clock, out = time.perf_counter, []
    for _ in range(5):
        fn()
    for _ in range(reps):
        t0 = clock()
        fn()
        out.append(clock() - t0)
    return percentiles(out)


def decision_latency(policy_path: str, cfg: CTFConfig, batch: int, reps: int) -> Dict[str, Dict[str, float]]:
    """Network-only and full-``act`` latencies for one observation and for ``batch`` of them."""
    model = load_model(policy_path)
    game = CTFGame(cfg, n_games=batch, seed=0)
    game.reset(varied=True)
    raw = game.observe(normalized=False)[:, 0]
    out = {}
    for label, n in (("one agent", 1), (f"batch of {batch}", batch)):
        x = raw[:n]
        policy = make_policy(f"bc:{policy_path}", cfg, 0, n, seed=0)
        out[f"{label}, network"] = latency(lambda: choose(model.forward(model.normalize(x))), reps)
        out[f"{label}, act"] = latency(lambda: policy.act(x), reps)
    return out


def observe_ratio(n_games: int, rounds: int, calls: int) -> Dict[str, float]:
    """Median over interleaved rounds of time(normalized) / time(raw), tight loop and per tick."""
    cfg = CTFConfig()
    game = CTFGame(cfg, n_games=n_games, seed=0)
    game.reset(varied=True)
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 17, size=(n_games, cfg.n_agents))
    clock = time.perf_counter
    tight: Dict[bool, List[float]] = {False: [], True: []}
    tick: Dict[bool, List[float]] = {False: [], True: []}
    for _ in range(rounds):
        for normalized in (False, True):
            t0 = clock()
            for _ in range(calls):
                game.observe(normalized=normalized)
            tight[normalized].append((clock() - t0) / calls)
            spent, obs = 0.0, None
            for _ in range(calls):
                game.step(actions)
                t0 = clock()
                obs = game.observe(normalized=normalized)   # kept, as a rollout keeps its observation
                spent += clock() - t0
            del obs
            tick[normalized].append(spent / calls)
    res = {}
    for name, data in (("tight", tight), ("tick", tick)):
        ratios = np.asarray(data[True]) / np.asarray(data[False])
        res[f"{name}_raw_ms"] = float(np.median(data[False]) * 1e3)
        res[f"{name}_normalized_ms"] = float(np.median(data[True]) * 1e3)
        res[f"{name}_ratio"] = float(np.median(ratios))
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--policy", help="BC runtime file (default: an untrained stand-in)")
    ap.add_argument("--games", type=int, default=100, help="0 skips the evaluation figure")
    ap.add_argument("--opponent", default="heuristic:easy")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--batch", type=int, default=1024, help="batch size of the batch latency")
    ap.add_argument("--reps", type=int, default=2000, help="timed decisions per latency figure")
    ap.add_argument("--rounds", type=int, default=15, help="interleaved rounds of the observe ratio")
    args = ap.parse_args()
    cfg = CTFConfig(max_time=EVAL_MAX_TIME, max_score=EVAL_MAX_SCORE)
    print(f"python {platform.python_version()}, numpy {np.__version__}, one thread, "
          f"load average {os.getloadavg()[0]:.2f} at start")
    with tempfile.TemporaryDirectory() as tmp:
        policy = args.policy or untrained_policy(os.path.join(tmp, "untrained.npz"), cfg)
        label = args.policy or "untrained options network (stand-in)"
        if args.games > 0:
            t0 = time.perf_counter()
            ev = evaluate_bc(policy, games=args.games, opponent=args.opponent, seed=args.seed)
            spent = time.perf_counter() - t0
            s = ev.summary()
            steps = float(ev.result.end_time.sum() / cfg.step_dt)
            print(f"\n1. evaluation: {label} ({s['kind']}) vs {args.opponent}, {args.games} games, "
                  f"{EVAL_MAX_TIME:g} s, max {EVAL_MAX_SCORE} captures")
            print(f"   {spent:.1f} s: {args.games / spent:.2f} games/s, {steps * cfg.n_agents / spent:,.0f} "
                  f"agent-steps/s (wins {s['wins']}, losses {s['losses']}, draws {s['draws']}, "
                  f"mean score {s['mean_score']:.2f})")
        print(f"\n2. decision latency ({args.reps} decisions each)")
        for name, lat in decision_latency(policy, cfg, args.batch, args.reps).items():
            print(f"   {name:<28} p50 {lat['p50_us']:>9.1f} us   p99 {lat['p99_us']:>9.1f} us")
    r = observe_ratio(1024, args.rounds, 10)
    print(f"\n3. observe at 1024 games, median of {args.rounds} interleaved rounds (goal: normalized within "
          f"{GOAL_RATIO}x of raw)")
    for name, what in (("tight", "observe calls back to back"), ("tick", "step, then observe")):
        ok = "met" if r[f"{name}_ratio"] <= GOAL_RATIO else "NOT met"
        print(f"   {what:<27} raw {r[f'{name}_raw_ms']:.3f} ms, normalized {r[f'{name}_normalized_ms']:.3f} ms, "
              f"ratio {r[f'{name}_ratio']:.2f} ({ok})")
    print(f"   load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
