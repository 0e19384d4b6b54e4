"""Policies that act from a runtime file (the ``bc:<file>`` spec): what a boat runs, numpy only.

An options policy picks an option per game (argmax of its logits, or a draw from their softmax with
``sample``) and executes it through `splash.options` (a continuous speed / relative-heading command);
a vanilla policy picks one of the paper's 4 low-level actions and returns its ACTION_MAP index.
Inputs are normalized with the bounds stored in the file, not the caller's configuration, so the
network always sees the scale it was trained on; the entry order (team size) must be the caller's.
An options file whose metadata holds ``decision_steps`` k (an RL policy, trained choosing every k
engine steps: `splash.rl`) keeps each game's choice for k calls, as in training; options-BC files
have none and choose every call. An RL policy trained with one policy per agent index comes as one
file per agent, each naming its ``meta.team_agent``; it refuses to play another agent's slot.
"""
from typing import Optional

import numpy as np

from splash.ctf.config import CTFConfig
from splash.options import LOW_LEVEL_ACTIONS, OptionLevelPolicy
from splash.runtime.layout import layout_mismatch, obs_layout
from splash.runtime.model_file import RuntimeFileError, RuntimeModel, load_model

POLICY_KINDS = ("options_policy", "vanilla_policy")


def softmax(logits: np.ndarray) -> np.ndarray:
    """Row-wise softmax of (N, K) logits."""
    z = np.exp(logits - logits.max(axis=1, keepdims=True))
    return z / z.sum(axis=1, keepdims=True)


def choose(logits: np.ndarray, rng: Optional[np.random.Generator] = None) -> np.ndarray:
    """(N,) class per row: the argmax, or with ``rng`` one draw from the softmax of each row."""
    if rng is None:
        return np.argmax(logits, axis=1)
    cum = np.cumsum(softmax(logits), axis=1)
    u = rng.random((len(logits), 1)) * cum[:, -1:]
    return np.minimum((u >= cum).sum(axis=1), logits.shape[1] - 1)


def load_policy_model(path: str, cfg: CTFConfig) -> RuntimeModel:
    """A policy runtime file whose observation entries are ``cfg``'s (the bounds may differ: see above)."""
    model = load_model(path)
    if model.kind not in POLICY_KINDS:
        raise RuntimeFileError(path, "kind", f"kind is {model.kind!r}, expected one of {POLICY_KINDS}")
    problem = layout_mismatch(model.obs_layout, obs_layout(cfg), fields=("names", "team_size"))
    if problem:
        raise RuntimeFileError(path, "obs_layout", problem)
    return model


class VanillaBCPolicy:
    """Vanilla BC: each step one of `LOW_LEVEL_ACTIONS` from the network's 4 logits."""

    def __init__(self, model: RuntimeModel, n_games: int, sample: bool = False, seed: int = 0):
        self.model, self.n_games = model, n_games
        self.rng = np.random.default_rng(seed) if sample else None
        self._actions = np.asarray(LOW_LEVEL_ACTIONS, dtype=np.intp)

    def reset(self, games: Optional[np.ndarray] = None) -> None:
        """No memory to forget."""

    def act(self, raw_obs: np.ndarray) -> np.ndarray:
        logits = self.model.forward(self.model.normalize(raw_obs))
        return self._actions[choose(logits, self.rng)]


def decision_steps(model: RuntimeModel) -> int:
    """How many calls an options file's choice is kept for (its ``meta.decision_steps``; 1 if absent)."""
    k = model.meta.get("decision_steps", 1)
    if not isinstance(k, int) or isinstance(k, bool) or k < 1:
        raise ValueError(f"meta.decision_steps is {k!r}, expected an integer >= 1")
    return k


class BCOptionChooser:
    """An options file's choice of option: argmax (or a draw) over the network's 7 logits, made
    every call, or every ``decision_steps`` calls per game (then held; ``reset`` starts afresh)."""

    def __init__(self, model: RuntimeModel, cfg: CTFConfig, sample: bool = False, seed: int = 0):
        self.model = model
        self.rng = np.random.default_rng(seed) if sample else None
        # the caller's normalized observation is the network's when the bounds agree (the usual case)
        self._own_scale = layout_mismatch(model.obs_layout, obs_layout(cfg), fields=("low", "high")) is not None
        self.hold = decision_steps(model)
        self._held: Optional[np.ndarray] = None   # (n_games,) option held, and calls until the next choice
        self._due: Optional[np.ndarray] = None

    def reset(self, games: Optional[np.ndarray] = None) -> None:
        """The reset games choose afresh at their next call."""
        if self._due is not None:
            self._due[slice(None) if games is None else games] = 0

    def __call__(self, raw_obs: np.ndarray, norm_obs: np.ndarray) -> np.ndarray:
        if self.hold == 1:
            return self._choose(raw_obs, norm_obs)
        if self._due is None or len(self._due) != len(raw_obs):
            self._held = np.zeros(len(raw_obs), dtype=np.intp)
            self._due = np.zeros(len(raw_obs), dtype=np.int64)
        rows = np.flatnonzero(self._due <= 0)
        if rows.size:
            every = rows.size == len(raw_obs)
            self._held[rows] = self._choose(raw_obs if every else raw_obs[rows], norm_obs if every else norm_obs[rows])
            self._due[rows] = self.hold
        self._due -= 1
        return self._held.copy()

    def _choose(self, raw_obs: np.ndarray, norm_obs: np.ndarray) -> np.ndarray:
        x = self.model.normalize(raw_obs) if self._own_scale else norm_obs
        return choose(self.model.forward(x), self.rng)


def bc_policy(path: str, cfg: CTFConfig, n_games: int, sample: bool = False, seed: int = 0,
              agent: Optional[int] = None):
    """The policy of a runtime file: options-BC through `splash.options`, or vanilla BC."""
    model = load_policy_model(path, cfg)
    try:
        decision_steps(model)
    except ValueError as exc:
        raise RuntimeFileError(path, "field", str(exc)) from None
    own = model.meta.get("team_agent")
    if own is not None and agent is not None and own != agent % cfg.team_size:
        raise RuntimeFileError(path, "field", f"meta.team_agent is {own}: the policy of agent {own} of a team, "
                                              f"given to agent {agent % cfg.team_size}")
    if model.kind == "vanilla_policy":
        return VanillaBCPolicy(model, n_games, sample=sample, seed=seed)
    return OptionLevelPolicy(BCOptionChooser(model, cfg, sample, seed), cfg, n_games, agent)


def file_policy(mode: str, cfg: CTFConfig, agent: int, n_games: int, seed: int):
    """The ``policy:<file>`` spec (also ``bc:<file>`` and a bare path): the file's greedy policy."""
    return bc_policy(mode, cfg, n_games, sample=False, seed=seed, agent=agent)


def file_policy_sample(mode: str, cfg: CTFConfig, agent: int, n_games: int, seed: int):
    """The ``policy-sample:<file>`` spec (also ``bc-sample:<file>``): draws from the file's distribution."""
    return bc_policy(mode, cfg, n_games, sample=True, seed=seed, agent=agent)


file_policy.form = "policy:<file> (or bc:<file>)"
file_policy_sample.form = "policy-sample:<file> (or bc-sample:<file>)"
