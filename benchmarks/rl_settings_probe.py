"""One short RL run with chosen PPO / reward settings, then 100 games vs heuristic:hard, greedy and sampled:
the probe behind BENCHMARKS.md's RL settings table (which settings move a policy away from options-BC,
and which way). Prints one JSON line; append them to a file to compare.

Any `splash.rl.train.RLSettings` field can be set, plus ``opponents`` (the training mix) and ``init``:

Run: .venv/bin/python benchmarks/rl_settings_probe.py NAME REWARD STEPS '{"lr": 5e-4, "credit": "agent"}'
         --bc options_bc.npz [--out DIR] [--seed 0] [--eval-seed 1]
"""
import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

PAPER_SIZES = dict(n_games=128, n_steps=32, batch_size=2048)       # the paper preset's batch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("name")
    ap.add_argument("reward", help="a reward runtime file, or score")
    ap.add_argument("steps", type=float, help="agent-steps")
    ap.add_argument("settings", nargs="?", default="{}", help="JSON: RLSettings fields, opponents, init")
    ap.add_argument("--bc", required=True, help="the options-BC file to start from (unless settings say init)")
    ap.add_argument("--out", default=os.path.join("out", "rl_probe"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--eval-seed", type=int, default=1)
    args = ap.parse_args()

    from splash.bc.evaluate import evaluate_bc
    from splash.rl.train import DEFAULT_OPPONENTS, RLSettings, Run

    try:
        over = json.loads(args.settings)
        init = over.pop("init", f"bc:{args.bc}")
        opponents = tuple(over.pop("opponents", DEFAULT_OPPONENTS + ("heuristic:hard",)))
        settings = RLSettings(**dict(PAPER_SIZES, eval_every=10 ** 9, eval_games=1, **over))
    except (ValueError, TypeError, AttributeError) as exc:     # bad JSON, an unknown or bad field
        ap.error(f"settings {args.settings!r}: {exc}")
    out = os.path.join(args.out, args.name, "policy.npz")
    t0 = time.process_time()
    summary = Run(args.reward, out, settings=settings, init=init, steps=int(args.steps), seed=args.seed,
                  opponents=opponents, progress=False, label=args.name).train()
    cpu = time.process_time() - t0
    cells = {}
    for choice, sample in (("greedy", False), ("sampled", True)):
        ev = evaluate_bc(summary["policy"], games=100, opponent="heuristic:hard", seed=args.eval_seed, sample=sample).summary()
        cells[choice] = {k: ev[k] for k in ("wins", "losses", "draws", "mean_score")}
    print(json.dumps({"name": args.name, "reward": os.path.basename(args.reward), "settings": json.loads(args.settings),
                      "agent_steps": summary["agent_steps"], "train_cpu_s": round(cpu), "vs_hard": cells}), flush=True)


if __name__ == "__main__":
    main()
