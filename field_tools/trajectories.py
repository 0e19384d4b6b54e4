"""A field game as the project's trajectories: each team's observation sequence on the 10 Hz grid.

The observations come from ``Field.observe`` (interface 4): the game state in MOOS coordinates is
moved into the simulator frame and handed to the simulator's own ``compute_obs``, so field games and
simulated games are scored and compared by the same code. One ``Trajectory`` per team, agents in
simulator slot order (blue first, by role number). The option is SPLASH_OPTION where a vehicle
logged it (-1 otherwise); low-level actions are not logged (-1).
"""
from typing import Dict, List, Optional

import numpy as np
import pandas as pd

from moos_missions.missions.field import slot_order
from splash.ctf.config import CTFConfig
from splash.options import OPTION_INDEX
from splash.trajectory import Trajectory, outcome_of

from .game import RebuiltGame

TEAMS = ("blue", "red")


def field_config(game: RebuiltGame, profile: str = "splash2024", **overrides: object) -> CTFConfig:
    """The simulator configuration of the game's field, team size and duration."""
    teams = [r.split("_")[0] for r in game.roles]
    size = max(teams.count("blue"), teams.count("red"), 1)
    overrides.setdefault("max_time", max(float(np.ceil(game.duration)), 1.0))
    return game.geometry.field.sim_config(team_size=size, profile=profile, **overrides)


def observations(game: RebuiltGame, grid: pd.DataFrame, cfg: CTFConfig) -> Dict[str, np.ndarray]:
    """Raw observations (T, A, D) of every agent in slot order, and the per-step inputs used.

    Roles missing from the game (a 2v2 config for a game with one red boat) raise ValueError; a
    role without a position at some step gets NaN observations there."""
    names = slot_order(game.roles)
    if len(names) != cfg.n_agents:
        raise ValueError(f"the game has {len(names)} players ({', '.join(names)}); the configuration "
                         f"expects {cfg.n_agents} (team size {cfg.team_size})")
    times = np.sort(grid["time"].unique())
    by_role = {role: frame.set_index("time").reindex(times) for role, frame in grid.groupby("role")}

    def stack(column: str, dtype: type = float) -> np.ndarray:
        return np.stack([by_role[n][column].to_numpy(dtype=dtype) for n in names], axis=1)

    pos = np.stack([stack("x"), stack("y")], axis=-1)
    # the mission's tag interval onto the observation's cooldown range (0 just tagged, max ready)
    cooldown = cfg.tag_cooldown * np.clip(stack("cooldown") / game.geometry.tag_min_interval, 0.0, 1.0)
    first = by_role[names[0]]
    captures = np.stack([first["blue_score"].to_numpy(float), first["red_score"].to_numpy(float)], axis=-1)
    raw = game.geometry.field.observe(cfg, pos, stack("heading"), stack("tagged", bool), stack("has_flag", bool),
                                      cooldown, captures)
    option = np.stack([np.array([OPTION_INDEX.get(str(v).strip().lower(), -1) for v in by_role[n]["option"]])
                       for n in names], axis=1)
    return {"time": times, "raw": raw, "names": np.array(names), "pos": pos, "option": option,
            "captures": captures}


def trajectories(game: RebuiltGame, grid: pd.DataFrame, cfg: Optional[CTFConfig] = None) -> List[Trajectory]:
    """One Trajectory per team (blue first), meta.source = 'field'."""
    cfg = cfg or field_config(game)
    data = observations(game, grid, cfg)
    raw, names, times = data["raw"], [str(n) for n in data["names"]], data["time"]
    final = [int(v) for v in data["captures"][-1]] if len(times) else [0, 0]
    field = game.geometry.field
    sx, sy = field.to_sim(data["pos"][0, :, 0], data["pos"][0, :, 1])
    out = []
    for team_index, team in enumerate(TEAMS):
        slots = [i for i, n in enumerate(names) if n.startswith(team)]
        initial = {"pos": np.stack([sx, sy], -1)[slots].tolist(),
                   "heading": field.heading_to_sim(_first_headings(grid, names)[slots]).tolist(),
                   "speed": [0.0] * len(slots)}
        out.append(Trajectory.build(
            cfg, raw[:, slots], data["option"][:, slots], np.full((len(times), len(slots)), -1, dtype=np.int8),
            times - times[0], seed=None, team=team_index, agents=slots, initial_state=initial,
            captures={"blue": final[0], "red": final[1]}, source="field", **outcome_of(final, team_index),
            roles=[names[i] for i in slots], boats=[game.roles.get(names[i], "") for i in slots],
            mission_hash=game.game.mission_hash, start=float(times[0]), rate=_rate(times)))
    return out


def _first_headings(grid: pd.DataFrame, names: List[str]) -> np.ndarray:
    first = grid[grid["time"] == grid["time"].min()].set_index("role")
    return first.reindex(names)["heading"].to_numpy(float)


def _rate(times: np.ndarray) -> float:
    return float(round(1.0 / np.median(np.diff(times)), 6)) if len(times) > 1 else 0.0
