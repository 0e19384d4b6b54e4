"""The 2024-IRL heuristic baselines (ctf.md §6): BaseAttacker, BaseDefender, Heuristic_CTF_Agent.

They are SPLASH's demonstrators and opponents, so they reproduce the 2024 behaviour including its
trajectory-changing [BUG]s (turned off by ``cfg.fixed``). One policy object drives one agent slot in
every game; all maths is numpy over games (branches become masks), and, as in the original, an agent
sees the world only through its own unnormalized observation, in its own polar frame: a point at
(distance d, bearing b) is the vector (d·cos b forward, d·sin b starboard).
"""
from typing import Optional, Tuple

import numpy as np

from splash.ctf.config import CTFConfig
from splash.ctf.observation import N_OWN, OTHER_FIELDS, obs_index, other_blocks

MODES = ("easy", "medium", "hard")
HALF_SPEED = (12, 14, 10)   # (straight, left −90°, right +90°) at half speed
FULL_SPEED = (4, 6, 2)
NOOP = 16

_D, _B = OTHER_FIELDS.index("distance"), OTHER_FIELDS.index("bearing")
_HAS_FLAG, _TAGGED = OTHER_FIELDS.index("has_flag"), OTHER_FIELDS.index("is_tagged")


def polar_to_rect(dist: np.ndarray, bearing: np.ndarray) -> np.ndarray:
    """(distance, bearing deg) -> (..., 2) vector (forward, starboard) in the agent's frame."""
    rad = np.radians(bearing)
    return np.stack([dist * np.cos(rad), dist * np.sin(rad)], -1)


def bang_bang(vec: np.ndarray, speeds: Tuple[int, int, int], nan_action: int) -> np.ndarray:
    """Discretize a desired direction (ctf.md §6.1): within ±1° straight, else hard left / right."""
    rel = np.degrees(np.arctan2(vec[..., 1], vec[..., 0]))
    straight, left, right = speeds
    act = np.where(rel > 1.0, right, np.where(rel < -1.0, left, straight))
    return np.where(np.isnan(rel), nan_action, act)


def avoid_vector(dist: np.ndarray, bearing: np.ndarray, threshold: float,
                 valid: Optional[np.ndarray] = None) -> np.ndarray:
    """Unit vector away from the threats (G, K) closer than ``threshold``, weighted threshold/d; 0 if none."""
    near = dist < threshold
    if valid is not None:
        near &= valid
    with np.errstate(all="ignore"):
        push = np.where(near, threshold / dist, 0.0)[..., None] * polar_to_rect(1.0, bearing)
        total = push.sum(-2)
        norm = np.sqrt(total[..., 0] ** 2 + total[..., 1] ** 2)[..., None]
        return np.where(near.any(-1)[..., None], -total / norm, 0.0)


class LocalView:
    """What one agent knows (ctf.md §6.1 ``update_state``), read from its raw observations (G, obs_dim).

    Flag positions follow the carriers: an opponent holding my flag *is* "my flag"; a teammate
    holding theirs is "their flag", and my own position (0, 0) if I hold it.
    """

    def __init__(self, raw: np.ndarray, team_size: int):
        ix = obs_index(team_size)
        col = lambda name: raw[:, ix[name]]  # noqa: E731 - tiny local accessor
        self.raw, self.col = raw, col
        self.has_flag = col("has_flag") != 0
        self.on_side = col("on_side") != 0
        self.home_d, self.home_b = col("own_home_distance"), col("own_home_bearing")
        self.wall_d = raw[:, [ix[f"wall_{i}_distance"] for i in range(4)]]
        self.wall_b = raw[:, [ix[f"wall_{i}_bearing"] for i in range(4)]]

        blocks = other_blocks(raw, team_size)
        mates, opps = blocks[:, :team_size - 1], blocks[:, team_size - 1:]
        self.opp_d, self.opp_b = opps[..., _D], opps[..., _B]
        self.opp_tagged = opps[..., _TAGGED] != 0

        self.my_flag_d, self.my_flag_b, self.opp_has_flag = _follow_carrier(opps, self.home_d, self.home_b)
        opp_d, opp_b, self.mate_has_flag = _follow_carrier(
            mates, col("opponent_home_distance"), col("opponent_home_bearing"))
        self.opp_flag_d = np.where(self.has_flag, 0.0, opp_d)
        self.opp_flag_b = np.where(self.has_flag, 0.0, opp_b)
        self.my_flag = polar_to_rect(self.my_flag_d, self.my_flag_b)
        self.opp_flag = polar_to_rect(self.opp_flag_d, self.opp_flag_b)


def _follow_carrier(blocks: np.ndarray, home_d: np.ndarray, home_b: np.ndarray):
    """(distance, bearing) of a flag: its home, or the last agent in ``blocks`` carrying it."""
    carrying = blocks[..., _HAS_FLAG] != 0
    any_carrier = carrying.any(-1)
    if blocks.shape[1] == 0:
        return home_d, home_b, any_carrier
    last = blocks.shape[1] - 1 - np.argmax(carrying[:, ::-1], axis=1)
    rows = np.arange(len(blocks))
    return (np.where(any_carrier, blocks[rows, last, _D], home_d),
            np.where(any_carrier, blocks[rows, last, _B], home_b), any_carrier)


def _wall_threats(view: LocalView, near: float, fixed: bool) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Walls closer than ``near`` within ±90° of the bow as (dist, bearing, valid) (G, 2) threats.

    One wall from the pair (0 or else 2) and one from (1 or else 3). [BUG] 2024 stores d·(d cos b,
    d sin b) and reads that pair back as (distance, bearing); ``fixed`` stores (d, b).
    """
    d, b = view.wall_d, view.wall_b
    close = (d < near) & (b > -90.0) & (b < 90.0)
    pick = np.stack([np.where(close[:, 0], 0, 2), np.where(close[:, 1], 1, 3)], -1)
    valid = np.take_along_axis(close, pick, 1)
    d, b = np.take_along_axis(d, pick, 1), np.take_along_axis(b, pick, 1)
    if not fixed:
        rect = d[..., None] * polar_to_rect(d, b)
        d, b = rect[..., 0], rect[..., 1]
    return d, b, valid


def attacker_actions(view: LocalView, mode: str, fixed: bool) -> np.ndarray:
    """BaseAttacker (ctf.md §6.2): go for the flag, bring it home; (G,) action indices."""
    homing = view.has_flag | view.mate_has_flag
    if mode == "easy":
        goal_b = np.where(homing, view.home_b, view.opp_flag_b)
        return bang_bang(polar_to_rect(1.0, goal_b), HALF_SPEED, HALF_SPEED[0])
    if mode == "medium":
        goal_b = np.where(homing, view.home_b, view.opp_flag_b)
        vec = 2.0 * polar_to_rect(1.0, goal_b) + avoid_vector(view.opp_d, view.opp_b, 10.0)
        return bang_bang(vec, HALF_SPEED, HALF_SPEED[0])

    wall_d, wall_b, wall_ok = _wall_threats(view, 10.0, fixed)
    valid = np.concatenate([np.ones(view.opp_d.shape, bool), wall_ok], 1)
    avoid = avoid_vector(np.concatenate([view.opp_d, wall_d], 1),
                         np.concatenate([view.opp_b, wall_b], 1), 30.0, valid)
    home = 1.25 * polar_to_rect(1.0, view.home_b) + avoid
    goal = polar_to_rect(1.0, view.opp_flag_b)
    with np.errstate(invalid="ignore"):
        cancels = ~((goal + avoid) != 0).any(-1) | (np.abs(np.abs(goal) - np.abs(avoid)) <= 0.1).all(-1)
    # an opponent dead ahead cancels the pull: swerve toward the farther side wall (bias to wall 2)
    top, bottom = view.wall_d[:, 0], view.wall_d[:, 2]
    side = np.where((top > 1.25 * bottom)[:, None], polar_to_rect(top, view.wall_b[:, 0]),
                    polar_to_rect(bottom, view.wall_b[:, 2]))
    attack = np.where(cancels[:, None], side, 1.25 * goal + avoid)
    return bang_bang(np.where(homing[:, None], home, attack), FULL_SPEED, FULL_SPEED[0])


def defender_actions(view: LocalView, mode: str, fixed: bool,
                     flag_keepout: float = 10.0, catch_radius: float = 10.0) -> np.ndarray:
    """BaseDefender (ctf.md §6.3): guard my flag, chase its carrier; (G,) action indices."""
    to_flag = polar_to_rect(1.0, view.my_flag_b)
    if mode in ("easy", "medium"):
        far = view.my_flag_d > flag_keepout + catch_radius + 1.0
        vec = np.where(far[:, None], to_flag, -to_flag)
        if mode == "medium":
            vec = np.where(view.opp_has_flag[:, None], to_flag, vec)
        return bang_bang(vec, HALF_SPEED, HALF_SPEED[0])

    rows = np.arange(len(view.opp_d))
    untagged_d = np.where(view.opp_tagged | ~(view.opp_d < 1000.0), np.inf, view.opp_d)
    target = np.where(np.isfinite(untagged_d).any(1), np.argmin(untagged_d, 1), np.argmin(view.opp_d, 1))
    enemy = polar_to_rect(view.opp_d[rows, target], view.opp_b[rows, target])
    target_tagged = view.opp_tagged[rows, target]
    flag = view.my_flag
    perimeter = 5.0 * flag_keepout

    with np.errstate(all="ignore"):
        # defend point: closest point to me (the origin) on the segment flag -> enemy
        seg = enemy - flag
        seg_len = np.sqrt((seg ** 2).sum(-1))
        proj = (-flag * seg).sum(-1) / seg_len
        inner = flag + seg / seg_len[:, None] * proj[:, None]
        defend = np.where((proj <= 0)[:, None], flag, np.where((proj >= seg_len)[:, None], enemy, inner))
        to_defend = defend - flag
        defend_dist = np.sqrt((to_defend ** 2).sum(-1))
        # [BUG] 2024 steps from the flag *away* from the defend point; fixed steps toward it
        step = (to_defend if fixed else -to_defend) / defend_dist[:, None]
        rim = flag + step * perimeter
    guide = np.where(((defend_dist > perimeter) | target_tagged)[:, None], rim, defend)
    guide = np.where(((seg_len > perimeter) | target_tagged)[:, None], guide, enemy)
    vec = np.where(view.opp_has_flag[:, None], to_flag, guide)
    wall_d, wall_b, wall_ok = _wall_threats(view, 7.0, fixed)
    vec = vec + avoid_vector(wall_d, wall_b, 10.0, wall_ok)
    return bang_bang(vec, FULL_SPEED, NOOP)


class _Heuristic:
    """One heuristic driving agent slot ``agent`` in ``n_games`` games."""

    def __init__(self, cfg: CTFConfig, agent: int, n_games: int, mode: str = "easy", seed: int = 0):
        if mode not in MODES:
            raise ValueError(f"heuristic mode {mode!r} is not one of {MODES}")
        if not 0 <= agent < cfg.n_agents:
            raise ValueError(f"agent {agent} outside 0..{cfg.n_agents - 1}")
        self.cfg, self.agent, self.n_games, self.mode = cfg, agent, n_games, mode
        self.rng = np.random.default_rng(seed)

    def reset(self, games: Optional[np.ndarray] = None) -> None:
        """Forget per-game memory (the base heuristics have none)."""

    def act(self, raw_obs: np.ndarray) -> np.ndarray:
        """(n_games, obs_dim) unnormalized observations of this agent -> (n_games,) action indices."""
        raw = np.asarray(raw_obs, dtype=float)
        if raw.shape != (self.n_games, self.cfg.obs_dim):
            raise ValueError(f"{type(self).__name__}.act: observations of shape {raw.shape}, "
                             f"expected ({self.n_games}, {self.cfg.obs_dim})")
        return self._decide(LocalView(raw, self.cfg.team_size)).astype(np.intp)

    def _decide(self, view: LocalView) -> np.ndarray:
        raise NotImplementedError


class BaseAttacker(_Heuristic):
    """ctf.md §6.2."""

    def _decide(self, view: LocalView) -> np.ndarray:
        return attacker_actions(view, self.mode, self.cfg.fixed)


class BaseDefender(_Heuristic):
    """ctf.md §6.3, with the 2024 constructor defaults flag_keepout 10 (not the env's 5), catch_radius 10."""

    def __init__(self, cfg: CTFConfig, agent: int, n_games: int, mode: str = "easy", seed: int = 0,
                 flag_keepout: float = 10.0, catch_radius: float = 10.0):
        super().__init__(cfg, agent, n_games, mode, seed)
        self.flag_keepout, self.catch_radius = flag_keepout, catch_radius

    def _decide(self, view: LocalView) -> np.ndarray:
        return defender_actions(view, self.mode, self.cfg.fixed, self.flag_keepout, self.catch_radius)


class HeuristicCTFAgent(_Heuristic):
    """Heuristic_CTF_Agent (ctf.md §6.4): attack or defend by where the opponents' centre of mass is.

    In medium mode each ``act`` draws (n_games, 3) uniforms from ``self.rng`` for the random
    defence. Per-game memory: that defence's "scrimmage" span, fixed at the first call [BUG].
    """

    def __init__(self, cfg: CTFConfig, agent: int, n_games: int, mode: str = "easy", seed: int = 0,
                 flag_keepout: float = 10.0, catch_radius: float = 10.0, defensiveness: float = 20.0):
        super().__init__(cfg, agent, n_games, mode, seed)
        self.flag_keepout, self.catch_radius, self.defensiveness = flag_keepout, catch_radius, defensiveness
        self.scrimmage = np.full(n_games, np.nan)

    def reset(self, games: Optional[np.ndarray] = None) -> None:
        """Forget the remembered scrimmage span of all games, or of the masked / indexed ones."""
        self.scrimmage[slice(None) if games is None else games] = np.nan

    def _decide(self, view: LocalView) -> np.ndarray:
        # [BUG] "opp_x + my_x / 2", not the midpoint, and only once per game
        first = np.isnan(self.scrimmage)
        self.scrimmage[first] = (view.opp_flag[first, 0] + view.my_flag[first, 0] / 2.0)
        centre = polar_to_rect(view.opp_d, view.opp_b).mean(1)
        flag_gap = np.sqrt(((centre - view.my_flag) ** 2).sum(-1))
        close = (flag_gap < 30.0) & (~view.opp_tagged).any(1)
        far = flag_gap > 50.0

        attack = attacker_actions(view, self.mode, self.cfg.fixed)
        defend = defender_actions(view, self.mode, self.cfg.fixed, self.flag_keepout, self.catch_radius)
        if self.mode == "easy":
            return np.where(close, defend, attack)
        if self.mode == "hard":
            fallback = attack
        else:
            fallback = self._random_defence(view, self.rng.random((self.n_games, 3)))
        return np.select([view.has_flag, view.opp_has_flag, close, far],
                         [attack, defend, defend, attack], fallback)

    def _random_defence(self, view: LocalView, uniforms: np.ndarray) -> np.ndarray:
        """Medium's patrol: a random point ahead, the nearest opponent, or my flag (ctf.md §6.4)."""
        u_point, u_choice, u_span = uniforms.T
        if self.cfg.fixed:
            span = (view.col("opponent_home_distance") * np.cos(np.radians(view.col("opponent_home_bearing")))
                    + view.home_d * np.cos(np.radians(view.home_b))) / 2.0
        else:
            span = self.scrimmage
        ahead = np.stack([u_choice * span, np.zeros_like(span)], -1)
        ahead_short = np.stack([u_span * (span - self.defensiveness), np.zeros_like(span)], -1)
        rows = np.arange(len(span))
        nearest = np.argmin(np.where(view.opp_d < 1000.0, view.opp_d, np.inf), 1)
        to_enemy = polar_to_rect(1.0, view.opp_b[rows, nearest])
        to_flag = polar_to_rect(1.0, view.my_flag_b)
        flag_far = view.my_flag_d > self.flag_keepout + 2.0
        goal = np.where((u_point < 0.25)[:, None], ahead,
                        np.where((u_choice < 0.5)[:, None], to_enemy,
                                 np.where(flag_far[:, None], to_flag, ahead_short)))
        off_side = ~view.on_side
        direction = goal + np.where(off_side[:, None], avoid_vector(view.opp_d, view.opp_b, 15.0), 0.0)
        act = bang_bang(direction, HALF_SPEED, NOOP)
        # [BUG] on own side the original's direction is undefined and its error path says "full ahead"
        return act if self.cfg.fixed else np.where(off_side, act, FULL_SPEED[0])


Heuristic_CTF_Agent = HeuristicCTFAgent  # pyquaticus' name for it
