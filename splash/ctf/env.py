"""PettingZoo `ParallelEnv` view of one capture-the-flag game, in the shape of pyquaticus 2024.

For RL libraries that expect the standard multi-agent API; the array engine underneath runs a single
game. Agent ids are the 2024 integers 0..2n-1 (blue first, ids double as indices), actions are
`Discrete(17)` ACTION_MAP indices, observations the 2024-IRL vector (normalized to [-1, 1] by
default). Unlike 2024, ``reset`` returns ``(obs, infos)`` as current PettingZoo requires, and an
agent missing from the action dict gets the no-op (2024 turned its absolute heading into the heading
error, ctf.md §1.14 [BUG]).
"""
import operator
from typing import Dict, List, Optional, Tuple

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from splash.ctf.actions import N_ACTIONS, NOOP
from splash.ctf.config import CTFConfig
from splash.ctf.game import CTFGame
from splash.ctf.observation import normalize, obs_bounds
from splash.ctf.trace import TraceRecorder

AgentID = int


class CTFParallelEnv(ParallelEnv):
    """One game per env. Reward: +1 when the agent's team captures, -1 when the opponents do.

    ``terminated`` when a team reaches max_score, ``truncated`` when max_time runs out; all agents
    end together. ``infos[agent]["unnorm_obs"]`` holds the raw observation the heuristics read and
    ``infos[agent]["global_state"]`` the 2024-IRL centralised-critic vector (also ``state()``).
    ``render_mode="rgb_array"`` returns the Fig. 2-style plot of the game so far.
    """

    metadata = {"name": "splash_ctf_v0", "render_modes": ["rgb_array"], "is_parallelizable": True}

    def __init__(self, config: Optional[CTFConfig] = None, normalize_obs: bool = True,
                 render_mode: Optional[str] = None, seed: int = 0) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}")
        self.config = config if config is not None else CTFConfig()
        self.normalize_obs = normalize_obs
        self.render_mode = render_mode
        self.possible_agents: List[AgentID] = list(range(self.config.n_agents))
        self.agents: List[AgentID] = []
        low, high = obs_bounds(self.config)
        self._spaces = {
            True: spaces.Box(-1.0, 1.0, shape=low.shape, dtype=np.float32),
            False: spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32),
        }
        self._action_space = spaces.Discrete(N_ACTIONS)
        self._state_low, self._state_high = global_state_bounds(self.config)
        self.state_space = spaces.Box(-1.0, 1.0, shape=self._state_low.shape, dtype=np.float32)
        self._seed = seed
        self.game = CTFGame(self.config, n_games=1, seed=seed)
        self._recorder: Optional[TraceRecorder] = None

    def observation_space(self, agent: AgentID) -> spaces.Box:
        return self._spaces[self.normalize_obs]

    def action_space(self, agent: AgentID) -> spaces.Discrete:
        return self._action_space

    def reset(self, seed: Optional[int] = None,
              options: Optional[dict] = None) -> Tuple[Dict[AgentID, np.ndarray], Dict[AgentID, dict]]:
        """Start a new game; ``seed`` re-seeds it, ``options={"normalize": bool}`` as in 2024."""
        if seed is not None:
            self._seed = int(seed)
            self.game = CTFGame(self.config, n_games=1, seed=self._seed)
            self._action_space.seed(self._seed)
        if options and "normalize" in options:
            self.normalize_obs = bool(options["normalize"])
        self.game.reset()
        self.agents = list(self.possible_agents)
        self._recorder = TraceRecorder(self.config) if self.render_mode else None
        self._record()
        return self._observations()

    def step(self, actions: Dict[AgentID, int]):
        """Advance the game one tick (sim_speedup motion updates); returns obs, rewards, terminated,
        truncated, infos for the agents that were live."""
        live = list(self.agents)
        if not live:
            raise RuntimeError("step() on a finished game: call reset() first")
        unknown = sorted(set(actions) - set(self.possible_agents))
        if unknown:
            raise KeyError(f"unknown agent id(s) {unknown}; agents are {self.possible_agents}")
        idx = np.full((1, self.config.n_agents), NOOP, dtype=np.int64)
        for agent, action in actions.items():
            try:   # an int or numpy integer; a float would be truncated silently by int()
                idx[0, agent] = operator.index(action)
            except TypeError:
                raise ValueError(f"action of agent {agent}: {action!r} is not an ACTION_MAP index") from None
        before = np.array(self.game.captures[0])
        self.game.step(idx)
        self._record()
        gained = np.array(self.game.captures[0]) - before      # (2,) captures this step per team
        team_of = self.config.team_of
        obs, infos = self._observations()
        rewards = {a: float(gained[team_of[a]] - gained[1 - team_of[a]]) for a in live}
        done = bool(self.game.done[0])
        won = done and int(self.game.winner[0]) >= 0
        terminated = {a: won for a in live}
        truncated = {a: done and not won for a in live}
        if done:
            self.agents = []
        return obs, rewards, terminated, truncated, infos

    def render(self) -> Optional[np.ndarray]:
        """(H, W, 3) picture of the game so far in ``rgb_array`` mode; None without a render mode."""
        if self._recorder is None:
            return None
        from splash.ctf.render import figure_to_rgb, plot_game

        return figure_to_rgb(plot_game(self._recorder.trace()))

    def state(self) -> np.ndarray:
        """The normalized 2024-IRL global state (ctf.md §4.4): 34 entries for 2v2."""
        g = self.game
        per_agent = np.concatenate([g.pos[0], g.heading[0][:, None], g.has_flag[0][:, None],
                                    g.on_side[0][:, None], g.cooldown[0][:, None],
                                    g.tagged[0][:, None]], axis=1)
        raw = np.concatenate([per_agent.ravel(), self.config.flag_home.ravel(), g.captures[0]])
        mid, half = (self._state_high + self._state_low) / 2.0, (self._state_high - self._state_low) / 2.0
        return ((raw - mid) / half).astype(np.float32)

    def close(self) -> None:
        self._recorder = None

    def _record(self) -> None:
        if self._recorder is not None:
            self._recorder.record(self.game)

    def _observations(self) -> Tuple[Dict[AgentID, np.ndarray], Dict[AgentID, dict]]:
        raw = np.asarray(self.game.observe(normalized=False))[0]
        shown = normalize(self.config, raw) if self.normalize_obs else raw
        shown = shown.astype(np.float32)
        obs = {a: shown[a] for a in self.possible_agents}
        state = self.state()
        infos = {a: {"unnorm_obs": raw[a], "global_state": state} for a in self.possible_agents}
        return obs, infos


def global_state_bounds(cfg: CTFConfig) -> Tuple[np.ndarray, np.ndarray]:
    """Raw (low, high) of the global state: per agent x, y in [-10, W+10] x [-10, H+10], heading
    ±180, has_flag, on_side, cooldown [0, max], tagged; both flag homes (as positions); both scores."""
    w, h = cfg.world_size
    agent_low = [-10.0, -10.0, -180.0, 0.0, 0.0, 0.0, 0.0]
    agent_high = [w + 10.0, h + 10.0, 180.0, 1.0, 1.0, cfg.tag_cooldown, 1.0]
    low = agent_low * cfg.n_agents + [-10.0, -10.0] * 2 + [0.0, 0.0]
    high = agent_high * cfg.n_agents + [w + 10.0, h + 10.0] * 2 + [float(cfg.max_score)] * 2
    return np.array(low), np.array(high)
