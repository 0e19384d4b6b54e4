"""Trainers of the SPLASH objective and of D-REX, one optimization loop fed by batch plans.

A batch is (state indices, unit offsets, pairs as unit indices, ψ per unit): the loop evaluates R_θ
once per state of the batch and applies ``pair_losses`` to its pairs. The plans differ only in what a
step holds (splash.md §10):
* ``paper``: 32 pairs, i.e. up to 64 trajectories, per step (Adam 1e-5, 10 epochs - the paper);
* ``fast``: a random subset of units from every bin, and every valid pair among them, per step; an
  epoch ends once as many pair visits as there are pairs have been made, so both trainers make the
  same pair visits, the fast one with ~300x fewer forward passes per visit.
D-REX snippets go through the same loop as segments of units (splash.md §8).
"""
import ctypes
import ctypes.util
import time
from dataclasses import asdict, dataclass
from typing import Callable, Dict, Iterator, List, NamedTuple, Optional

import numpy as np
import torch
from tqdm import tqdm

from splash.pairs import AgentBank, PairSet
from splash.reward.loss import LossConfig, pair_losses, unit_stats
from splash.reward.net import RewardNet, make_net

TRAINERS = ("paper", "fast")


@dataclass(frozen=True)
class TrainConfig:
    """Optimization settings; ``lr`` None = the trainer's default (paper 1e-5, fast 1e-3).

    The fast trainer's defaults are measured, not copied (BENCHMARKS.md, "fast trainer settings"):
    at the paper preset's size the paper trainer makes ~8,000 steps an epoch, the fast one 1/unit_frac²;
    with unit_frac 0.2 and lr 3e-4 its 250 steps in 10 epochs left the reward undertrained (it fell at
    most captures); unit_frac 0.1 and lr 1e-3 (1,000 steps) track captures at half the cost of 0.05."""

    trainer: str = "fast"
    epochs: float = 10.0
    lr: Optional[float] = None
    batch_pairs: int = 32          # paper trainer / D-REX paper batch
    unit_frac: float = 0.1         # fast trainer: share of every bin's units drawn per step (~1/0.1² steps an epoch)
    drex_unit_frac: float = 0.1    # fast D-REX: the same for snippet pairs (as many updates as SPLASH gets)
    seed: int = 0
    max_steps: Optional[int] = None  # stop early (to time a measured fraction of a long run)

    def __post_init__(self) -> None:
        if self.trainer not in TRAINERS:
            raise ValueError(f"trainer: {self.trainer!r} is not one of {TRAINERS}")
        if self.epochs <= 0:
            raise ValueError(f"epochs: {self.epochs} must be > 0")

    @property
    def learning_rate(self) -> float:
        if self.lr is not None:
            return self.lr
        return 1e-5 if self.trainer == "paper" else 1e-3

    def to_dict(self) -> Dict[str, object]:
        return dict(asdict(self), learning_rate=self.learning_rate)


class Batch(NamedTuple):
    idx: np.ndarray       # (S,) rows of the bank's states, units concatenated
    offsets: np.ndarray   # (K + 1,)
    worse: np.ndarray     # (P,) into the K batch units
    better: np.ndarray
    psi: np.ndarray       # (K,)
    gather: Optional[np.ndarray] = None   # rows of the evaluated states making up the units, if not idx itself


def _unit_batch(bank: AgentBank, units: np.ndarray, worse: np.ndarray, better: np.ndarray) -> Batch:
    """Batch over distinct ``units`` with pairs given as bank unit ids."""
    _, offsets, idx = bank.gather(units)
    pos = np.full(bank.n, -1, dtype=np.int64)
    pos[units] = np.arange(len(units))
    return Batch(idx, offsets, pos[worse], pos[better], bank.psi[units])


def paper_plan(bank: AgentBank, pairs: PairSet, cfg: TrainConfig, rng: np.random.Generator) -> Iterator[Batch]:
    """Shuffled minibatches of ``batch_pairs`` pairs, every pair once per epoch."""
    n = len(pairs)
    total = int(round(cfg.epochs * n))
    done = 0
    while done < total:
        order = rng.permutation(n)
        for s in range(0, n, cfg.batch_pairs):
            take = order[s:s + min(cfg.batch_pairs, total - done)]
            if not take.size:
                break
            w, b = pairs.worse[take], pairs.better[take]
            units = np.unique(np.concatenate([w, b]))
            yield _unit_batch(bank, units, w, b)
            done += len(take)
            if done >= total:
                return


def units_by_bin(bank: AgentBank, worse: np.ndarray, better: np.ndarray) -> List[np.ndarray]:
    """The units of each bin that take part in a pair."""
    used = np.zeros(bank.n, dtype=bool)
    used[worse] = used[better] = True
    return [np.flatnonzero(used & (bank.bin == b)) for b in sorted(set(bank.bin[used]))]


def draw_units(by_bin: List[np.ndarray], frac: float, rng: np.random.Generator) -> np.ndarray:
    """A random ``frac`` (at least 2) of every bin's units."""
    return np.concatenate([rng.choice(u, min(len(u), max(2, int(round(frac * len(u))))), replace=False)
                           for u in by_bin])


def fast_plan(bank: AgentBank, pairs: PairSet, cfg: TrainConfig, rng: np.random.Generator) -> Iterator[Batch]:
    """A random ``unit_frac`` of each bin's units and all their valid pairs per step, until the pair
    visits reach ``epochs`` × the number of pairs."""
    by_bin = units_by_bin(bank, pairs.worse, pairs.better)
    total = int(round(cfg.epochs * len(pairs)))
    done = 0
    member = np.zeros(bank.n, dtype=bool)
    while done < total:
        units = draw_units(by_bin, cfg.unit_frac, rng)
        member[:] = False
        member[units] = True
        sel = np.flatnonzero(member[pairs.worse] & member[pairs.better])
        if not sel.size:
            continue
        yield _unit_batch(bank, np.sort(units), pairs.worse[sel], pairs.better[sel])
        done += len(sel)


def plan_steps(bank: AgentBank, pairs: PairSet, cfg: TrainConfig) -> int:
    """Expected number of optimizer steps of a plan (for progress bars and dry runs)."""
    if cfg.trainer == "paper":
        return int(np.ceil(cfg.epochs * len(pairs) / cfg.batch_pairs))
    return max(1, int(np.ceil(cfg.epochs / cfg.unit_frac ** 2)))


def keep_freed_memory() -> bool:
    """Have glibc's malloc keep freed memory for the next step instead of returning it to the kernel.
    A fast step's activations (tens of MB) are above malloc's mmap threshold, so by default every
    step maps fresh pages and faults them in: measured on a paper-sized D-REX run, 40 steps took
    17.4 s of system time beside 30 s of user time, and 0.4 s with this (wall 48 s -> 29 s). All
    allocations then come from the heap, which keeps up to 1 GiB of freed memory. True if set (glibc
    only; elsewhere nothing changes)."""
    try:
        mallopt = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").mallopt
    except (OSError, AttributeError):
        return False
    m_trim_threshold, m_mmap_max = -1, -4                # glibc's <malloc.h> parameter numbers
    return bool(mallopt(m_mmap_max, 0)) and bool(mallopt(m_trim_threshold, 1 << 30))


Checkpoint = Callable[[RewardNet, Dict[str, object]], None]


def fit(net: RewardNet, states: np.ndarray, batches: Iterator[Batch], loss_cfg: LossConfig, lr: float,
        n_steps: int, max_steps: Optional[int] = None, desc: str = "train", progress: bool = True,
        every: int = 0, checkpoint: Optional[Checkpoint] = None) -> Dict[str, object]:
    """Adam over the batches; returns the history (steps, pair visits, state evaluations, losses, time).

    ``checkpoint(net, hist)`` is called each time the pair visits pass a multiple of ``every`` (learning
    curves, e.g. once an epoch); the time it takes is left out of ``hist["seconds"]``."""
    keep_freed_memory()
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    states_t = torch.from_numpy(np.ascontiguousarray(states, dtype=np.float32))
    hist = {"steps": 0, "pair_visits": 0, "state_evaluations": 0, "loss": []}
    t0 = time.perf_counter()
    paused, marks = 0.0, 0
    limit = n_steps if max_steps is None else min(n_steps, max_steps)
    with tqdm(total=limit, desc=desc, unit="step", disable=not progress, leave=False) as bar:
        for batch in batches:
            x = states_t[torch.from_numpy(batch.idx)]
            r = net(x)
            if batch.gather is not None:
                r = r[torch.from_numpy(batch.gather)]
            stats = unit_stats(r, torch.from_numpy(batch.offsets))
            terms = pair_losses(stats, torch.from_numpy(batch.worse), torch.from_numpy(batch.better),
                                torch.from_numpy(batch.psi.astype(np.float32)), loss_cfg)
            loss = terms["total"].mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            hist["steps"] += 1
            hist["pair_visits"] += len(batch.worse)
            hist["state_evaluations"] += len(batch.idx)
            if hist["steps"] % max(1, limit // 200) == 0:
                hist["loss"].append(float(loss.detach()))
            bar.update(1)
            if checkpoint is not None and every > 0 and hist["pair_visits"] // every > marks:
                marks = hist["pair_visits"] // every
                t1 = time.perf_counter()
                hist["seconds"] = t1 - t0 - paused
                checkpoint(net, hist)
                paused += time.perf_counter() - t1
            if max_steps is not None and hist["steps"] >= max_steps:
                break
    hist["seconds"] = time.perf_counter() - t0 - paused
    return hist


def train_splash(bank: AgentBank, pairs: PairSet, loss_cfg: LossConfig = LossConfig(),
                 cfg: TrainConfig = TrainConfig(), progress: bool = True, desc: str = "splash",
                 on_epoch: Optional[Checkpoint] = None):
    """Train a SPLASH reward on ``pairs`` (indices into ``bank``); returns (net, history).
    ``on_epoch(net, hist)`` is called at the end of every epoch (as many pair visits as pairs)."""
    if not len(pairs):
        raise ValueError("no training pairs: every pair was pruned or the bank has a single bin")
    rng = np.random.default_rng(cfg.seed)
    net = make_net(bank.states.shape[1], cfg.seed)
    plan = paper_plan if cfg.trainer == "paper" else fast_plan
    hist = fit(net, bank.states, plan(bank, pairs, cfg, rng), loss_cfg, cfg.learning_rate,
               plan_steps(bank, pairs, cfg), cfg.max_steps, desc=desc, progress=progress,
               every=len(pairs), checkpoint=on_epoch)
    hist.update(trainer=cfg.to_dict(), loss_config=loss_cfg.to_dict(), pairs=len(pairs))
    return net, hist
