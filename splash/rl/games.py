"""The batched array engine seen as options-level decisions: what the RL learner steps (numpy only).

Every game of one `CTFGame` runs at once; each blue agent of each game is one decision slot
(slot = game * team_size + agent, parameters shared). A decision holds the chosen option for
``decision_steps`` engine steps, during which the intra-option policies of `splash.options` act on
every step's observation, exactly as `OptionLevelPolicy` executes options-BC. Red is played by the
opponent team specs given, the games dealt among them in equal shares. Finished games are restarted
from a fresh seeded varied start at the end of the decision they ended in.
"""
import dataclasses
from typing import List, Optional, Sequence

import numpy as np

from splash.ctf.actions import action_map, actions_to_commands, joint_actions
from splash.ctf.config import CTFConfig
from splash.ctf.game import CTFGame
from splash.ctf.match import side_specs, team_policies
from splash.ctf.observation import normalize
from splash.options import OPTIONS, option_commands


@dataclasses.dataclass(frozen=True)
class Decision:
    """What one decision did: the slots' raw observations at its end (n_slots, D), before any restart;
    per game (n_games, ...) the captures made during it, done, ended by a team reaching max_score
    (else by the clock), and the captures at its end."""

    final_obs: np.ndarray
    made: np.ndarray
    done: np.ndarray
    by_score: np.ndarray
    captures: np.ndarray


class GroupedPolicy:
    """One red agent slot whose games are split among several policies (one per opponent spec):
    each acts on its own rows; outputs are turned into (speed, relative heading) commands."""

    def __init__(self, cfg: CTFConfig, policies: Sequence, groups: Sequence[np.ndarray], n_games: int):
        self.policies, self.groups, self.n_games = list(policies), [np.asarray(g) for g in groups], n_games
        self._table = action_map(cfg)

    def reset(self, games: Optional[np.ndarray] = None) -> None:
        mask = np.ones(self.n_games, bool) if games is None else np.zeros(self.n_games, bool)
        if games is not None:
            mask[games] = True
        for policy, rows in zip(self.policies, self.groups):
            local = mask[rows]
            if local.any():
                policy.reset(local)

    def act(self, raw_obs: np.ndarray) -> np.ndarray:
        out = np.zeros((self.n_games, 2))
        for policy, rows in zip(self.policies, self.groups):
            a = np.asarray(policy.act(raw_obs[rows]))
            out[rows] = np.stack(actions_to_commands(self._table, a), -1) if a.ndim == 1 else a
        return out


def opponent_groups(n_games: int, n_opponents: int) -> List[np.ndarray]:
    """Games dealt round-robin among the opponents (game g plays opponent g mod n)."""
    return [np.arange(k, n_games, n_opponents) for k in range(n_opponents)]


class OptionGames:
    """``n_games`` games, blue's agents choosing options every ``decision_steps`` engine steps.

    ``decide(options)`` takes (n_slots,) option indices and returns the step's outcome; ``obs``
    holds the current (n_slots, obs_dim) raw observations of the decision slots.
    """

    def __init__(self, cfg: CTFConfig, opponents: Sequence[str], n_games: int, decision_steps: int, seed: int):
        if n_games < len(opponents):
            raise ValueError(f"{n_games} games cannot be shared among {len(opponents)} opponents")
        if decision_steps < 1:
            raise ValueError(f"decision_steps: {decision_steps} must be >= 1")
        self.cfg, self.n_games, self.k = cfg, n_games, int(decision_steps)
        self.nb = cfg.team_size
        self.n_slots = n_games * self.nb
        self.game = CTFGame(cfg, n_games=n_games, seed=seed)
        self.game.reset(varied=True)
        groups = opponent_groups(n_games, len(opponents))
        teams = []
        for k, spec in enumerate(opponents):
            specs = side_specs(spec, cfg.team_size, "opponent")
            teams.append(team_policies(cfg, 1, specs, len(groups[k]), int(seed) + 7919 * (k + 1)))
        self.red = [GroupedPolicy(cfg, [team[a] for team in teams], groups, n_games) for a in range(self.nb)]
        self.opponent_of_game = np.empty(n_games, dtype=np.intp)
        for k, rows in enumerate(groups):
            self.opponent_of_game[rows] = k
        self._table = action_map(cfg)
        self.raw = self.game.observe(normalized=False)

    @property
    def obs(self) -> np.ndarray:
        """(n_slots, obs_dim) raw observations of the blue agents, slot = game * team_size + agent."""
        return self.raw[:, :self.nb].reshape(self.n_slots, -1)

    def normalized(self, raw: np.ndarray) -> np.ndarray:
        return normalize(self.cfg, raw).astype(np.float32)

    def decide(self, options: np.ndarray) -> Decision:
        """Hold ``options`` (n_slots,) for one decision; games that ended are restarted afterwards
        (``obs`` then shows their fresh start, the `Decision` their last state)."""
        opts = np.asarray(options).astype(np.intp).reshape(self.n_games, self.nb)
        if opts.min() < 0 or opts.max() >= len(OPTIONS):
            raise ValueError(f"option indices must be in 0..{len(OPTIONS) - 1}")
        flat = opts.ravel()
        game, raw, nb = self.game, self.raw, self.nb
        before = game.captures.copy()
        for _ in range(self.k):
            speed, heading = option_commands(self.cfg, flat, raw[:, :nb].reshape(self.n_slots, -1))
            blue = np.stack([speed, heading], -1).reshape(self.n_games, nb, 2)
            outs = [blue[:, a] for a in range(nb)] + [p.act(raw[:, nb + a]) for a, p in enumerate(self.red)]
            game.step(joint_actions(self._table, outs))
            raw = game.observe(normalized=False)
            if game.done.all():
                break
        done = game.done.copy()
        out = Decision(raw[:, :self.nb].reshape(self.n_slots, -1).copy(), game.captures - before, done,
                       done & (game.captures.max(axis=1) >= self.cfg.max_score), game.captures.copy())
        if done.any():
            game.reset(games=done, varied=True)
            for p in self.red:
                p.reset(done)
            raw = game.observe(normalized=False)
        self.raw = raw
        return out
