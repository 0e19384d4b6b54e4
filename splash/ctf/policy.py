"""The policy interface the simulator tools drive, and ``make_policy`` to build one from a short spec.

A policy drives one agent slot in every one of ``n_games`` games: it maps that agent's unnormalized
observations (n_games, obs_dim) to ACTION_MAP indices (n_games,) int, or to continuous commands
(n_games, 2) float (desired speed m/s, desired relative heading deg). Per-game memory is forgotten
with ``reset(games)`` when the engine resets those games.

This module owns the spec language; it builds only the simulator's own policies (heuristics, noop,
random). The packages above register the kinds they define (``option:<name>``, ``demonstrator``,
runtime files) as ``splash.policies`` entry points (setup.cfg), loaded when such a spec is asked for,
so the import arrow points down. A runtime policy file is named as ``policy:<file>`` (greedy),
``policy-sample:<file>`` (drawing from the network's distribution), the older ``bc:`` / ``bc-sample:``,
or by its bare path (``out/options_bc.npz``): the same spec wherever a policy is taken.
"""
import os
import sys
from typing import Callable, Dict, Optional, Protocol, Tuple, runtime_checkable

import numpy as np

from splash.ctf.actions import N_ACTIONS, NOOP
from splash.ctf.config import CTFConfig
from splash.ctf.heuristics import MODES, BaseAttacker, BaseDefender, HeuristicCTFAgent

HEURISTICS = {"heuristic": HeuristicCTFAgent, "attacker": BaseAttacker, "defender": BaseDefender}
SPECS = tuple(f"{kind}:{mode}" for kind in HEURISTICS for mode in MODES) + ("noop", "random")
# kinds whose argument is a runtime policy file; the "-sample" ones draw from its distribution
FILE_KINDS = ("policy", "policy-sample", "bc", "bc-sample")
FILE_SUFFIX = ".npz"
PLUGIN_GROUP = "splash.policies"
# (mode, cfg, agent, n_games, seed) -> Policy; a builder's ``form`` attribute is its spec form for help
Builder = Callable[[str, CTFConfig, int, int, int], "Policy"]


@runtime_checkable
class Policy(Protocol):
    def reset(self, games: Optional[np.ndarray] = None) -> None:
        """Forget per-game memory of all games, or of the masked / indexed ones."""

    def act(self, raw_obs: np.ndarray) -> np.ndarray:
        """(n_games, obs_dim) unnormalized observations -> (n_games,) int ACTION_MAP indices, or
        (n_games, 2) float (desired speed m/s, desired relative heading deg)."""


class NoopPolicy:
    """Always action 16 (speed 0): the idle opponent of the reference scenarios."""

    def __init__(self, n_games: int):
        self.n_games = n_games

    def reset(self, games: Optional[np.ndarray] = None) -> None:
        """No memory to forget."""

    def act(self, raw_obs: np.ndarray) -> np.ndarray:
        return np.full(len(raw_obs), NOOP, dtype=np.intp)


class RandomPolicy:
    """Uniform over the 17 discrete actions, from its own seeded generator."""

    def __init__(self, n_games: int, seed: int = 0):
        self.n_games = n_games
        self.rng = np.random.default_rng(seed)

    def reset(self, games: Optional[np.ndarray] = None) -> None:
        """No memory to forget."""

    def act(self, raw_obs: np.ndarray) -> np.ndarray:
        return self.rng.integers(0, N_ACTIONS, size=len(raw_obs)).astype(np.intp)


def _plugin_points() -> Dict[str, object]:
    from importlib.metadata import entry_points

    if sys.version_info >= (3, 10):
        points = entry_points(group=PLUGIN_GROUP)
    else:  # Python 3.9: entry_points() returns a dict of lists
        points = entry_points().get(PLUGIN_GROUP, [])
    return {ep.name: ep for ep in points}


def _builder(kind: str) -> Optional[Builder]:
    ep = _plugin_points().get(kind)
    return None if ep is None else ep.load()


def spec_forms() -> Tuple[str, ...]:
    """Every spec form this install understands, for help texts and error messages."""
    forms = list(SPECS)
    for name in sorted(_plugin_points()):
        try:
            forms.append(getattr(_builder(name), "form", f"{name}:<...>"))
        except ImportError:
            continue
    return tuple(dict.fromkeys(forms)) + (f"<file{FILE_SUFFIX}> (a runtime policy file's path)",)


def _split(spec: str) -> Tuple[str, str]:
    """(kind, argument) of a spec; a bare file path is ``policy:<path>``."""
    spec = spec.strip()
    kind, _, mode = spec.partition(":")
    if kind not in HEURISTICS and kind not in FILE_KINDS and (spec.endswith(FILE_SUFFIX) or os.sep in spec):
        return "policy", spec
    return kind, mode


def spec_file(spec: str) -> Optional[str]:
    """The runtime file a policy spec reads (``policy:<file>``, ``bc:<file>``, a bare path...), else None."""
    kind, mode = _split(spec)
    return mode if kind in FILE_KINDS and mode else None


def with_file(spec: str, path: str) -> str:
    """``spec`` reading ``path`` instead of its own file (same kind: greedy or sampling)."""
    kind, _ = _split(spec)
    return f"{kind}:{path}"


def make_policy(spec: str, cfg: CTFConfig, agent: int, n_games: int, seed: int) -> Policy:
    """Build a policy from ``spec`` (one of `spec_forms`, e.g. "heuristic:hard", "option:guard",
    "demonstrator", "noop", "policy:options_bc.npz", "out/options_bc.npz").

    Each agent slot gets its own random stream derived from (seed, agent), so two agents given the
    same seed still act independently, and a run is reproducible from its seed.
    """
    if not isinstance(spec, str):
        raise ValueError(f"policy spec {spec!r} is not a string; expected one of: {', '.join(spec_forms())}")
    agent_seed = int(np.random.SeedSequence([int(seed), int(agent)]).generate_state(1)[0])
    kind, mode = _split(spec)
    if kind == "noop" and not mode:
        return NoopPolicy(n_games)
    if kind == "random" and not mode:
        return RandomPolicy(n_games, agent_seed)
    if kind in HEURISTICS and mode in MODES:
        return HEURISTICS[kind](cfg, agent, n_games, mode=mode, seed=agent_seed)
    if kind in FILE_KINDS and not mode:
        raise ValueError(f"policy spec {spec!r} names no file; expected {kind}:<file{FILE_SUFFIX}>")
    builder = None if kind in HEURISTICS else _builder(kind)
    if builder is not None:
        return builder(mode, cfg, agent, n_games, agent_seed)
    raise ValueError(f"unknown policy spec {spec!r}; expected one of: {', '.join(spec_forms())}")
