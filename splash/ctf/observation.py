"""The 2024-IRL agent-relative observation vector (ctf.md §4), for every agent of every game at once.

The order and bounds are those SPLASH's demonstrations and reward network were built on, so they are
fixed facts, not choices: 20 own entries, then 7 per other agent (teammates, then opponents, each in
id order). The heuristics and the MOOS bridge read entries by name through ``obs_index`` /
``obs_dict`` / ``other_blocks`` rather than by magic offsets.
"""
from typing import Dict, List, Tuple

import numpy as np

from splash.ctf.config import CTFConfig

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


def normalize(cfg: CTFConfig, raw: np.ndarray) -> np.ndarray:
    """Raw observation (..., obs_dim) -> [−1, 1] scale; out-of-range values pass through unclipped (2024)."""
    mid, half = _affine(cfg, np.shape(raw))
    return (np.asarray(raw, dtype=float) - mid) / half


def denormalize(cfg: CTFConfig, norm: np.ndarray) -> np.ndarray:
    """Exact inverse of ``normalize``."""
    mid, half = _affine(cfg, np.shape(norm))
    return np.asarray(norm, dtype=float) * half + mid


def _affine(cfg: CTFConfig, shape: Tuple[int, ...]) -> Tuple[np.ndarray, np.ndarray]:
    if not shape or shape[-1] != cfg.obs_dim:
        raise ValueError(f"observation has shape {shape}; its last axis must be obs_dim = {cfg.obs_dim}")
    low, high = obs_bounds(cfg)
    return (high + low) / 2.0, (high - low) / 2.0


def wrap180(deg: np.ndarray) -> np.ndarray:
    """Wrap angles to [−180, 180) — 180 becomes −180, as in the original's observation."""
    return np.mod(np.asarray(deg) + 180.0, 360.0) - 180.0


def compass(vec: np.ndarray) -> np.ndarray:
    """Nautical direction (deg, 0 = north, clockwise) of vectors (..., 2) in the field frame."""
    return np.degrees(np.arctan2(vec[..., 0], vec[..., 1]))


def other_agents(team_size: int) -> np.ndarray:
    """(n_agents, n_agents−1) ids of each agent's "other agent" slots: teammates, then opponents."""
    n = 2 * team_size
    table = []
    for a in range(n):
        team = a // team_size
        mates = [b for b in range(n) if b // team_size == team and b != a]
        table.append(mates + [b for b in range(n) if b // team_size != team])
    return np.array(table, dtype=np.intp)


def _wall_order(cfg: CTFConfig) -> np.ndarray:
    """(2, 4) world-wall index of each team's wall_0..3: wall 1 behind its own flag (ctf.md §4.2)."""
    right_back = [_TOP, _RIGHT, _BOTTOM, _LEFT]
    left_back = [_BOTTOM, _LEFT, _TOP, _RIGHT]
    return np.array([right_back if cfg.flag_home[t, 0] > cfg.width / 2.0 else left_back for t in range(2)])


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
    x, y = pos[..., 0], pos[..., 1]

    # targets (G, A, 7, 2): opponent home, own home, walls 0..3 (team order), scrimmage line
    walls = np.stack([
        np.stack([np.clip(x, 0.0, width), np.full_like(y, height)], -1),
        np.stack([np.full_like(x, width), np.clip(y, 0.0, height)], -1),
        np.stack([np.clip(x, 0.0, width), np.zeros_like(y)], -1),
        np.stack([np.zeros_like(x), np.clip(y, 0.0, height)], -1),
    ], axis=2)
    walls = walls[:, np.arange(n_agents)[:, None], _wall_order(cfg)[team]]
    homes = np.broadcast_to(cfg.flag_home[np.stack([1 - team, team], -1)], (n_games, n_agents, 2, 2))
    scrim = np.stack([np.full_like(x, cfg.scrimmage_x), np.clip(y, 0.0, height)], -1)[:, :, None]
    to_target = np.concatenate([homes, walls, scrim], axis=2) - pos[:, :, None]
    bearing = wrap180(compass(to_target) - heading[..., None])
    dist = np.hypot(to_target[..., 0], to_target[..., 1])

    captures = np.asarray(state.captures)
    own_flags = np.stack([
        state.has_flag, state.on_side, state.cooldown, state.tagged,
        captures[:, team], captures[:, 1 - team],
    ], -1).astype(float)

    others = other_agents(cfg.team_size)
    opos = pos[:, others]                                    # (G, A, A-1, 2)
    to_other = opos - pos[:, :, None]
    from_other = pos[:, :, None] - opos
    other = np.stack([
        wrap180(compass(to_other) - heading[..., None]),
        np.hypot(to_other[..., 0], to_other[..., 1]),
        wrap180(heading[:, others] - compass(from_other)),
        np.asarray(state.has_flag)[:, others],
        np.asarray(state.on_side)[:, others],
        np.asarray(state.cooldown)[:, others],
        np.asarray(state.tagged)[:, others],
    ], -1).astype(float)

    obs = np.empty((n_games, n_agents, cfg.obs_dim))
    obs[..., 0:N_OWN - 6:2] = bearing
    obs[..., 1:N_OWN - 6:2] = dist
    obs[..., N_OWN - 6:N_OWN] = own_flags
    obs[..., N_OWN:] = other.reshape(n_games, n_agents, -1)
    return obs
