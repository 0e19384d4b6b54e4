"""Option-level epsilon-greedy noise (paper eq. 5) around any options-level policy."""
from typing import Optional

import numpy as np

from splash.ctf.config import CTFConfig
from splash.options import OPTION_INDEX, OPTIONS, OptionLevelPolicy

NOOP_OPTION = OPTION_INDEX["noop"]


class EpsGreedy:
    """Chooser: the base chooser's option, replaced with probability ε by a uniform draw over all |Ω|
    options, so the base option keeps probability 1 − ε + ε/|Ω| and each other one ε/|Ω| (eq. 5).
    ``eps`` is one value or one per game (games of several bins share one engine); games flagged in
    ``noop`` always choose the no-op option (the no-op bin). A decision at every step, as in the paper."""

    def __init__(self, base, eps, rng: np.random.Generator, noop: Optional[np.ndarray] = None,
                 n_options: int = len(OPTIONS)):
        eps = np.asarray(eps, dtype=float)
        if ((eps < 0) | (eps > 1) | ~np.isfinite(eps)).any():
            raise ValueError(f"epsilon must be in [0, 1], got {eps}")
        self.base, self.eps, self.rng, self.noop, self.n_options = base, eps, rng, noop, n_options

    def reset(self, games: Optional[np.ndarray] = None) -> None:
        reset = getattr(self.base, "reset", None)
        if reset is not None:
            reset(games)

    def __call__(self, raw_obs: np.ndarray, norm_obs: np.ndarray) -> np.ndarray:
        option = np.array(self.base(raw_obs, norm_obs), dtype=np.intp)
        noisy = self.rng.random(len(option)) < self.eps
        option[noisy] = self.rng.integers(0, self.n_options, int(noisy.sum()))
        if self.noop is not None:
            option[self.noop] = NOOP_OPTION
        return option


def noisy_policy(policy, eps, cfg: CTFConfig, n_games: int, agent: int, rng: np.random.Generator,
                 noop: Optional[np.ndarray] = None) -> OptionLevelPolicy:
    """``policy`` (an options-level policy: options-BC, the demonstrator, ``option:<name>``) with ε-greedy
    option noise. Anything that is not options-level is refused: noise is injected over options."""
    chooser = getattr(policy, "chooser", None)
    if chooser is None:
        raise ValueError(f"{type(policy).__name__} is not an options-level policy; rollouts inject noise "
                         "over options (use an options-BC file, 'demonstrator' or 'option:<name>')")
    return OptionLevelPolicy(EpsGreedy(chooser, eps, rng, noop), cfg, n_games, agent)
