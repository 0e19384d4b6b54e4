"""The 2024-IRL agent-relative observation vector (ctf.md §4), for every agent of every game at once.

The order and bounds are those SPLASH's demonstrations and reward network were built on, so they are
fixed facts, not choices: 20 own entries, then 7 per other agent (teammates, then opponents, each in
id order). The heuristics and the MOOS bridge read entries by name through ``obs_index`` /
``obs_dict`` / ``other_blocks`` rather than by magic offsets.
"""
import sys
import threading
from functools import lru_cache
from typing import Dict, List, Optional, Tuple

import numpy as np

from splash.ctf.config import CTFConfig, readonly

OWN_NAMES = (
    "opponent_home_bearing", "opponent_home_distance",
    "own_home_bearing", "own_home_distance",
    "wall_0_bearing", "wall_0_distance", "wall_1_bearing", "wall_1_distance",
    "wall_2_bearing", "wall_2_distance", "wall_3_bearing", "wall_3_distance",
    "scrimmage_line_bearing", "scrimmage_line_distance",
    "has_flag", "on_side", "tagging_cooldown", "is_tagged",
    "team_score", "opponent_score",
)
OTHER_FIELDS = ("bearing", "distance", "relative_heading", "has_flag", "on_side",
                "tagging_cooldown", "is_tagged")
N_OWN = len(OWN_NAMES)
N_OTHER = len(OTHER_FIELDS)

# world walls, indexed by the per-team order below: top (y=H), right (x=W), bottom (y=0), left (x=0)
_TOP, _RIGHT, _BOTTOM, _LEFT = range(4)
_WALL_COMPASS = np.array([0.0, 90.0, 180.0, -90.0, 0.0])   # from inside the field; 5th: scrimmage line


def obs_names(team_size: int) -> List[str]:
    """Entry names in ctf.md §4.3 order: 20 + 7·(2n−1) names (41 for 2v2)."""
    names = list(OWN_NAMES)
    others = [f"teammate_{k}" for k in range(team_size - 1)] + [f"opponent_{k}" for k in range(team_size)]
    for who in others:
        names += [f"{who}_{field}" for field in OTHER_FIELDS]
    return names


def obs_index(team_size: int) -> Dict[str, int]:
    """Name -> column of the observation vector."""
    return {name: i for i, name in enumerate(obs_names(team_size))}


def obs_dict(row: np.ndarray, team_size: int) -> Dict[str, float]:
    """One agent's observation vector as an ordered name -> value dict (for logs, bridges, debugging)."""
    names = obs_names(team_size)
    row = np.asarray(row, dtype=float)
    if row.shape != (len(names),):
        raise ValueError(f"observation row has shape {row.shape}, expected ({len(names)},) for team size {team_size}")
    return dict(zip(names, row.tolist()))


def other_blocks(obs: np.ndarray, team_size: int) -> np.ndarray:
    """View of the per-other-agent entries as (..., 2n−1, 7): teammates first, then opponents."""
    return obs[..., N_OWN:].reshape(obs.shape[:-1] + (2 * team_size - 1, N_OTHER))


def obs_bounds(cfg: CTFConfig) -> Tuple[np.ndarray, np.ndarray]:
    """(low, high) raw bounds per entry (ctf.md §4.1); normalization maps them onto [−1, 1]."""
    angle, dist = (-180.0, 180.0), (0.0, cfg.distance_bound)
    boolean, cooldown, score = (0.0, 1.0), (0.0, float(cfg.tag_cooldown)), (0.0, float(cfg.max_score))
    own = [angle, dist] * 7 + [boolean, boolean, cooldown, boolean, score, score]
    own[13] = (0.0, cfg.width / 2.0)  # scrimmage-line distance
    other = [angle, dist, angle, boolean, boolean, cooldown, boolean]
    box = np.array(own + other * (cfg.n_agents - 1), dtype=float)
    return box[:, 0].copy(), box[:, 1].copy()


class _ReusedOutputs:
    """Batch-sized result arrays, reused once nothing but this pool refers to them.

    A fresh multi-megabyte array costs more in page faults than normalizing it (the allocator gives
    such blocks back to the system when they are freed, so every call faults them in again); that
    made ``observe(normalized=True)`` about twice ``observe(normalized=False)`` at 1024 games. An
    array is handed out again only when its reference count says that the pool holds the only
    reference (any caller's variable, list entry or view of it counts), so no caller ever sees its
    result change. The free count is measured once on this interpreter rather than assumed.
    """

    SLOTS = 4
    MIN_BYTES, MAX_BYTES = 1 << 18, 1 << 25   # smaller ones the allocator recycles; larger ones we don't keep

    def __init__(self) -> None:
        self._arrays: List[np.ndarray] = []
        self._lock = threading.Lock()
        self._free_refs = self._ref_counts([np.empty(0)])[0] if hasattr(sys, "getrefcount") else None

    @staticmethod
    def _ref_counts(arrays: List[np.ndarray]) -> List[int]:
        return list(map(sys.getrefcount, arrays))

    def empty(self, shape: Tuple[int, ...]) -> np.ndarray:
        """An uninitialized float64 array of ``shape`` that no caller holds."""
        nbytes = 8 * int(np.prod(shape))
        if self._free_refs is None or not self.MIN_BYTES <= nbytes <= self.MAX_BYTES:
            return np.empty(shape)
        with self._lock:
            for arr, refs in zip(self._arrays, self._ref_counts(self._arrays)):
                if refs == self._free_refs and arr.shape == shape:
                    return arr
            arr = np.empty(shape)
            self._arrays = self._arrays[-(self.SLOTS - 1):] + [arr]
            return arr


_OUTPUTS = _ReusedOutputs()


def normalize(cfg: CTFConfig, raw: np.ndarray, out: Optional[np.ndarray] = None) -> np.ndarray:
    """Raw observation (..., obs_dim) -> [−1, 1] scale; out-of-range values pass through unclipped (2024).

    ``out`` (may be ``raw`` itself) writes the result there; otherwise a new array is returned (of
    batch size, one recycled from a result every caller has dropped: see `_ReusedOutputs`).
    """
    mid, half = _affine(cfg, np.shape(raw))
    if out is None:
        out = _OUTPUTS.empty(np.broadcast_shapes(np.shape(raw), mid.shape))
    if isinstance(raw, np.ndarray) and raw.dtype == np.float64 and raw.flags.c_contiguous \
            and isinstance(out, np.ndarray) and out.flags.c_contiguous and out.shape == raw.shape:
        # numpy loops once per broadcast row: rows of k observations instead of one run faster
        rows = raw.size // cfg.obs_dim
        k = next(k for k in (64, 16, 4, 1) if rows % k == 0)
        mid, half = _tiled_centre_and_half_width(cfg, k)
        raw, view = raw.reshape(-1, k * cfg.obs_dim), out.reshape(-1, k * cfg.obs_dim)
        np.subtract(raw, mid, out=view)
        np.divide(view, half, out=view)
        return out
    out = np.subtract(raw, mid, out=out, dtype=float)
    return np.divide(out, half, out=out)


def denormalize(cfg: CTFConfig, norm: np.ndarray) -> np.ndarray:
    """Exact inverse of ``normalize``."""
    mid, half = _affine(cfg, np.shape(norm))
    out = np.multiply(norm, half, dtype=float)
    return np.add(out, mid, out=out)


def _affine(cfg: CTFConfig, shape: Tuple[int, ...]) -> Tuple[np.ndarray, np.ndarray]:
    if not shape or shape[-1] != cfg.obs_dim:
        raise ValueError(f"observation has shape {shape}; its last axis must be obs_dim = {cfg.obs_dim}")
    return _centre_and_half_width(cfg)


@lru_cache(maxsize=None)
def _centre_and_half_width(cfg: CTFConfig) -> Tuple[np.ndarray, np.ndarray]:
    low, high = obs_bounds(cfg)
    return readonly((high + low) / 2.0), readonly((high - low) / 2.0)


@lru_cache(maxsize=None)
def _tiled_centre_and_half_width(cfg: CTFConfig, k: int) -> Tuple[np.ndarray, np.ndarray]:
    mid, half = _centre_and_half_width(cfg)
    return readonly(np.tile(mid, k)), readonly(np.tile(half, k))


def wrap180(deg: np.ndarray) -> np.ndarray:
    """Wrap angles to [−180, 180): 180 becomes −180, as in the original's observation.

    Angles already in range come back bit-for-bit (no add-and-subtract rounding).
    """
    deg = np.asarray(deg, dtype=float)
    return deg - 360.0 * np.floor((deg + 180.0) / 360.0)


def compass(vec: np.ndarray) -> np.ndarray:
    """Nautical direction (deg, 0 = north, clockwise) of vectors (..., 2) in the field frame."""
    return np.degrees(np.arctan2(vec[..., 0], vec[..., 1]))


def _axis_compass(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """``compass`` of vectors that are mostly axis-aligned (to walls, to the scrimmage line).

    Same values as atan2, signed zeros included, but the arctangent is only taken where both
    components are non-zero (an agent outside the field, past a corner).
    """
    out = np.copysign(np.where(np.signbit(dy), 180.0, 0.0), dx)
    out = np.where(dx != 0, np.copysign(90.0, dx), out)
    mixed = (dx != 0) & (dy != 0)
    if mixed.any():
        out[mixed] = np.degrees(np.arctan2(dx[mixed], dy[mixed]))
    return out


@lru_cache(maxsize=None)
def other_agents(team_size: int) -> np.ndarray:
    """(n_agents, n_agents−1) ids of each agent's "other agent" slots: teammates, then opponents."""
    n = 2 * team_size
    table = []
    for a in range(n):
        team = a // team_size
        mates = [b for b in range(n) if b // team_size == team and b != a]
        table.append(mates + [b for b in range(n) if b // team_size != team])
    return readonly(np.array(table, dtype=np.intp))


@lru_cache(maxsize=None)
def _pair_tables(team_size: int) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Unordered agent pairs (i < j) and, per (agent, other slot), the column of the direction
    me -> other and other -> me in ``[compass(i->j) for pairs] + [compass(j->i) for pairs]``."""
    n = 2 * team_size
    first, second = np.triu_indices(n, 1)
    pair = {(int(i), int(j)): k for k, (i, j) in enumerate(zip(first, second))}
    n_pairs = len(first)
    to_other, from_other = np.zeros((n, n - 1), np.intp), np.zeros((n, n - 1), np.intp)
    for a, others in enumerate(other_agents(team_size)):
        for slot, b in enumerate(others):
            k = pair[(min(a, b), max(a, b))]
            to_other[a, slot] = k if a < b else k + n_pairs
            from_other[a, slot] = k + n_pairs if a < b else k
    return first, second, readonly(to_other), readonly(from_other)


@lru_cache(maxsize=None)
def _targets(cfg: CTFConfig) -> Tuple[np.ndarray, np.ndarray]:
    """Per agent: (A, 2) x and y of [opponent flag home, own flag home], and (A, 4) world-wall index
    of its wall_0..3 — wall 1 behind its own flag, wall 0 on its right facing away from it (§4.2)."""
    team = cfg.team_of
    homes = cfg.flag_home[np.stack([1 - team, team], -1)]
    right_back = [_TOP, _RIGHT, _BOTTOM, _LEFT]
    left_back = [_BOTTOM, _LEFT, _TOP, _RIGHT]
    order = np.array([right_back if cfg.flag_home[t, 0] > cfg.width / 2.0 else left_back for t in range(2)])
    return readonly(homes), readonly(order[team])


def compute_obs(cfg: CTFConfig, state) -> np.ndarray:
    """Unnormalized observations (n_games, n_agents, obs_dim), blue agents first.

    ``state`` is any object with ``pos`` (G, A, 2), ``heading`` (G, A) compass deg, boolean
    ``has_flag``/``on_side``/``tagged`` (G, A), ``cooldown`` (G, A) s and ``captures`` (G, 2).
    """
    pos = np.asarray(state.pos, dtype=float)
    heading = np.asarray(state.heading, dtype=float)
    n_games, n_agents = heading.shape
    if n_agents != cfg.n_agents or pos.shape != (n_games, n_agents, 2):
        raise ValueError(f"state.pos {pos.shape} / state.heading {heading.shape} do not match "
                         f"{cfg.n_agents} agents of team size {cfg.team_size}")
    team = cfg.team_of
    width, height = cfg.world_size
    homes, wall_order = _targets(cfg)
    x, y = pos[..., 0], pos[..., 1]
    obs = np.empty((n_games, n_agents, cfg.obs_dim))
    head = heading[..., None]

    # flag homes: general directions
    hx, hy = homes[..., 0] - x[..., None], homes[..., 1] - y[..., None]            # (G, A, 2)
    obs[..., 0:4:2] = wrap180(np.degrees(np.arctan2(hx, hy)) - head)
    obs[..., 1:4:2] = np.sqrt(hx * hx + hy * hy)

    # closest points of the walls (world order top, right, bottom, left) and of the scrimmage line.
    # Strictly inside the field these are straight north / east / south / west of the agent; only
    # agents on or past a boundary (or on the line) need the general closest-point geometry.
    order = np.concatenate([wall_order, np.full((n_agents, 1), 4)], 1)             # walls 0..3, scrimmage
    agents = np.arange(n_agents)[:, None]
    scrim = cfg.scrimmage_x - x
    dist = np.stack([height - y, width - x, y, x, np.abs(scrim)], -1)
    direction = np.broadcast_to(_WALL_COMPASS, dist.shape).copy()
    direction[..., 4] = np.copysign(90.0, scrim)
    edge = ~((x > 0.0) & (x < width) & (y > 0.0) & (y < height) & (scrim != 0.0))
    if edge.any():
        ex, ey = x[edge], y[edge]
        along_x, along_y = np.clip(ex, 0.0, width) - ex, np.clip(ey, 0.0, height) - ey
        dx = np.stack([along_x, width - ex, along_x, 0.0 - ex, cfg.scrimmage_x - ex], -1)
        dy = np.stack([height - ey, along_y, 0.0 - ey, along_y, along_y], -1)
        direction[edge], dist[edge] = _axis_compass(dx, dy), np.sqrt(dx * dx + dy * dy)
    obs[..., 4:14:2] = wrap180(direction[:, agents, order] - head)
    obs[..., 5:14:2] = dist[:, agents, order]

    captures = np.asarray(state.captures)
    obs[..., 14] = state.has_flag
    obs[..., 15] = state.on_side
    obs[..., 16] = state.cooldown
    obs[..., 17] = state.tagged
    obs[..., 18] = captures[:, team]
    obs[..., 19] = captures[:, 1 - team]

    # other agents: one arctangent and one distance per unordered pair
    first, second, to_other, from_other = _pair_tables(cfg.team_size)
    px, py = x[:, second] - x[:, first], y[:, second] - y[:, first]                 # (G, P)
    toward = np.degrees(np.arctan2(px, py))
    back = np.where(toward > 0, toward - 180.0, toward + 180.0)
    back = np.where((px == 0) & (py == 0), 0.0, back)                             # coincident agents
    pair_compass = np.concatenate([toward, back], 1)
    pair_dist = np.sqrt(px * px + py * py)
    others = other_agents(cfg.team_size)
    block = obs[..., N_OWN:].reshape(n_games, n_agents, n_agents - 1, N_OTHER)
    block[..., 0] = wrap180(pair_compass[:, to_other] - head)
    block[..., 1] = np.concatenate([pair_dist, pair_dist], 1)[:, to_other]
    block[..., 2] = wrap180(heading[:, others] - pair_compass[:, from_other])
    block[..., 3] = np.asarray(state.has_flag)[:, others]
    block[..., 4] = np.asarray(state.on_side)[:, others]
    block[..., 5] = np.asarray(state.cooldown)[:, others]
    block[..., 6] = np.asarray(state.tagged)[:, others]
    return obs
