"""What the RL learner is paid: a reward runtime file (SPLASH, D-REX), or the true score.

A learned reward R(s) is evaluated by the numpy runtime on every slot's state at the end of each
decision, in one batch, with the bounds stored in its file (the rewards are trained on rollouts of
max score 10: their score entries are on that scale, not the RL games'). Its values are standardized
by running statistics (mean and standard deviation of every value seen so far), so a SPLASH and a
D-REX file, whose scales are arbitrary, meet PPO on the same footing. ``form``:
  ``state``    r = R̂(s'), the state reward of the decision's end state;
  ``shaping``  r = γ R̂(s') − R̂(s), its difference as potential-based shaping.
``credit``:
  ``team``     every agent is paid its team's mean of R (the agents' own states averaged): a shared
               team reward, so that guarding the flag pays the guard as much as the attacker's
               progress pays the attacker;
  ``agent``    each agent is paid R of its own state (BENCHMARKS.md, RL: the agents then both chase
               the high-R states near the opponent's flag and leave their own unguarded).
A game's end is a truncation for a learned reward (the last state's value is bootstrapped: the
reward says nothing about a game being over). ``score`` pays +1 per own capture and −1 per
opponent capture during the decision; a game decided by max score is then a true end.
"""
from typing import Dict, Optional

import numpy as np

from splash.ctf.config import CTFConfig
from splash.runtime.layout import layout_mismatch, obs_layout
from splash.runtime.model_file import RuntimeFileError, load_model

FORMS = ("state", "shaping")
CREDITS = ("team", "agent")
SCORE = "score"


class RunningStats:
    """Mean and variance of every value seen (Chan's parallel update), saved with a checkpoint."""

    def __init__(self, count: float = 0.0, mean: float = 0.0, m2: float = 0.0):
        self.count, self.mean, self.m2 = float(count), float(mean), float(m2)

    def update(self, x: np.ndarray) -> None:
        n, mu = len(x), float(np.mean(x))
        if n == 0:
            return
        total = self.count + n
        delta = mu - self.mean
        self.m2 += float(np.sum((x - mu) ** 2)) + delta ** 2 * self.count * n / total
        self.mean += delta * n / total
        self.count = total

    @property
    def std(self) -> float:
        return float(np.sqrt(self.m2 / self.count)) if self.count > 1 else 1.0

    def state(self) -> Dict[str, float]:
        return {"count": self.count, "mean": self.mean, "m2": self.m2}


class LearnedReward:
    """A reward runtime file's R(s), batched, standardized; ``sha256`` identifies the file."""

    truncate_on_score = True

    def __init__(self, path: str, cfg: CTFConfig, form: str = "state", gamma: float = 0.99, credit: str = "team"):
        if form not in FORMS:
            raise ValueError(f"reward form {form!r} is not one of {FORMS}")
        if credit not in CREDITS:
            raise ValueError(f"reward credit {credit!r} is not one of {CREDITS}")
        self.model = load_model(path, kind="reward")
        problem = layout_mismatch(self.model.obs_layout, obs_layout(cfg), fields=("names", "team_size", "profile"))
        if problem:
            raise RuntimeFileError(path, "obs_layout", problem)
        if self.model.out_dim != 1:
            raise RuntimeFileError(path, "shape", f"a reward has one output, this file has {self.model.out_dim}")
        self.path, self.sha256, self.form, self.gamma = path, self.model.sha256, form, gamma
        self.credit, self.team_size = credit, cfg.team_size
        self.stats = RunningStats()

    def raw(self, raw_obs: np.ndarray) -> np.ndarray:
        """R(s) of each row of raw observations (slot order), unstandardized, credited per ``credit``."""
        r = self.model.forward(self.model.normalize(raw_obs))[:, 0].astype(np.float64)
        if self.credit == "team":
            r = np.repeat(r.reshape(-1, self.team_size).mean(axis=1), self.team_size)
        return r

    def __call__(self, before: np.ndarray, after: np.ndarray, made_per_slot: np.ndarray) -> np.ndarray:
        r_after = self.raw(after)
        self.stats.update(r_after)
        mu, sd = self.stats.mean, max(self.stats.std, 1e-8)
        if self.form == "state":
            return (r_after - mu) / sd
        return (self.gamma * (r_after - mu) - (self.raw(before) - mu)) / sd

    def describe(self) -> Dict[str, object]:
        return {"reward": "file", "file": self.path, "sha256": self.sha256, "form": self.form,
                "credit": self.credit, "method": self.model.meta.get("method")}


class ScoreReward:
    """The true score: +1 per own capture, −1 per opponent capture (reference run)."""

    truncate_on_score = False
    sha256: Optional[str] = None
    form = "score"

    def __init__(self):
        self.stats = RunningStats()

    def __call__(self, before: np.ndarray, after: np.ndarray, made_per_slot: np.ndarray) -> np.ndarray:
        return (made_per_slot[:, 0] - made_per_slot[:, 1]).astype(np.float64)

    def describe(self) -> Dict[str, object]:
        return {"reward": SCORE, "form": self.form}


def make_reward(spec: str, cfg: CTFConfig, form: str = "state", gamma: float = 0.99, credit: str = "team"):
    """``score`` or a reward runtime file's path."""
    return ScoreReward() if spec == SCORE else LearnedReward(spec, cfg, form, gamma, credit)
