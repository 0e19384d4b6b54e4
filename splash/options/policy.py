"""Policies at the options level: a chooser picks an option per game, the option drives the boat.

`OptionLevelPolicy` is the one wrapper every options-level policy uses (a fixed option, the scripted
demonstrator, options-BC): each ``act`` asks its chooser for an option per game, remembers it in
``last_option`` (what demonstrations and rollouts record) and returns the option's continuous
command (N, 2) = (desired speed m/s, desired relative heading deg), which the engine accepts.
"""
from typing import Callable, Optional

import numpy as np

from splash.ctf.config import CTFConfig
from splash.ctf.observation import normalize
from splash.options.geometry import OPTION_INDEX, OPTIONS, option_commands

Chooser = Callable[[np.ndarray, np.ndarray], np.ndarray]


class OptionLevelPolicy:
    """A `Policy` whose option per step comes from ``chooser(raw_obs, norm_obs) -> (N,) int``.

    ``reset(games)`` is passed on to the chooser when it has one (per-game memory such as reaction
    delays). ``last_option`` (n_games,) holds the options of the latest ``act`` (−1 before any).
    """

    def __init__(self, chooser: Chooser, cfg: CTFConfig, n_games: int, agent: Optional[int] = None):
        self.chooser, self.cfg, self.n_games, self.agent = chooser, cfg, n_games, agent
        self.last_option = np.full(n_games, -1, dtype=np.intp)

    def reset(self, games: Optional[np.ndarray] = None) -> None:
        """Forget the chooser's per-game memory of all games, or of the masked / indexed ones."""
        self.last_option[slice(None) if games is None else games] = -1
        reset = getattr(self.chooser, "reset", None)
        if reset is not None:
            reset(games)

    def act(self, raw_obs: np.ndarray) -> np.ndarray:
        """(n_games, obs_dim) raw observations -> (n_games, 2) float (speed m/s, relative heading deg)."""
        raw = np.asarray(raw_obs, dtype=float)
        if raw.shape != (self.n_games, self.cfg.obs_dim):
            raise ValueError(f"OptionLevelPolicy.act: observations of shape {raw.shape}, "
                             f"expected ({self.n_games}, {self.cfg.obs_dim})")
        option = np.asarray(self.chooser(raw, normalize(self.cfg, raw)))
        if option.shape != (self.n_games,) or option.dtype.kind not in "iu":
            raise ValueError(f"OptionLevelPolicy.act: the chooser returned {option.dtype} {option.shape}, "
                             f"expected ({self.n_games},) option indices")
        self.last_option = option.astype(np.intp)
        return np.stack(option_commands(self.cfg, self.last_option, raw), axis=-1)


class FixedOption:
    """Chooser of one option always (spec ``option:<name>``)."""

    def __init__(self, name: str):
        if name not in OPTION_INDEX:
            raise ValueError(f"unknown option {name!r}; options are {', '.join(OPTIONS)}")
        self.name, self.index = name, OPTION_INDEX[name]

    def __call__(self, raw_obs: np.ndarray, norm_obs: np.ndarray) -> np.ndarray:
        return np.full(len(raw_obs), self.index, dtype=np.intp)


def option_spec(mode: str, cfg: CTFConfig, agent: int, n_games: int, seed: int) -> OptionLevelPolicy:
    """The ``option:<name>`` spec (a ``splash.policies`` entry point of splash.ctf.policy)."""
    return OptionLevelPolicy(FixedOption(mode), cfg, n_games, agent)


option_spec.form = f"option:<{'|'.join(OPTIONS)}>"
