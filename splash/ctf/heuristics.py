"""The 2024-IRL heuristic baselines (ctf.md §6): BaseAttacker, BaseDefender, Heuristic_CTF_Agent.

They are SPLASH's demonstrators and opponents, so they reproduce the 2024 behaviour including its
trajectory-changing [BUG]s (turned off by ``cfg.fixed``). One policy object drives one agent slot in
every game; all maths is numpy over games (branches become masks), and, as in the original, an agent
sees the world only through its own unnormalized observation, in its own polar frame: a point at
(distance d, bearing b) is the vector (x, y) = (d·cos b forward, d·sin b starboard).

Speed (trigonometry is most of the cost): vectors are separate x / y arrays of shape (G,); a
direction that is just a goal's bearing is discretized from the bearing itself (the same answer as
the original's atan2 of its unit vector); vector sums with avoidance terms are worked out only for
the games that have a threat in range.
"""
from functools import cached_property, lru_cache
from typing import Dict, Optional, Tuple

import numpy as np

from splash.ctf.actions import NOOP
from splash.ctf.config import CTFConfig
from splash.ctf.observation import obs_index

MODES = ("easy", "medium", "hard")
HALF_SPEED = (12, 14, 10)   # (straight, left −90°, right +90°) at half speed
FULL_SPEED = (4, 6, 2)
# an opponent at or beyond this distance, or at a NaN one, is never picked as "the nearest"
PICK_RANGE = 1000.0

Vec = Tuple[np.ndarray, np.ndarray]   # (forward, starboard) components, each (G,)


def unit(bearing: np.ndarray) -> Vec:
    """Unit vector toward a relative bearing (deg)."""
    rad = np.radians(bearing)
    return np.cos(rad), np.sin(rad)


def polar_to_rect(dist: np.ndarray, bearing: np.ndarray) -> Vec:
    """(distance, bearing deg) -> (forward, starboard) in the agent's frame."""
    c, s = unit(bearing)
    return dist * c, dist * s


def bang_bang(vec: Vec, speeds: Tuple[int, int, int], nan_action: int) -> np.ndarray:
    """Discretize a desired direction (ctf.md §6.1): within ±1° straight, else hard left / right."""
    return bang_bearing(np.degrees(np.arctan2(vec[1], vec[0])), speeds, nan_action)


def bang_bearing(rel: np.ndarray, speeds: Tuple[int, int, int], nan_action: int) -> np.ndarray:
    """``bang_bang`` of a vector given by its bearing in [−180, 180] (no trigonometry needed)."""
    straight, left, right = speeds
    act = np.where(rel > 1.0, right, np.where(rel < -1.0, left, straight))
    return np.where(np.isnan(rel), nan_action, act)


def opposite(bearing: np.ndarray) -> np.ndarray:
    """Bearing of −unit(b), with the sign-of-zero of atan2(−sin b, −cos b): 0 -> −180, −0 -> 180."""
    return np.where(np.signbit(bearing), bearing + 180.0, bearing - 180.0)


def avoid_vector(dist: np.ndarray, bearing: np.ndarray, threshold: float) -> Vec:
    """Unit vector away from the threats (K, G) closer than ``threshold``; 0 where there are none.

    Each threat pushes with weight threshold / d, as in the original; an absent threat has d = inf.
    """
    near = dist < threshold
    with np.errstate(all="ignore"):
        weight = np.where(near, threshold / dist, 0.0)
        c, s = unit(np.where(near, bearing, 0.0))
        sx, sy = (weight * c).sum(0), (weight * s).sum(0)
        norm = np.sqrt(sx * sx + sy * sy)
        hit = near.any(0)
        return np.where(hit, -sx / norm, 0.0), np.where(hit, -sy / norm, 0.0)


def _threatened(dist: np.ndarray, threshold: float) -> np.ndarray:
    """Indices of the games (columns) with a threat closer than ``threshold``."""
    return np.flatnonzero((dist < threshold).any(0))


@lru_cache(maxsize=None)
def _layout(team_size: int) -> Tuple[np.ndarray, Dict[str, slice]]:
    """Observation columns the heuristics read, and the rows each group lands in after gathering."""
    ix = obs_index(team_size)
    mates = [f"teammate_{k}" for k in range(team_size - 1)]
    opps = [f"opponent_{k}" for k in range(team_size)]
    groups = {name: [name] for name in ("has_flag", "on_side", "own_home_distance", "own_home_bearing",
                                        "opponent_home_distance", "opponent_home_bearing")}
    groups["wall_d"] = [f"wall_{i}_distance" for i in range(4)]
    groups["wall_b"] = [f"wall_{i}_bearing" for i in range(4)]
    for group, who in (("opp", opps), ("mate", mates)):
        for field, key in (("distance", "d"), ("bearing", "b"), ("has_flag", "flag"), ("is_tagged", "tag")):
            groups[f"{group}_{key}"] = [f"{w}_{field}" for w in who]
    columns, rows = [], {}
    for key, names in groups.items():
        rows[key] = slice(len(columns), len(columns) + len(names))
        columns += [ix[name] for name in names]
    return np.array(columns, dtype=np.intp), rows


class LocalView:
    """What one agent knows (ctf.md §6.1 ``update_state``), read from its raw observations (G, obs_dim).

    Flag positions follow the carriers: an opponent holding my flag *is* "my flag"; a teammate
    holding theirs is "their flag", and my own position (0, 0) if I hold it. Per-agent groups
    (opponents, walls) are (k, G) arrays, one row per member in observation order. Trigonometry,
    the dominant cost, is done lazily and once.
    """

    def __init__(self, raw: np.ndarray, team_size: int):
        self.raw, self.team_size = raw, team_size
        columns, rows = _layout(team_size)
        t = raw.T[columns]                       # (K, G) contiguous rows: fast column maths
        get = lambda key: t[rows[key]]           # noqa: E731 - tiny local accessor
        self.has_flag = get("has_flag")[0] != 0
        self.on_side = get("on_side")[0] != 0
        self.home_d, self.home_b = get("own_home_distance")[0], get("own_home_bearing")[0]
        self.opp_home_d, self.opp_home_b = get("opponent_home_distance")[0], get("opponent_home_bearing")[0]
        self.wall_d, self.wall_b = get("wall_d"), get("wall_b")
        self.opp_d, self.opp_b = get("opp_d"), get("opp_b")
        self.opp_tagged = get("opp_tag") != 0

        self.my_flag_d, self.my_flag_b, self.opp_has_flag = _follow_carrier(
            self.home_d, self.home_b, self.opp_d, self.opp_b, get("opp_flag") != 0)
        opp_d, opp_b, self.mate_has_flag = _follow_carrier(
            self.opp_home_d, self.opp_home_b, get("mate_d"), get("mate_b"), get("mate_flag") != 0)
        self.opp_flag_d = np.where(self.has_flag, 0.0, opp_d)
        self.opp_flag_b = np.where(self.has_flag, 0.0, opp_b)

    def subset(self, games: np.ndarray) -> "LocalView":
        """The same view for some games only (an index array)."""
        return LocalView(self.raw[games], self.team_size)

    @cached_property
    def opp_xy(self) -> Vec:
        """Opponents as (n, G) forward / starboard arrays."""
        return polar_to_rect(self.opp_d, self.opp_b)

    @cached_property
    def my_flag_unit(self) -> Vec:
        return unit(self.my_flag_b)

    @cached_property
    def my_flag(self) -> Vec:
        c, s = self.my_flag_unit
        return self.my_flag_d * c, self.my_flag_d * s


def _follow_carrier(home_d: np.ndarray, home_b: np.ndarray, d: np.ndarray, b: np.ndarray,
                    carrying: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(distance, bearing) of a flag: its home, or the last member (row) of the group carrying it."""
    for k in range(len(d)):
        home_d = np.where(carrying[k], d[k], home_d)
        home_b = np.where(carrying[k], b[k], home_b)
    return home_d, home_b, carrying.any(0)


def _wall_threats(view: LocalView, near: float, fixed: bool) -> Tuple[np.ndarray, np.ndarray]:
    """Walls closer than ``near`` within ±90° of the bow as (2, G) threats (d = inf: none).

    One wall from the pair (0, else 2), one from (1, else 3). [BUG] 2024 stores d·(d cos b, d sin b)
    and reads that pair back as (distance, bearing); ``fixed`` stores (d, b).
    """
    d, b = view.wall_d, view.wall_b
    close = (d < near) & (b > -90.0) & (b < 90.0)
    pick = np.where(close[[0, 1]], [[0], [1]], [[2], [3]])
    valid = np.take_along_axis(close, pick, 0)
    wd = np.where(valid, np.take_along_axis(d, pick, 0), np.inf)
    wb = np.where(valid, np.take_along_axis(b, pick, 0), 0.0)
    if not fixed and valid.any():
        d = wd[valid]
        wd[valid], wb[valid] = polar_to_rect(d * d, wb[valid])
    return wd, wb


def attacker_actions(view: LocalView, mode: str, fixed: bool) -> np.ndarray:
    """BaseAttacker (ctf.md §6.2): go for the flag, bring it home; (G,) action indices.

    Without a threat in range the direction is the goal's own bearing; the vector sum is worked
    out only for the threatened games.
    """
    homing = view.has_flag | view.mate_has_flag
    goal_b = np.where(homing, view.home_b, view.opp_flag_b)
    speeds = FULL_SPEED if mode == "hard" else HALF_SPEED
    act = bang_bearing(goal_b, speeds, speeds[0])
    if mode == "easy":
        return act
    if mode == "medium":
        games = _threatened(view.opp_d, 10.0)
        if games.size:
            gx, gy = unit(goal_b[games])
            ax, ay = avoid_vector(view.opp_d[:, games], view.opp_b[:, games], 10.0)
            act[games] = bang_bang((2.0 * gx + ax, 2.0 * gy + ay), speeds, speeds[0])
        return act

    wall_d, wall_b = _wall_threats(view, 10.0, fixed)
    dist, bearing = np.concatenate([view.opp_d, wall_d]), np.concatenate([view.opp_b, wall_b])
    games = _threatened(dist, 30.0)
    if not games.size:
        return act
    ax, ay = avoid_vector(dist[:, games], bearing[:, games], 30.0)
    gx, gy = unit(goal_b[games])
    homing = homing[games]
    with np.errstate(invalid="ignore"):
        cancels = ~homing & ((((gx + ax) == 0) & ((gy + ay) == 0)) | (
            (np.abs(np.abs(gx) - np.abs(ax)) <= 0.1) & (np.abs(np.abs(gy) - np.abs(ay)) <= 0.1)))
    pulled = bang_bang((1.25 * gx + ax, 1.25 * gy + ay), speeds, speeds[0])
    # an opponent dead ahead cancels the pull: swerve toward the farther side wall (bias to wall 2)
    top, bottom = view.wall_d[0, games], view.wall_d[2, games]
    to_top = top > 1.25 * bottom
    swerve = bang_bang(polar_to_rect(np.where(to_top, top, bottom),
                                     np.where(to_top, view.wall_b[0, games], view.wall_b[2, games])),
                       speeds, speeds[0])
    act[games] = np.where(cancels, swerve, pulled)
    return act


def defender_actions(view: LocalView, mode: str, fixed: bool,
                     flag_keepout: float = 10.0, catch_radius: float = 10.0) -> np.ndarray:
    """BaseDefender (ctf.md §6.3): guard my flag, chase its carrier; (G,) action indices."""
    if mode in ("easy", "medium"):
        toward = view.my_flag_d > flag_keepout + catch_radius + 1.0
        if mode == "medium":
            toward = toward | view.opp_has_flag
        return bang_bearing(np.where(toward, view.my_flag_b, opposite(view.my_flag_b)),
                            HALF_SPEED, HALF_SPEED[0])

    # target: nearest untagged opponent, else the nearest
    untagged_d = np.where(view.opp_tagged | ~(view.opp_d < PICK_RANGE), np.inf, view.opp_d)
    target = np.where(np.isfinite(untagged_d).any(0), np.argmin(untagged_d, 0), np.argmin(view.opp_d, 0))
    games = np.arange(len(target))
    ex, ey = polar_to_rect(view.opp_d[target, games], view.opp_b[target, games])
    target_tagged = view.opp_tagged[target, games]
    fx, fy = view.my_flag
    perimeter = 5.0 * flag_keepout

    with np.errstate(all="ignore"):
        # defend point: the point of segment flag -> enemy closest to me (the origin)
        vx, vy = ex - fx, ey - fy
        seg_len = np.sqrt(vx * vx + vy * vy)
        proj = (-fx * vx - fy * vy) / seg_len
        before, beyond = proj <= 0, proj >= seg_len
        dx = np.where(before, fx, np.where(beyond, ex, fx + vx / seg_len * proj))
        dy = np.where(before, fy, np.where(beyond, ey, fy + vy / seg_len * proj))
        ox, oy = dx - fx, dy - fy
        defend_dist = np.sqrt(ox * ox + oy * oy)
        # [BUG] 2024 steps from the flag *away* from the defend point; fixed steps toward it
        step = (1.0 if fixed else -1.0) * perimeter / defend_dist
        rx, ry = fx + ox * step, fy + oy * step
    use_rim = (defend_dist > perimeter) | target_tagged
    outside = (seg_len > perimeter) | target_tagged
    x = np.where(outside, np.where(use_rim, rx, dx), ex)
    y = np.where(outside, np.where(use_rim, ry, dy), ey)
    # chasing a carrier: the unit vector toward it
    tx, ty = view.my_flag_unit
    x, y = np.where(view.opp_has_flag, tx, x), np.where(view.opp_has_flag, ty, y)
    wall_d, wall_b = _wall_threats(view, 7.0, fixed)
    near = _threatened(wall_d, 10.0)
    if near.size:
        wx, wy = avoid_vector(wall_d[:, near], wall_b[:, near], 10.0)
        x[near] += wx
        y[near] += wy
    return bang_bang((x, y), FULL_SPEED, NOOP)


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
        # [BUG] "opp_x + my_x / 2", not the midpoint, and remembered from the first call of each game
        first = np.flatnonzero(np.isnan(self.scrimmage))
        if first.size:
            opp_x = polar_to_rect(view.opp_flag_d[first], view.opp_flag_b[first])[0]
            self.scrimmage[first] = opp_x + view.my_flag[0][first] / 2.0
        fx, fy = view.my_flag
        cx, cy = view.opp_xy[0].mean(0) - fx, view.opp_xy[1].mean(0) - fy
        flag_gap = np.sqrt(cx * cx + cy * cy)
        close = (flag_gap < 30.0) & (~view.opp_tagged).any(0)

        if self.mode == "easy":
            defend = close
        else:
            defend = ~view.has_flag & (view.opp_has_flag | close)
        attack = ~defend
        if self.mode == "medium":
            patrol = attack & ~view.has_flag & ~(flag_gap > 50.0)
            attack &= ~patrol
        out = np.empty(self.n_games, dtype=np.intp)
        # a branch is worked out only if some game takes it (each is a pure function of the view)
        if attack.any():
            out[attack] = attacker_actions(view, self.mode, self.cfg.fixed)[attack]
        if defend.any():
            out[defend] = defender_actions(view, self.mode, self.cfg.fixed,
                                           self.flag_keepout, self.catch_radius)[defend]
        if self.mode == "medium":
            uniforms = self.rng.random((self.n_games, 3))
            if patrol.any():
                out[patrol] = self._random_defence(view, uniforms, np.flatnonzero(patrol))
        return out

    def _random_defence(self, view: LocalView, uniforms: np.ndarray, games: np.ndarray) -> np.ndarray:
        """Medium's patrol for the indexed games (ctf.md §6.4)."""
        act = np.full(len(games), FULL_SPEED[0], dtype=np.intp)
        # [BUG] on its own side the original's direction is undefined; its error path says "full ahead"
        steer = np.ones(len(games), bool) if self.cfg.fixed else ~view.on_side[games]
        if steer.any():
            sub = view.subset(games[steer])
            if self.cfg.fixed:   # the forward distance to the flags' midpoint, every step
                span = (polar_to_rect(sub.opp_home_d, sub.opp_home_b)[0]
                        + polar_to_rect(sub.home_d, sub.home_b)[0]) / 2.0
            else:
                span = self.scrimmage[games[steer]]
            act[steer] = self._patrol(sub, uniforms[games[steer]], span)
        return act

    def _patrol(self, view: LocalView, uniforms: np.ndarray, span: np.ndarray) -> np.ndarray:
        """A random point ahead (25 %), else the nearest opponent or my flag; dodge when off side."""
        u_point, u_choice, u_span = uniforms.T
        games = np.arange(len(span))
        nearest = np.argmin(np.where(view.opp_d < PICK_RANGE, view.opp_d, np.inf), 0)
        ex, ey = unit(view.opp_b[nearest, games])
        tx, ty = view.my_flag_unit
        ahead = u_point < 0.25
        enemy = ~ahead & (u_choice < 0.5)
        flag = ~ahead & ~enemy & (view.my_flag_d > self.flag_keepout + 2.0)
        x = np.where(ahead, u_choice * span,
                     np.where(enemy, ex, np.where(flag, tx, u_span * (span - self.defensiveness))))
        y = np.where(enemy, ey, np.where(flag, ty, 0.0))
        off_side = ~view.on_side
        ax, ay = avoid_vector(view.opp_d, view.opp_b, 15.0)
        return bang_bang((x + np.where(off_side, ax, 0.0), y + np.where(off_side, ay, 0.0)), HALF_SPEED, NOOP)


Heuristic_CTF_Agent = HeuristicCTFAgent  # pyquaticus' name for it
