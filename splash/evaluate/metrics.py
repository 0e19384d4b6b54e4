"""The numbers of splash.md §9, on per-state rewards of an AgentBank (any reward: torch net, runtime
file, field scorer): return correlations with η, pairwise accuracy, capture-event signs, and the
correlation of the team reward with the running score difference."""
from typing import Dict, List

import numpy as np
from scipy import stats

from splash.pairs import AgentBank


def unit_returns(bank: AgentBank, r: np.ndarray) -> np.ndarray:
    """(K,) predicted return per unit: the sum of its state rewards over its length (§9)."""
    return np.add.reduceat(r, bank.offsets[:-1]) / bank.lengths


def correlations(pred: np.ndarray, eta: np.ndarray) -> Dict[str, float]:
    """Pearson, Spearman and Kendall τ between predicted return and η (NaN if either is constant)."""
    if len(pred) < 2 or np.ptp(pred) == 0 or np.ptp(eta) == 0:
        return {"pearson": float("nan"), "spearman": float("nan"), "kendall": float("nan"), "n": int(len(pred))}
    return {"pearson": float(stats.pearsonr(pred, eta)[0]), "spearman": float(stats.spearmanr(pred, eta)[0]),
            "kendall": float(stats.kendalltau(pred, eta)[0]), "n": int(len(pred))}


def pair_accuracy(pred: np.ndarray, eta: np.ndarray) -> float:
    """Share of unit pairs with different η whose predicted returns are ordered the same way."""
    i, j = np.triu_indices(len(eta), 1)
    d = np.sign(eta[i] - eta[j])
    keep = d != 0
    if not keep.any():
        return float("nan")
    return float((np.sign(pred[i] - pred[j])[keep] == d[keep]).mean())


def team_series(bank: AgentBank, r: np.ndarray) -> List[Dict[str, np.ndarray]]:
    """Per game: the team reward (mean of its agents' rewards per row) and the running team and
    opponent captures, from the score entries of the observation."""
    out = []
    for g in np.unique(bank.game):
        units = np.flatnonzero(bank.game == g)
        n = bank.lengths[units].min()
        rew = np.mean([r[bank.offsets[k]:bank.offsets[k] + n] for k in units], axis=0)
        sc = bank.raw_scores[bank.offsets[units[0]]:bank.offsets[units[0]] + n]
        out.append({"game": int(g), "reward": rew, "team": sc[:, 0], "opponent": sc[:, 1]})
    return out


def event_metrics(bank: AgentBank, r: np.ndarray) -> Dict[str, float]:
    """Share of capture events (rows where exactly one team's captures went up) at which the team
    reward moved the right way (up for ours, down for theirs), and the pooled Pearson correlation of
    the team reward with the running score difference."""
    right = events = 0
    rew_all, diff_all = [], []
    for s in team_series(bank, r):
        up_own, up_opp = np.diff(s["team"]) > 0, np.diff(s["opponent"]) > 0
        dr = np.diff(s["reward"])
        own, opp = up_own & ~up_opp, up_opp & ~up_own
        right += int((dr[own] > 0).sum() + (dr[opp] < 0).sum())
        events += int(own.sum() + opp.sum())
        rew_all.append(s["reward"])
        diff_all.append(s["team"] - s["opponent"])
    rew, diff = np.concatenate(rew_all), np.concatenate(diff_all)
    corr = float(stats.pearsonr(rew, diff)[0]) if np.ptp(rew) > 0 and np.ptp(diff) > 0 else float("nan")
    return {"event_sign_accuracy": right / events if events else float("nan"), "capture_events": events,
            "score_diff_correlation": corr}


def kendall_ceiling(eta: np.ndarray) -> float:
    """The highest Kendall τ-b a ranking without ties can reach against ``eta``: every pair of
    different η ordered right, so τ-b = sqrt((n0 - n_tied) / n0). A network's returns never tie,
    while η (a capture count) ties often; the ceiling says how far a split's τ can go at all."""
    eta = np.asarray(eta)
    n0 = len(eta) * (len(eta) - 1) / 2
    if n0 == 0:
        return float("nan")
    _, counts = np.unique(eta, return_counts=True)
    return float(np.sqrt((n0 - (counts * (counts - 1) / 2).sum()) / n0))


def score_reward(bank: AgentBank) -> np.ndarray:
    """A reference reward, not learned: each state's running score difference (own minus opponent
    captures, from the observation). Its length-normalized return is the time-averaged lead, the
    best a reward read off single states can do if it knows the score and nothing else."""
    return (bank.raw_scores[:, 0] - bank.raw_scores[:, 1]).astype(np.float64)


def split_metrics(bank: AgentBank, r: np.ndarray) -> Dict[str, float]:
    """Correlations and pairwise accuracy of one split, and the split's Kendall ceiling."""
    pred = unit_returns(bank, r)
    out = correlations(pred, bank.eta)
    out["pair_accuracy"] = pair_accuracy(pred, bank.eta)
    out["kendall_ceiling"] = kendall_ceiling(bank.eta)
    return out
