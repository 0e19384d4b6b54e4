"""stable-baselines3's VecEnv over `OptionGames`: one env slot per blue agent of every game.

The observation is the slot's normalized observation (the simulator's [−1, 1] scale, the one
options-BC is trained on), with ``roles`` followed by a one-hot of the slot's agent index in its team
(so one network can learn a different policy per agent: a role split); the action one of the 7
options; the reward the `splash.rl.reward` source's. When a game ends its slots are done; ``terminal_observation`` holds their last state and
``TimeLimit.truncated`` says when PPO should bootstrap from it (see `splash.rl.reward`). Episode
statistics (the learned return, and the true score and outcome, for the progress bar and the log
only) are collected in ``finished``.
"""
from typing import Any, List, Optional, Sequence

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from splash.ctf.config import CTFConfig
from splash.options import OPTIONS
from splash.rl.games import OptionGames


class CTFVecEnv(VecEnv):
    """Blue's agents of ``n_games`` games against ``opponents`` as ``n_games * team_size`` envs."""

    def __init__(self, cfg: CTFConfig, opponents: Sequence[str], n_games: int, decision_steps: int, reward,
                 seed: int, roles: bool = False):
        self.games = OptionGames(cfg, opponents, n_games, decision_steps, seed)
        self.reward, self.render_mode = reward, None
        one_hot = np.eye(cfg.team_size, dtype=np.float32) if roles else np.zeros((cfg.team_size, 0), np.float32)
        self._role = np.tile(one_hot, (n_games, 1))
        dim = cfg.obs_dim + self._role.shape[1]
        low, high = np.full(dim, -np.inf, np.float32), np.full(dim, np.inf, np.float32)
        super().__init__(self.games.n_slots, spaces.Box(low, high, dtype=np.float32), spaces.Discrete(len(OPTIONS)))
        self._actions: Optional[np.ndarray] = None
        self._returns = np.zeros(self.num_envs)
        self.finished: List[dict] = []        # one entry per finished game: learned return, captures, winner

    def reset(self) -> np.ndarray:
        return self._observe(self.games.obs)

    def _observe(self, raw: np.ndarray) -> np.ndarray:
        """The slots' network inputs of (n_slots, obs_dim) raw observations."""
        return np.hstack([self.games.normalized(raw), self._role])

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        g, nb = self.games, self.games.nb
        before = g.obs.copy()
        d = g.decide(self._actions)
        made = np.repeat(d.made, nb, axis=0)
        rewards = np.asarray(self.reward(before, d.final_obs, made), dtype=np.float32)
        self._returns += rewards
        dones = np.repeat(d.done, nb)
        obs = self._observe(g.obs)
        infos: List[dict] = [{} for _ in range(self.num_envs)]
        if d.done.any():
            final = self._observe(d.final_obs)
            truncated = np.repeat(~d.by_score | self.reward.truncate_on_score, nb)
            for slot in np.flatnonzero(dones):
                infos[slot] = {"terminal_observation": final[slot], "TimeLimit.truncated": bool(truncated[slot])}
            for game in np.flatnonzero(d.done):
                c = d.captures[game]
                self.finished.append({"learned_return": float(self._returns[game * nb:(game + 1) * nb].mean()),
                                      "score": int(c[0] - c[1]),
                                      "win": bool(c[0] > c[1]), "opponent": int(g.opponent_of_game[game])})
            self._returns[dones] = 0.0
        return obs, rewards, dones, infos

    def close(self) -> None:
        """Nothing to release: the engine is plain arrays."""

    def get_attr(self, attr_name: str, indices=None) -> List[Any]:
        return [getattr(self, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> List[Any]:
        raise AttributeError(f"CTFVecEnv has no per-env method {method_name!r}")

    def env_is_wrapped(self, wrapper_class, indices=None) -> List[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices
