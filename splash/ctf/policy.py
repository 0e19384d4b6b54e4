"""The policy interface the simulator tools drive, and ``make_policy`` to build one from a short spec.

A policy drives one agent slot in every one of ``n_games`` games: it maps that agent's unnormalized
observations (n_games, obs_dim) to ACTION_MAP indices (n_games,) int, or to continuous commands
(n_games, 2) float (desired speed m/s, desired relative heading deg). Per-game memory is forgotten
with ``reset(games)`` when the engine resets those games.

Options-level specs (``option:<name>``, ``demonstrator``) are built by the packages that define them,
imported only when such a spec is asked for.
"""
from typing import Optional, Protocol, runtime_checkable

import numpy as np

from splash.ctf.actions import N_ACTIONS, NOOP
from splash.ctf.config import CTFConfig
from splash.ctf.heuristics import MODES, BaseAttacker, BaseDefender, HeuristicCTFAgent

HEURISTICS = {"heuristic": HeuristicCTFAgent, "attacker": BaseAttacker, "defender": BaseDefender}
SPECS = tuple(f"{kind}:{mode}" for kind in HEURISTICS for mode in MODES) + ("noop", "random")
# specs that take a name: option:<attack|flank|avoid|retreat|guard|tag|noop>; the scripted demonstrator
SPEC_FORMS = SPECS + ("option:<name>", "demonstrator")
# a runtime policy file (splash.runtime): greedy, or drawing from the network's distribution
SPEC_FORMS += ("bc:<file>", "bc-sample:<file>")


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


def spec_file(spec: str) -> Optional[str]:
    """The file a policy spec reads (``bc:<file>``, ``bc-sample:<file>``), else None."""
    kind, _, mode = spec.strip().partition(":")
    return mode if kind in ("bc", "bc-sample") and mode else None


def make_policy(spec: str, cfg: CTFConfig, agent: int, n_games: int, seed: int) -> Policy:
    """Build a policy from ``spec`` (one of ``SPEC_FORMS``, e.g. "heuristic:hard", "option:guard",
    "demonstrator", "noop").

    Each agent slot gets its own random stream derived from (seed, agent), so two agents given the
    same seed still act independently, and a run is reproducible from its seed.
    """
    if not isinstance(spec, str):
        raise ValueError(f"policy spec {spec!r} is not a string; expected one of: {', '.join(SPEC_FORMS)}")
    agent_seed = int(np.random.SeedSequence([int(seed), int(agent)]).generate_state(1)[0])
    kind, _, mode = spec.strip().partition(":")
    if kind == "noop" and not mode:
        return NoopPolicy(n_games)
    if kind == "random" and not mode:
        return RandomPolicy(n_games, agent_seed)
    if kind in HEURISTICS and mode in MODES:
        return HEURISTICS[kind](cfg, agent, n_games, mode=mode, seed=agent_seed)
    if kind == "option":
        from splash.options import FixedOption, OptionLevelPolicy

        return OptionLevelPolicy(FixedOption(mode), cfg, n_games, agent)
    if kind == "demonstrator" and not mode:
        from splash.demos.demonstrator import demonstrator_policy

        return demonstrator_policy(cfg, agent, n_games, agent_seed)
    if spec_file(spec) is not None:
        from splash.runtime.policy import bc_policy   # imported on use: splash.runtime reads splash.ctf
        return bc_policy(mode, cfg, n_games, sample=kind == "bc-sample", seed=agent_seed, agent=agent)
    raise ValueError(f"unknown policy spec {spec!r}; expected one of: {', '.join(SPEC_FORMS)}")
