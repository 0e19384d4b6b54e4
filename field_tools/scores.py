"""SPLASH scores of a field game: a learned reward (runtime file, numpy only) over the game.

The reward network scores one agent's observation; each team's reward at a step is the mean over
its agents (as ``splash reward score`` has it for simulated trajectories; paper Fig. 4), and an
agent's predicted return is the sum of its rewards over the game.
The observations are built for the configuration the reward was trained on (team size, profile,
tag cooldown and score cap from the file's observation layout, the field's size), and the file's
layout is checked against it, so a reward for another field or team size is refused by name.
"""
from dataclasses import dataclass
from typing import Dict, List

import numpy as np
import pandas as pd

from splash.ctf.observation import obs_index
from splash.runtime import RuntimeFileError, RuntimeModel, layout_mismatch, load_model, obs_layout

from .game import RebuiltGame
from .trajectories import field_config, observations


@dataclass
class Scores:
    """Rewards (T, A) per step and agent, in slot order ``names``, at ``time`` (game clock)."""

    time: np.ndarray
    names: List[str]
    reward: np.ndarray
    sha256: str
    path: str

    def team_reward(self, team: str) -> np.ndarray:
        cols = [i for i, n in enumerate(self.names) if n.startswith(team)]
        return np.nanmean(self.reward[:, cols], axis=1)

    def returns(self) -> Dict[str, float]:
        """Each agent's predicted return: the sum of its rewards over the game."""
        return {n: float(np.nansum(self.reward[:, i])) for i, n in enumerate(self.names)}

    def table(self) -> pd.DataFrame:
        rows = [{"role": n, "team": n.split("_")[0], "return": float(np.nansum(self.reward[:, i])),
                 "mean_reward": float(np.nanmean(self.reward[:, i])) if len(self.reward) else float("nan")}
                for i, n in enumerate(self.names)]
        return pd.DataFrame(rows)


def load_reward(path: str) -> RuntimeModel:
    """A reward runtime file (kind 'reward'); RuntimeFileError names the file and the failed check."""
    return load_model(path, kind="reward")


def score(game: RebuiltGame, grid: pd.DataFrame, model: RuntimeModel, path: str = "") -> Scores:
    """The reward of every agent at every grid step."""
    layout = model.obs_layout
    team_size = int(layout["team_size"])  # type: ignore[arg-type]
    high = list(layout["high"])  # type: ignore[arg-type]
    index = obs_index(team_size)
    overrides = {"tag_cooldown": float(high[index["tagging_cooldown"]]),
                 "max_score": int(round(high[index["team_score"]]))}
    try:
        cfg = field_config(game, profile=str(layout["profile"]), **overrides)
    except (ValueError, TypeError) as exc:
        raise RuntimeFileError(path, "obs_layout", f"the reward's observation layout does not fit this game: {exc}")
    if cfg.team_size != team_size:
        raise RuntimeFileError(path, "obs_layout", f"the reward is for team size {team_size}; the game has "
                                                   f"{cfg.team_size} a side")
    problem = layout_mismatch(layout, obs_layout(cfg))
    if problem:
        raise RuntimeFileError(path, "obs_layout", f"{problem} (the game's field is "
                                                   f"{cfg.world_size[0]:g} x {cfg.world_size[1]:g})")
    data = observations(game, grid, cfg)
    raw = data["raw"]
    T, A, D = raw.shape
    flat = raw.reshape(T * A, D)
    ok = np.isfinite(flat).all(axis=1)
    reward = np.full(T * A, np.nan)
    if ok.any():
        out = model.forward(model.normalize(flat[ok]))
        reward[ok] = out[:, 0]
    return Scores(data["time"], [str(n) for n in data["names"]], reward.reshape(T, A), model.sha256, path)
