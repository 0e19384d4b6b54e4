"""What a reward read off single states can reach on a rollouts folder's unseen bins (issue 8).

The spec's predicted return is the state reward summed over a trajectory and divided by its length
(splash.md §9): a time average. This prints the Kendall τ with η of that average for rewards that
know the running lead d (own minus opponent captures, the rollouts' raw score columns) - d itself
(the evaluation's `score_reference`), shapes convex in d, a late-weighted d that would need a clock
the observation does not hold - next to the final state's d and the split's tie-free ceiling.
    .venv/bin/python benchmarks/reward_ceiling.py OUT/rollouts [--split unseen|train]
"""
import argparse
import json

import numpy as np
from scipy import stats

from splash.evaluate.metrics import kendall_ceiling
from splash.reward import experiment as ex


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("rollouts")
    ap.add_argument("--split", default="unseen", choices=("unseen", "train"))
    args = ap.parse_args()
    trajs, roles = ex.load_rollouts(args.rollouts)
    bank = ex.role_bank(trajs, roles, args.split)
    d = (bank.raw_scores[:, 0] - bank.raw_scores[:, 1]).astype(float)
    starts = np.repeat(bank.offsets[:-1], bank.lengths)
    t = (np.arange(len(d)) - starts) / np.repeat(np.maximum(bank.lengths - 1, 1), bank.lengths)
    shapes = {"d": d, "sign(d) d^2": np.sign(d) * d ** 2, "d^3": d ** 3, "d (t/T)^8": d * t ** 8}
    out = {"units": int(bank.n), "kendall_ceiling": kendall_ceiling(bank.eta)}
    for name, r in shapes.items():
        mean = np.add.reduceat(r, bank.offsets[:-1]) / bank.lengths
        out[f"time_average {name}"] = float(stats.kendalltau(mean, bank.eta)[0])
    out["final d"] = float(stats.kendalltau(d[bank.offsets[1:] - 1], bank.eta)[0])
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
