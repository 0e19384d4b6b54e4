"""The paper's figures: extrapolation (Fig. 3) and reward over one game with capture lines (Fig. 4)."""
from typing import Dict, Mapping

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def rescale(pred: np.ndarray, ref_pred: np.ndarray, ref_eta: np.ndarray) -> np.ndarray:
    """Affine map taking the reference predictions' range onto the reference η range (§9)."""
    lo, hi = ref_pred.min(), ref_pred.max()
    if hi == lo:
        return np.full_like(pred, ref_eta.mean(), dtype=float)
    return ref_eta.min() + (pred - lo) * (ref_eta.max() - ref_eta.min()) / (hi - lo)


def extrapolation_plot(path: str, methods: Mapping[str, Mapping[str, Dict[str, np.ndarray]]]) -> None:
    """Fig. 3: per method, rescaled predicted return against η for training, unseen and demonstrations.

    ``methods[name][split] = {"pred": (K,), "eta": (K,)}`` with split in train / unseen / demos.
    """
    fig, axes = plt.subplots(1, len(methods), figsize=(5 * len(methods), 4.5), squeeze=False)
    styles = {"train": ("tab:blue", "o", "training rollouts"), "unseen": ("tab:orange", "^", "unseen bins"),
              "demos": ("tab:green", "*", "demonstrations")}
    for ax, (name, splits) in zip(axes[0], methods.items()):
        ref = splits["train"]
        lo, hi = np.inf, -np.inf
        for split, (color, marker, label) in styles.items():
            if split not in splits or not len(splits[split]["eta"]):
                continue
            d = splits[split]
            y = rescale(d["pred"], ref["pred"], ref["eta"])
            jitter = np.random.default_rng(0).uniform(-0.15, 0.15, len(d["eta"]))
            ax.scatter(d["eta"] + jitter, y, s=12, c=color, marker=marker, alpha=0.6, label=label)
            lo, hi = min(lo, d["eta"].min(), y.min()), max(hi, d["eta"].max(), y.max())
        ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="ideal")
        ax.axvline(float(ref["eta"].max()), color="grey", lw=0.8, ls=":")
        ax.set_title(name)
        ax.set_xlabel("ground-truth score η")
        ax.set_ylabel("predicted return (rescaled)")
        ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def reward_over_game_plot(path: str, curves: Mapping[str, np.ndarray], time: np.ndarray,
                          own: np.ndarray, opp: np.ndarray, title: str = "") -> None:
    """Fig. 4: each method's team reward over one game (each shifted to start at 0 and scaled by its
    spread, so methods of different scale share an axis), vertical lines at blue and red captures."""
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for name, r in curves.items():
        spread = r.std() or 1.0
        ax.plot(time, (r - r[0]) / spread, lw=1.2, label=name)
    for t in time[1:][np.diff(own) > 0]:
        ax.axvline(t, color="tab:blue", lw=1.0, ls="--")
    for t in time[1:][np.diff(opp) > 0]:
        ax.axvline(t, color="tab:red", lw=1.0, ls="--")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("time (s)  - blue dashed: blue capture, red dashed: red capture")
    ax.set_ylabel("team reward (from start, / std)")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
