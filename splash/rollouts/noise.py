"""Option-level epsilon-greedy noise (paper eq. 5) around any options-level policy."""
from typing import Optional

import numpy as np

from splash.ctf.config import CTFConfig
from splash.options import OPTIONS, OptionLevelPolicy


class EpsGreedy:
    """Chooser: the base chooser's option, replaced with probability ε by a uniform draw over all |Ω|
    options, so the base option keeps probability 1 − ε + ε/|Ω| and each other one ε/|Ω| (eq. 5).
    A decision at every step, as the paper's rollouts make one."""

    def __init__(self, base, eps: float, rng: np.random.Generator, n_options: int = len(OPTIONS)):
        if not 0.0 <= eps <= 1.0:
            raise ValueError(f"epsilon {eps} must be in [0, 1]")
        self.base, self.eps, self.rng, self.n_options = base, float(eps), rng, n_options

    def reset(self, games: Optional[np.ndarray] = None) -> None:
        reset = getattr(self.base, "reset", None)
        if reset is not None:
            reset(games)

    def __call__(self, raw_obs: np.ndarray, norm_obs: np.ndarray) -> np.ndarray:
        option = np.array(self.base(raw_obs, norm_obs), dtype=np.intp)
        noisy = self.rng.random(len(option)) < self.eps
        option[noisy] = self.rng.integers(0, self.n_options, int(noisy.sum()))
        return option


def noisy_policy(policy, eps: float, cfg: CTFConfig, n_games: int, agent: int,
                 rng: np.random.Generator) -> OptionLevelPolicy:
    """``policy`` (an options-level policy: options-BC, the demonstrator, ``option:<name>``) with ε-greedy
    option noise. Anything that is not options-level is refused: noise is injected over options."""
    chooser = getattr(policy, "chooser", None)
    if chooser is None:
        raise ValueError(f"{type(policy).__name__} is not an options-level policy; rollouts inject noise "
                         "over options (use an options-BC file, 'demonstrator' or 'option:<name>')")
    return OptionLevelPolicy(EpsGreedy(chooser, eps, rng), cfg, n_games, agent)
