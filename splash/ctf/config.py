"""Game configuration shared by the engine, the observation, the heuristics and the tools.

One frozen object so that every part of a run (engine, observation bounds, policies, the MOOS bridge)
reads the same numbers. Values the profile changes (the Heron's top speed) default to ``None`` and are
resolved in ``__post_init__``, so ``CTFConfig(profile="heron")`` is complete and an explicit value
still wins.
"""
import dataclasses
import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Dict, Optional, Tuple

import numpy as np

# profile -> what its dynamics are faithful to (one line each; shown by `splash sim play --help`)
PROFILE_DOCS = {
    "splash2024": "pyquaticus 2024-IRL, the SPLASH paper's simulator, its quirks kept (ctf.md §2.1)",
    "heron": "MOOS-IvP 24.8 uSimMarineV22 + pMarinePIDV22 with the Heron settings",
    "heron-pyquaticus": "pyquaticus 2025's Heron model (ctf.md §2.2; `heron` before issue 16)",
    "heron-legacy": "deprecated uSimMarine + pMarinePID, Heron settings (charles-2025 --sim)",
}
PROFILES = tuple(PROFILE_DOCS)
HERON_PROFILES = ("heron", "heron-pyquaticus", "heron-legacy")

# profile -> default top speed (m/s): 2024 sim global max_speed; Heron dynamics max (ctf.md §2.2)
_PROFILE_MAX_SPEED = {"splash2024": 1.5, **{name: 2.0 for name in HERON_PROFILES}}


_COUNTS = ("team_size", "sim_speedup", "max_score")
_LENGTHS = ("max_time", "tau", "agent_radius", "catch_radius", "flag_keepout", "max_speed", "tag_cooldown")
_SWITCHES = ("teleport_on_tag", "tag_on_wall_collision", "fixed", "varied_start")


def readonly(a: np.ndarray) -> np.ndarray:
    """``a`` made read-only (tables shared by every game and cached per configuration)."""
    a.setflags(write=False)
    return a


def _is_integer(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _is_real(value: object) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _require(name: str, value: object, ok: bool, what: str) -> None:
    if not ok:
        raise ValueError(f"CTFConfig.{name}: {value!r} must be {what}")


@dataclass(frozen=True)
class CTFConfig:
    """Rules, geometry and timing of one capture-the-flag setting (defaults: SPLASH rollouts, 2v2)."""

    profile: str = "splash2024"
    team_size: int = 2
    max_time: float = 750.0
    max_score: int = 10
    world_size: Tuple[float, float] = (160.0, 80.0)
    tau: float = 0.1
    sim_speedup: int = 1
    agent_radius: float = 2.0
    catch_radius: float = 10.0
    flag_keepout: float = 5.0
    max_speed: Optional[float] = None
    tag_cooldown: float = 30.0
    teleport_on_tag: bool = False
    tag_on_wall_collision: bool = False
    fixed: bool = False
    # seeded varied start (CTFGame.reset): spawns and headings jittered inside each team's half, so
    # that N games of deterministic policies are N different games (used by BC eval, demos, rollouts)
    varied_start: bool = False

    def __post_init__(self) -> None:
        if self.profile not in PROFILES:
            raise ValueError(f"CTFConfig.profile: {self.profile!r} is not one of {PROFILES}")
        if self.max_speed is None:
            object.__setattr__(self, "max_speed", _PROFILE_MAX_SPEED[self.profile])
        try:
            size = tuple(float(v) for v in self.world_size)
        except (TypeError, ValueError):
            size = ()
        _require("world_size", self.world_size,
                 len(size) == 2 and all(math.isfinite(v) and v > 0 for v in size), "two positive lengths (W, H)")
        object.__setattr__(self, "world_size", size)
        # plain int / float / bool values, so that a config built from numpy scalars still saves as JSON
        for name in _COUNTS:
            value = getattr(self, name)
            _require(name, value, _is_integer(value) and value >= 1, "an integer >= 1")
            object.__setattr__(self, name, int(value))
        for name in _LENGTHS:
            value = getattr(self, name)
            _require(name, value, _is_real(value) and math.isfinite(value) and value > 0,
                     "a finite positive number")
            object.__setattr__(self, name, float(value))
        for name in _SWITCHES:
            value = getattr(self, name)
            _require(name, value, isinstance(value, (bool, np.bool_)), "True or False")
            object.__setattr__(self, name, bool(value))
        _require("max_time", self.max_time, math.isfinite(self.max_time / self.step_dt),
                 "a number of seconds the game clock can count in steps")

    # ---- derived values -------------------------------------------------------------------------
    @property
    def n_agents(self) -> int:
        """Agents per game, blue first then red."""
        return 2 * self.team_size

    @property
    def width(self) -> float:
        return self.world_size[0]

    @property
    def height(self) -> float:
        return self.world_size[1]

    @cached_property
    def team_of(self) -> np.ndarray:
        """(n_agents,) int team per agent: 0 = blue, 1 = red."""
        return readonly(np.repeat(np.arange(2), self.team_size))

    @cached_property
    def flag_home(self) -> np.ndarray:
        """(2, 2) flag home per team; 2024 sides: blue defends the right half (7/8 W, H/2)."""
        w, h = self.world_size
        return readonly(np.array([[7.0 / 8.0 * w, h / 2.0], [w / 8.0, h / 2.0]]))

    @property
    def scrimmage_x(self) -> float:
        """The scrimmage line is the vertical x = W/2."""
        return self.width / 2.0

    @property
    def step_dt(self) -> float:
        """Game time one ``step()`` advances: sim_speedup motion updates of tau each."""
        return self.tau * self.sim_speedup

    @property
    def max_steps(self) -> int:
        """Steps of a game that runs out of time: the first step whose clock reaches max_time.

        Counted, not compared on the clock, so that 100 s at 10 Hz is exactly 1000 steps however
        the division max_time / step_dt rounds.
        """
        steps = self.max_time / self.step_dt
        nearest = round(steps)
        counted = nearest if abs(steps - nearest) <= 1e-9 * max(1.0, steps) else math.ceil(steps)
        return max(1, int(counted))   # a game lasts at least one step

    @property
    def action_speeds(self) -> Tuple[float, float]:
        """(full, half) speed of the discrete actions: 1.5 / 0.75 in 2024, 1.0 / 0.5 x max for Heron."""
        return float(self.max_speed), 0.5 * float(self.max_speed)

    @property
    def distance_bound(self) -> float:
        """Upper bound of observed distances (2024-IRL): field diagonal + 10 m."""
        return float(np.hypot(*self.world_size)) + 10.0

    @property
    def obs_dim(self) -> int:
        """2024-IRL observation length: 20 own entries + 7 per other agent."""
        return 20 + 7 * (self.n_agents - 1)


def config_to_dict(cfg: CTFConfig) -> Dict[str, Any]:
    """CTFConfig -> plain JSON-able dict of its fields (what traces and trajectories store)."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(cfg).items()}


def config_from_dict(fields: Any) -> CTFConfig:
    """CTFConfig from stored fields; a ValueError names the bad field."""
    if not isinstance(fields, dict):
        raise ValueError(f"field 'config': {fields!r:.60} is not a JSON object of CTFConfig fields")
    try:
        return CTFConfig(**fields)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"field 'config': {exc}") from None
