"""Fast vs paper SPLASH trainer on one rollouts folder (splash.md §10): seconds per pair visit and
held-out Kendall τ, both measured in the same run (the machine is shared: compare ratios).

Both trainers run ``--epochs`` epochs (the same pair visits); ``--paper-steps N`` cuts the paper
trainer (32 pairs a step, Adam 1e-5) after N steps and extrapolates its full time from its measured
rate. ``--curve FILE`` appends a JSON line per trainer per epoch (steps, pair visits, training
seconds, held-out τ) as it goes, so a run stopped early keeps the epochs it finished. Usage:
    .venv/bin/python benchmarks/reward_trainers.py OUT/rollouts --pairs OUT/pairs.npz --epochs 1
    .venv/bin/python benchmarks/reward_trainers.py OUT/rollouts --pairs OUT/pairs.npz --paper-steps 400
    .venv/bin/python benchmarks/reward_trainers.py --paper-scale 8     # speed only, paper-sized data
``--paper-scale N`` times N steps of each trainer on a bank of the paper's size (5 bins x 160 agent
trajectories x 188 states, 256,000 pairs; random states, so quality is not measured) and reports
seconds per pair visit.
"""
import argparse
import json
import time

import numpy as np
import torch

from splash.evaluate import correlations, unit_returns
from splash.pairs import AgentBank, build_pairs
from splash.reward import LossConfig, TrainConfig, state_rewards, train_splash
from splash.reward import experiment as ex


def kendall(net, bank) -> float:
    return correlations(unit_returns(bank, state_rewards(net, bank.states)), bank.eta)["kendall"]


def paper_scale(steps: int, seed: int) -> dict:
    """Seconds per pair visit of both trainers on paper-sized random data."""
    rng = np.random.default_rng(seed)
    bins = ["0.50", "0.67", "0.83", "1.00", "noop"]
    k, length = 160, 188
    n = k * len(bins)
    bank = AgentBank(rng.uniform(-1, 1, (n * length, 41)).astype(np.float32), np.arange(n + 1) * length,
                     eta=np.zeros(n), psi=np.zeros(n), bin=np.repeat(np.array(bins, object), k),
                     game=np.arange(n) // 2, agent=np.arange(n) % 2)
    pairs = build_pairs(bank, prune=False)
    train_splash(bank, pairs, LossConfig(), TrainConfig(trainer="paper", max_steps=2), progress=False)  # warm-up
    out = {"pairs": len(pairs), "steps_timed": steps, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    for trainer in ("fast", "paper"):
        cfg = TrainConfig(trainer=trainer, seed=seed, max_steps=steps)
        _, hist = train_splash(bank, pairs, LossConfig(), cfg, progress=True, desc=trainer)
        per_visit = hist["seconds"] / hist["pair_visits"]
        out[trainer] = {"seconds": round(hist["seconds"], 2), "pair_visits": hist["pair_visits"],
                        "states_per_step": hist["state_evaluations"] / hist["steps"],
                        "seconds_per_pair_visit": per_visit,
                        "seconds_for_10_epochs": round(per_visit * 10 * len(pairs))}
    out["speedup_per_pair_visit"] = out["paper"]["seconds_per_pair_visit"] / out["fast"]["seconds_per_pair_visit"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("rollouts", nargs="?")
    ap.add_argument("--pairs")
    ap.add_argument("--paper-scale", type=int, metavar="STEPS", help="Time STEPS steps of each trainer on paper-sized data.")
    ap.add_argument("--paper-steps", type=int, help="Stop the paper trainer after this many steps (default: all).")
    ap.add_argument("--epochs", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--curve", help="Append a JSON line per trainer and epoch to this file.")
    ap.add_argument("--trainers", default="fast,paper", help="Trainers to run, in order (default: fast,paper).")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    if args.paper_scale:
        print(json.dumps(paper_scale(args.paper_scale, args.seed), indent=1))
        return
    if not (args.rollouts and args.pairs):
        ap.error("ROLLOUTS and --pairs are needed (or --paper-scale)")
    trajs, roles = ex.load_rollouts(args.rollouts)
    bank = ex.role_bank(trajs, roles, "train")
    train, pruned, _ = ex.load_pairs(args.pairs, bank)
    val = bank.subset(np.flatnonzero(~train))
    unseen = ex.role_bank(trajs, roles, "unseen") if "unseen" in roles.values() else None
    out = {"pairs": len(pruned), "epochs": args.epochs, "threads": args.threads, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    for trainer in args.trainers.split(","):
        steps = args.paper_steps if trainer == "paper" else None
        cfg = TrainConfig(trainer=trainer, epochs=args.epochs, seed=args.seed, max_steps=steps)
        on_epoch = None
        if args.curve:
            def on_epoch(net, hist, trainer=trainer):
                row = {"trainer": trainer, "epoch": hist["pair_visits"] // len(pruned), "steps": hist["steps"],
                       "pair_visits": hist["pair_visits"], "seconds": round(hist["seconds"], 2),
                       "kendall_validation": kendall(net, val),
                       "kendall_unseen": kendall(net, unseen) if unseen is not None else None}
                with open(args.curve, "a") as f:
                    f.write(json.dumps(row) + "\n")
        net, hist = train_splash(bank, pruned, LossConfig(), cfg, progress=True, desc=trainer, on_epoch=on_epoch)
        per_visit = hist["seconds"] / hist["pair_visits"]
        out[trainer] = {"steps": hist["steps"], "pair_visits": hist["pair_visits"], "seconds": round(hist["seconds"], 2),
                        "seconds_per_pair_visit": per_visit,
                        "seconds_for_all_epochs": round(per_visit * args.epochs * len(pruned), 1),
                        "fraction_run": hist["pair_visits"] / (args.epochs * len(pruned)),
                        "kendall_validation": kendall(net, val),
                        "kendall_unseen": kendall(net, unseen) if unseen is not None else None}
    out["speedup_per_pair_visit"] = out["paper"]["seconds_per_pair_visit"] / out["fast"]["seconds_per_pair_visit"]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
