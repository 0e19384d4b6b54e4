"""Options-BC and vanilla BC exactly as splash.md §4, and their export to a runtime file.

Both are a 2 x 256 Tanh MLP on one agent's normalized observation, trained with cross-entropy,
Adam (lr 1e-3), batch 32, 10 epochs, on both blue agents' rows pooled into one dataset: options-BC
predicts the option (7 logits), vanilla BC the low-level action among the paper's 4. Training is
reproducible from its seed: the seed fixes the initial weights and the shuffling (torch on the CPU,
one thread).
"""
import dataclasses
import json
import os
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
import torch
from tqdm import tqdm

from splash.options import LOW_LEVEL_ACTIONS, OPTIONS
from splash.runtime.layout import obs_layout
from splash.runtime.model_file import files_sha256, platform_versions, save_model

KIND_NAMES = {"options": "options_policy", "vanilla": "vanilla_policy"}


@dataclasses.dataclass(frozen=True)
class BCSettings:
    """splash.md §4 hyper-parameters (the defaults are the paper's)."""

    hidden: Tuple[int, ...] = (256, 256)
    lr: float = 1e-3
    batch: int = 32
    epochs: int = 10


def bc_dataset(trajs: Sequence, kind: str) -> Tuple[np.ndarray, np.ndarray]:
    """(X (n, D) float32 normalized observations, y (n,) int64 class) pooled over every agent row of
    every trajectory; rows without a label (-1: the final state, unknown choices) are left out."""
    if kind not in KIND_NAMES:
        raise ValueError(f"kind {kind!r} is not one of {sorted(KIND_NAMES)}")
    to_class = np.full(17, -1, dtype=np.int64)
    to_class[list(LOW_LEVEL_ACTIONS)] = np.arange(len(LOW_LEVEL_ACTIONS))
    xs, ys = [], []
    for k, traj in enumerate(trajs):
        obs = np.asarray(traj.obs, dtype=np.float32)
        labels = np.asarray(traj.option if kind == "options" else traj.action, dtype=np.int64)
        known = labels >= 0
        if kind == "vanilla":
            if (labels[known] >= 17).any() or (to_class[labels[known]] < 0).any():
                bad = sorted(set(labels[known].tolist()) - set(LOW_LEVEL_ACTIONS))
                raise ValueError(f"trajectory {k}: actions {bad} are not in the 4-action set {LOW_LEVEL_ACTIONS}")
            labels = np.where(known, to_class[np.maximum(labels, 0)], -1)
        elif (labels[known] >= len(list(OPTIONS))).any():
            raise ValueError(f"trajectory {k}: option index {int(labels.max())} is not one of the "
                             f"{len(list(OPTIONS))} options")
        xs.append(obs[known])
        ys.append(labels[known])
    if not xs or not sum(len(y) for y in ys):
        raise ValueError("no labelled rows to learn from")
    return np.concatenate(xs), np.concatenate(ys)


def make_mlp(in_dim: int, n_out: int, hidden: Sequence[int]) -> torch.nn.Sequential:
    """Linear -> Tanh per hidden layer, then a linear output (logits)."""
    mods: List[torch.nn.Module] = []
    width = in_dim
    for h in hidden:
        mods += [torch.nn.Linear(width, h), torch.nn.Tanh()]
        width = h
    mods.append(torch.nn.Linear(width, n_out))
    return torch.nn.Sequential(*mods)


def mlp_layers(net: torch.nn.Sequential) -> List[Tuple[np.ndarray, np.ndarray]]:
    """The runtime file's (W (in, out), b (out,)) float32 pairs of an MLP's linear layers."""
    return [(m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy())
            for m in net if isinstance(m, torch.nn.Linear)]


def train_bc(x: np.ndarray, y: np.ndarray, n_classes: int, seed: int = 0,
             settings: BCSettings = BCSettings(), progress: bool = False) -> Tuple[torch.nn.Sequential, Dict]:
    """Fit the MLP by cross-entropy; returns it and a history (loss, accuracy per epoch)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)   # one thread: same seed, same weights, on any machine load
    try:
        gen = torch.Generator().manual_seed(int(seed))
        torch.manual_seed(int(seed))
        net = make_mlp(x.shape[1], n_classes, settings.hidden)
        opt = torch.optim.Adam(net.parameters(), lr=settings.lr, fused=True)   # same maths, fewer kernels
        xt, yt = torch.from_numpy(np.ascontiguousarray(x, np.float32)), torch.from_numpy(y.astype(np.int64))
        n, history = len(xt), {"loss": [], "accuracy": []}
        loss_fn = torch.nn.CrossEntropyLoss(reduction="sum")
        batches = (n + settings.batch - 1) // settings.batch
        with tqdm(total=settings.epochs * batches, desc=f"BC {n} rows", unit="batch", disable=not progress,
                  leave=False) as bar:
            for _ in range(settings.epochs):
                order = torch.randperm(n, generator=gen)
                total, correct = 0.0, 0
                for i in range(0, n, settings.batch):
                    idx = order[i:i + settings.batch]
                    logits = net(xt[idx])
                    loss = loss_fn(logits, yt[idx])
                    opt.zero_grad()
                    (loss / len(idx)).backward()
                    opt.step()
                    total += loss.item()
                    correct += int((logits.detach().argmax(1) == yt[idx]).sum())
                    bar.update(1)
                history["loss"].append(total / n)
                history["accuracy"].append(correct / n)
    finally:
        torch.set_num_threads(threads)
    return net, history



def save_bc(out: str, kind: str, net: torch.nn.Sequential, cfg, provenance: Dict,
            extra: Optional[Dict] = None) -> str:
    """Write a BC network (or an RL policy of the same form) as a runtime file with its class names,
    ``extra`` metadata and provenance; returns its SHA-256."""
    classes = {"options": list(OPTIONS)} if kind == "options" else {"actions": list(LOW_LEVEL_ACTIONS)}
    meta = dict(classes, **(extra or {}),
                provenance=dict(provenance, versions=dict(platform_versions(), torch=torch.__version__)))
    acts = ["tanh"] * (len([m for m in net if isinstance(m, torch.nn.Linear)]) - 1)
    folder = os.path.dirname(os.path.abspath(out))
    os.makedirs(folder, exist_ok=True)
    return save_model(out, KIND_NAMES[kind], mlp_layers(net), acts, obs_layout(cfg), meta)


def train_from_trajectories(trajs: Sequence, kind: str, seed: int, out: str, sources: Sequence[str] = (),
                            settings: BCSettings = BCSettings(), progress: bool = False) -> Dict[str, object]:
    """Train one BC kind on trajectories and write the runtime file; returns a JSON-able summary."""
    configs = {json.dumps(t.meta["config"], sort_keys=True) for t in trajs}
    if len(configs) > 1:
        raise ValueError(f"the demonstrations were played under {len(configs)} different configurations; "
                         "BC needs one observation layout")
    cfg = trajs[0].config()
    x, y = bc_dataset(trajs, kind)
    n_classes = len(list(OPTIONS)) if kind == "options" else len(LOW_LEVEL_ACTIONS)
    net, history = train_bc(x, y, n_classes, seed=seed, settings=settings, progress=progress)
    provenance = {"demos": [os.path.basename(p) for p in sources], "demos_sha256": files_sha256(sources),
                  "trajectories": len(trajs), "rows": int(len(y)), "seed": int(seed),
                  "settings": dataclasses.asdict(settings), "loss": history["loss"],
                  "accuracy": history["accuracy"]}
    digest = save_bc(out, kind, net, cfg, provenance)
    return {"out": out, "kind": KIND_NAMES[kind], "sha256": digest, "rows": int(len(y)),
            "trajectories": len(trajs), "seed": int(seed), "final_loss": history["loss"][-1],
            "final_accuracy": history["accuracy"][-1]}
