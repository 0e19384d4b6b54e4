"""AgentBank: the agent trajectories of many games as flat arrays, the unit pairs are built from.

SPLASH compares single agents' state sequences (splash.md §5: "a trajectory is one blue agent's
observation sequence of one rollout"), while a ``Trajectory`` holds a whole team. The bank splits
every team trajectory into its agents and concatenates their states, so that pair building, losses
and evaluation run as array operations over thousands of sequences instead of Python loops.
"""
from dataclasses import dataclass, field
from typing import List, Sequence

import numpy as np

from splash.ctf.observation import obs_index

NOOP_BIN = "noop"


def bin_noise(name: str) -> float:
    """Noise rank of a bin name: its epsilon, and +inf for the no-op bin (ranked below epsilon = 1)."""
    if name == NOOP_BIN:
        return float("inf")
    try:
        return float(name)
    except ValueError:
        raise ValueError(f"bin {name!r} is neither 'noop' nor an epsilon such as '0.5'") from None


def bin_name(eps: float) -> str:
    """Canonical bin label of an epsilon (two decimals, as the schedule is written: '0.67')."""
    return f"{float(eps):.2f}"


@dataclass
class AgentBank:
    """K agent sequences: ``states`` (S, D) float32 concatenated, ``offsets`` (K + 1,), and per unit
    ``eta``, ``psi``, ``bin``, ``game`` (index of the team trajectory it came from), ``agent``."""

    states: np.ndarray
    offsets: np.ndarray
    eta: np.ndarray
    psi: np.ndarray
    bin: np.ndarray
    game: np.ndarray
    agent: np.ndarray
    raw_scores: np.ndarray = field(default=None)   # (S, 2) team / opponent captures at each state

    def __post_init__(self) -> None:
        self.offsets = np.asarray(self.offsets, dtype=np.int64)
        k = len(self.offsets) - 1
        for name in ("eta", "psi", "bin", "game", "agent"):
            if len(getattr(self, name)) != k:
                raise ValueError(f"AgentBank.{name}: {len(getattr(self, name))} entries for {k} sequences")
        if (np.diff(self.offsets) < 1).any():
            raise ValueError("AgentBank: every sequence needs at least one state")

    @property
    def n(self) -> int:
        return len(self.offsets) - 1

    @property
    def lengths(self) -> np.ndarray:
        return np.diff(self.offsets)

    @property
    def noise(self) -> np.ndarray:
        """(K,) noise rank of each unit's bin (+inf for no-op)."""
        return np.array([bin_noise(b) for b in self.bin], dtype=float)

    @property
    def segment(self) -> np.ndarray:
        """(S,) index of the unit each state belongs to."""
        return np.repeat(np.arange(self.n), self.lengths)

    def unit_states(self, k: int) -> np.ndarray:
        return self.states[self.offsets[k]:self.offsets[k + 1]]

    def gather(self, units: np.ndarray):
        """States of ``units`` concatenated, their offsets, and the (S,) index into ``states``."""
        units = np.asarray(units, dtype=np.int64)
        lengths = self.lengths[units]
        offsets = np.concatenate([[0], np.cumsum(lengths)])
        starts = np.repeat(self.offsets[units] - offsets[:-1], lengths)
        idx = starts + np.arange(offsets[-1])
        return self.states[idx], offsets, idx

    def subset(self, units: np.ndarray) -> "AgentBank":
        units = np.asarray(units, dtype=np.int64)
        states, offsets, idx = self.gather(units)
        return AgentBank(states, offsets, self.eta[units], self.psi[units], self.bin[units],
                         self.game[units], self.agent[units],
                         None if self.raw_scores is None else self.raw_scores[idx])


def bank_from_trajectories(trajs: Sequence, bins: Sequence[str] = None) -> AgentBank:
    """Split team trajectories into agent units. ``bins`` overrides each trajectory's ``meta['bin']``
    (demonstrations have none). Scores come from the un-normalized team/opponent score entries."""
    states: List[np.ndarray] = []
    scores: List[np.ndarray] = []
    eta, psi, bin_, game, agent = [], [], [], [], []
    lengths = []
    for g, tr in enumerate(trajs):
        label = bins[g] if bins is not None else str(tr.meta.get("bin", "demo"))
        obs = np.asarray(tr.obs, dtype=np.float32)
        raw = np.asarray(tr.raw_obs)
        names = obs_index(tr.config().team_size)
        cols = [names["team_score"], names["opponent_score"]]
        for a in range(obs.shape[1]):
            states.append(obs[:, a])
            scores.append(raw[:, a][:, cols].astype(np.float32))
            lengths.append(obs.shape[0])
            eta.append(float(tr.eta))
            psi.append(float(tr.psi))
            bin_.append(label)
            game.append(g)
            agent.append(a)
    if not states:
        raise ValueError("no trajectories to build an agent bank from")
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    return AgentBank(np.concatenate(states), offsets, np.array(eta), np.array(psi), np.array(bin_, dtype=object),
                     np.array(game), np.array(agent), np.concatenate(scores))
