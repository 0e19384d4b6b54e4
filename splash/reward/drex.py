"""D-REX (Brown et al. 2020) on SPLASH's rollouts, as splash.md §8 fixes it: snippet pairs from two
different bins, equal length uniform in [50, 200) raw steps, the better (lower-noise) snippet starting
no earlier than the worse one, every 4th step kept; Bradley-Terry only, no pruning, no IF, no dR."""
from dataclasses import dataclass

import numpy as np

from splash.pairs import AgentBank
from splash.reward.loss import LossConfig
from splash.reward.net import make_net
from splash.reward.train import Batch, TrainConfig, draw_units, fit, units_by_bin

DREX_LOSS = LossConfig(bt=True, initial_final=False, dr=False)


@dataclass
class SnippetPairs:
    """Snippet pairs over a bank whose states are ``stride`` raw steps apart."""

    worse: np.ndarray
    better: np.ndarray
    worse_start: np.ndarray
    better_start: np.ndarray
    length: np.ndarray      # states per snippet (both snippets of a pair)

    def __len__(self) -> int:
        return len(self.worse)


def snippet_pairs(bank: AgentBank, units: np.ndarray, n_pairs: int, rng: np.random.Generator,
                  stride: int = 4, min_raw: int = 50, max_raw: int = 200) -> SnippetPairs:
    """``n_pairs`` D-REX snippet pairs among ``units`` (bool mask) of ``bank`` (states every ``stride``
    raw steps, so keeping every 4th raw step is keeping every state when stride = 4)."""
    units = np.flatnonzero(units) if np.asarray(units).dtype == bool else np.asarray(units)
    noise = bank.noise[units]
    levels = np.unique(noise)
    if len(levels) < 2:
        raise ValueError("D-REX needs rollouts of at least two different bins")
    # two different bins, uniformly; then a random unit in each
    a = rng.integers(0, len(levels), n_pairs)
    b = (a + rng.integers(1, len(levels), n_pairs)) % len(levels)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    by_level = [units[noise == lv] for lv in levels]
    flat = np.concatenate(by_level)
    first = np.concatenate([[0], np.cumsum([len(u) for u in by_level])])
    sizes = np.diff(first)

    def pick(level: np.ndarray) -> np.ndarray:
        return flat[first[level] + (rng.random(n_pairs) * sizes[level]).astype(np.int64)]

    better, worse = pick(lo), pick(hi)
    lw, lb = bank.lengths[worse], bank.lengths[better]
    shortest = np.minimum(lw, lb)
    raw = rng.integers(min_raw, max_raw, n_pairs)
    length = np.clip(raw // stride, 1, shortest)
    # worse start anywhere that fits in both; better start in [worse start, its own last fit]
    ws = (rng.random(n_pairs) * (shortest - length + 1)).astype(np.int64)
    bs = ws + (rng.random(n_pairs) * (lb - length - ws + 1)).astype(np.int64)
    return SnippetPairs(worse, better, ws, bs, length)


def _windows(bank: AgentBank, units: np.ndarray, starts: np.ndarray, lengths: np.ndarray):
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    idx = np.repeat(bank.offsets[units] + starts - offsets[:-1], lengths) + np.arange(offsets[-1])
    return idx, offsets


def _snippet_batch(bank: AgentBank, snips: SnippetPairs, take: np.ndarray, share: bool) -> Batch:
    """Batch of the snippet pairs ``take``; with ``share``, states that several snippets cover are
    evaluated once (the §10 idea applied to D-REX: many snippets of few units per step)."""
    k = len(take)
    units = np.concatenate([snips.worse[take], snips.better[take]])
    starts = np.concatenate([snips.worse_start[take], snips.better_start[take]])
    idx, offsets = _windows(bank, units, starts, np.concatenate([snips.length[take]] * 2))
    pairs = (np.arange(k), np.arange(k, 2 * k), np.zeros(2 * k))
    if not share:
        return Batch(idx, offsets, *pairs)
    union, gather = np.unique(idx, return_inverse=True)
    return Batch(union, offsets, *pairs, gather=gather.ravel())


def drex_plan(bank: AgentBank, snips: SnippetPairs, batch: int, epochs: float, rng: np.random.Generator):
    """The paper's way: shuffled batches of ``batch`` snippet pairs, every snippet evaluated on its own."""
    n = len(snips)
    total = int(round(epochs * n))
    done = 0
    while done < total:
        order = rng.permutation(n)
        for s in range(0, n, batch):
            take = order[s:s + min(batch, total - done)]
            if not take.size:
                return
            yield _snippet_batch(bank, snips, take, share=False)
            done += len(take)
            if done >= total:
                return


def drex_fast_plan(bank: AgentBank, snips: SnippetPairs, frac: float, epochs: float, rng: np.random.Generator):
    """A random ``frac`` of every bin's units per step and every snippet pair among them, shared
    states evaluated once, until the pair visits reach ``epochs`` × the number of snippet pairs."""
    by_bin = units_by_bin(bank, snips.worse, snips.better)
    total = int(round(epochs * len(snips)))
    done = 0
    member = np.zeros(bank.n, dtype=bool)
    while done < total:
        units = draw_units(by_bin, frac, rng)
        member[:] = False
        member[units] = True
        take = np.flatnonzero(member[snips.worse] & member[snips.better])[:total - done]
        if not take.size:
            continue
        yield _snippet_batch(bank, snips, take, share=True)
        done += len(take)


def train_drex(bank: AgentBank, snips: SnippetPairs, cfg: TrainConfig = TrainConfig(), progress: bool = True):
    """Train a D-REX reward on snippet pairs; returns (net, history)."""
    rng = np.random.default_rng(cfg.seed)
    net = make_net(bank.states.shape[1], cfg.seed)
    if cfg.trainer == "paper":
        plan = drex_plan(bank, snips, cfg.batch_pairs, cfg.epochs, rng)
        steps = int(np.ceil(cfg.epochs * len(snips) / cfg.batch_pairs))
    else:
        plan = drex_fast_plan(bank, snips, cfg.drex_unit_frac, cfg.epochs, rng)
        steps = max(1, int(np.ceil(cfg.epochs / cfg.drex_unit_frac ** 2)))
    hist = fit(net, bank.states, plan, DREX_LOSS, cfg.learning_rate, steps, cfg.max_steps, desc="drex",
               progress=progress)
    hist.update(trainer=cfg.to_dict(), loss_config=DREX_LOSS.to_dict(), pairs=len(snips))
    return net, hist
