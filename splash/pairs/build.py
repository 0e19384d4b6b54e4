"""Preference pairs: the full cross product between bins, the lower-noise unit preferred, then SPLASH's
score/success pruning (splash.md §6) with the number of pairs each rule removed."""
from dataclasses import dataclass, field
from typing import Dict, Optional

import numpy as np

from splash.pairs.bank import AgentBank


@dataclass
class PairSet:
    """Pairs as unit indices into one bank: ``worse[p]`` ≺ ``better[p]``; ``counts`` says how many pairs
    there were before pruning and how many each rule removed."""

    worse: np.ndarray
    better: np.ndarray
    counts: Dict[str, int] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.worse)


def cross_pairs(bank: AgentBank, units: Optional[np.ndarray] = None):
    """Every unit of one bin with every unit of every noisier bin, as (worse, better) index arrays."""
    units = np.arange(bank.n) if units is None else np.asarray(units)
    if units.dtype == bool:
        units = np.flatnonzero(units)
    noise = bank.noise[units]
    levels = np.unique(noise)
    worse, better = [], []
    for lo in levels:
        good = units[noise == lo]
        bad = units[noise > lo]
        if good.size and bad.size:
            b, w = np.meshgrid(good, bad, indexing="ij")
            better.append(b.ravel())
            worse.append(w.ravel())
    if not worse:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(worse), np.concatenate(better)


def build_pairs(bank: AgentBank, units: Optional[np.ndarray] = None, prune: bool = True) -> PairSet:
    """Pairs among ``units`` (mask or indices; all by default). With ``prune``, keep a pair only if
    ψ(worse) ≤ ψ(better) (rule ``psi``), then only if η(worse) ≤ η(better) (rule ``eta``).

    ``counts``: ``before_pruning``, ``removed_by_psi``, ``removed_by_eta`` (of those left by ``psi``),
    ``removed_by_eta_alone`` (had it been the only rule), ``after_pruning``.
    """
    worse, better = cross_pairs(bank, units)
    counts = {"before_pruning": int(len(worse))}
    if prune:
        psi_ok = bank.psi[worse] <= bank.psi[better]
        eta_ok = bank.eta[worse] <= bank.eta[better]
        counts["removed_by_psi"] = int((~psi_ok).sum())
        counts["removed_by_eta"] = int((psi_ok & ~eta_ok).sum())
        counts["removed_by_eta_alone"] = int((~eta_ok).sum())
        keep = psi_ok & eta_ok
        worse, better = worse[keep], better[keep]
    counts["after_pruning"] = int(len(worse))
    return PairSet(worse, better, counts)


def pairs_per_bin(bank: AgentBank, pairs: PairSet) -> Dict[str, int]:
    """How many pairs each bin takes part in (an empty bin after pruning is a warning upstream)."""
    out = {}
    for b in sorted(set(bank.bin)):
        in_bin = bank.bin == b
        out[str(b)] = int((in_bin[pairs.worse] | in_bin[pairs.better]).sum())
    return out
