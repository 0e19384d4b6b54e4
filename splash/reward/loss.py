"""The SPLASH objective (splash.md §7; paper eqs. 1, 6-11) on per-unit reward statistics.

Both trainers and D-REX share this code: a step evaluates R_θ once on every state of the distinct
units it touches, reduces them to per-unit statistics (return, first and last reward, summed first and
second differences, length), and the pair terms are then cheap gathers over those statistics. That is
what makes the fast trainer of §10 the same objective as the paper's pair-by-pair minibatches.
"""
from dataclasses import asdict, dataclass
from typing import Dict

import torch
import torch.nn.functional as F

IF_FORMS = ("bounded", "literal")


@dataclass(frozen=True)
class LossConfig:
    """Which SPLASH terms are on, and their weights (paper values by default)."""

    bt: bool = True
    initial_final: bool = True
    if_form: str = "bounded"      # "literal": the paper's eq. 7, unbounded below when ψ = −1
    dr: bool = True
    lambda_if: float = 4.0
    lambda_1: float = 10.0
    lambda_2: float = 20.0

    def __post_init__(self) -> None:
        if self.if_form not in IF_FORMS:
            raise ValueError(f"LossConfig.if_form: {self.if_form!r} is not one of {IF_FORMS}")

    def to_dict(self) -> Dict[str, object]:
        return asdict(self)


@dataclass
class UnitStats:
    """Per-unit reductions of the state rewards of one step (tensors of shape (K,))."""

    ret: torch.Tensor
    first: torch.Tensor
    last: torch.Tensor
    d1: torch.Tensor
    d2: torch.Tensor
    length: torch.Tensor


def unit_stats(r: torch.Tensor, offsets: torch.Tensor) -> UnitStats:
    """Reduce state rewards ``r`` (S,) of K concatenated units (``offsets`` (K + 1,)) per unit."""
    k = len(offsets) - 1
    lengths = offsets[1:] - offsets[:-1]
    seg = torch.repeat_interleave(torch.arange(k), lengths)
    ret = torch.zeros(k, dtype=r.dtype).index_add(0, seg, r)
    first = r[offsets[:-1]]
    last = r[offsets[1:] - 1]
    d1s = torch.zeros(k, dtype=r.dtype)
    d2s = torch.zeros(k, dtype=r.dtype)
    if len(r) > 1:
        same1 = seg[1:] == seg[:-1]
        d1 = (r[1:] - r[:-1]).abs()
        d1s = d1s.index_add(0, seg[:-1][same1], d1[same1])
    if len(r) > 2:
        same2 = seg[2:] == seg[:-2]
        d2 = (r[2:] - 2 * r[1:-1] + r[:-2]).abs()
        d2s = d2s.index_add(0, seg[:-2][same2], d2[same2])
    return UnitStats(ret, first, last, d1s, d2s, lengths.to(r.dtype))


def _phi(start: torch.Tensor, final: torch.Tensor, psi_final: torch.Tensor, form: str) -> torch.Tensor:
    """φ(τ1, τ2): τ2's final reward against τ1's initial one, signed by ψ(τ2) (paper eq. 7)."""
    if form == "literal":
        return -psi_final * F.logsigmoid(final - start)
    return torch.where(psi_final != 0, -F.logsigmoid(psi_final * (final - start)), torch.zeros_like(final))


def pair_losses(stats: UnitStats, worse: torch.Tensor, better: torch.Tensor, psi: torch.Tensor,
                cfg: LossConfig) -> Dict[str, torch.Tensor]:
    """Per-pair terms (P,) for pairs given as indices into ``stats``; ``psi`` (K,) success per unit.

    ``bt``: −log σ(R(better) − R(worse)); ``if``: φ(i,j) + φ(j,i) + φ(i,i) + φ(j,j); ``dr``: the
    first/second difference penalty over both units, divided by |τ_i| + |τ_j| − 2 and − 4 (the paper's
    |τ_j| + |τ_j| is a typo, splash.md §7). ``total`` = bt + λ_IF·if + dr with the switched-off terms 0.
    """
    zero = torch.zeros(len(worse), dtype=stats.ret.dtype)
    out = {"bt": zero, "if": zero, "dr": zero}
    if cfg.bt:
        out["bt"] = -F.logsigmoid(stats.ret[better] - stats.ret[worse])
    if cfg.initial_final:
        i, j = worse, better
        f = cfg.if_form
        out["if"] = (_phi(stats.first[i], stats.last[j], psi[j], f) + _phi(stats.first[j], stats.last[i], psi[i], f)
                     + _phi(stats.first[i], stats.last[i], psi[i], f) + _phi(stats.first[j], stats.last[j], psi[j], f))
    if cfg.dr:
        n = stats.length[worse] + stats.length[better]
        out["dr"] = (cfg.lambda_1 * (stats.d1[worse] + stats.d1[better]) / (n - 2).clamp(min=1)
                     + cfg.lambda_2 * (stats.d2[worse] + stats.d2[better]) / (n - 4).clamp(min=1))
    out["total"] = out["bt"] + cfg.lambda_if * out["if"] + out["dr"]
    return out
