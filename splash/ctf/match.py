"""Matches between policies: many independent games stepped together, summed up from blue's side.

One policy object per agent slot drives that slot in every game at once (the `Policy` protocol of
`splash.ctf.policy`), so a 1000-game match costs one engine step and one ``act`` per agent per tick.
"""
import dataclasses
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from tqdm import tqdm

from splash.ctf.actions import action_map, joint_actions
from splash.ctf.config import CTFConfig
from splash.ctf.game import CTFGame
from splash.ctf.policy import make_policy
from splash.ctf.trace import Trace, TraceRecorder

TEAMS = ("blue", "red")


def side_specs(text: str, team_size: int, side: str = "blue") -> List[str]:
    """Policy spec per agent of one team: one spec for the whole team, or one per agent, comma-separated."""
    entries = [entry.strip() for entry in text.split(",")]
    if not all(entries):
        raise ValueError(f"{side}: empty policy entry in {text!r}")
    if len(entries) == 1:
        entries = entries * team_size
    if len(entries) != team_size:
        raise ValueError(f"{side}: {len(entries)} policies given for a team of {team_size} in {text!r} "
                         f"(give one for the whole team or one per agent)")
    return entries


def team_policies(cfg: CTFConfig, team: int, specs: Sequence[str], n_games: int,
                  seed: int) -> list:
    """The policies of one team's agent slots; a bad spec raises ValueError naming side and entry."""
    policies = []
    for k, spec in enumerate(specs):
        agent = team * cfg.team_size + k
        try:
            policies.append(make_policy(spec, cfg, agent, n_games, seed))
        except (ValueError, KeyError) as exc:
            raise ValueError(f"{TEAMS[team]} policy {spec!r} (agent {agent}): {exc}") from None
    return policies


@dataclasses.dataclass(frozen=True)
class MatchResult:
    """Outcome of every game of a match; ``winner`` is 0 blue, 1 red, -1 draw (see `outcome`)."""

    config: CTFConfig
    blue: Tuple[str, ...]
    red: Tuple[str, ...]
    seed: int
    winner: np.ndarray      # (n_games,)
    captures: np.ndarray    # (n_games, 2) per team, blue = 0
    grabs: np.ndarray
    tags: np.ndarray
    end_time: np.ndarray    # (n_games,) game clock when each game ended
    trace: Optional[Trace] = None

    @property
    def games(self) -> int:
        return int(self.winner.shape[0])

    @property
    def wins(self) -> int:
        return int(np.count_nonzero(self.winner == 0))

    @property
    def losses(self) -> int:
        return int(np.count_nonzero(self.winner == 1))

    @property
    def draws(self) -> int:
        return self.games - self.wins - self.losses

    def summary(self) -> Dict[str, object]:
        """JSON-ready totals: games, wins/losses/draws from blue's side, per-team captures/grabs/tags."""
        out: Dict[str, object] = {"games": self.games, "wins": self.wins, "losses": self.losses,
                                  "draws": self.draws}
        for team, name in enumerate(TEAMS):
            out[name] = {"policies": list((self.blue, self.red)[team]),
                         "captures": int(self.captures[:, team].sum()),
                         "grabs": int(self.grabs[:, team].sum()),
                         "tags": int(self.tags[:, team].sum())}
        out["settings"] = {"profile": self.config.profile, "team_size": self.config.team_size,
                           "max_time": self.config.max_time, "max_score": self.config.max_score,
                           "fixed": self.config.fixed, "varied_start": self.config.varied_start,
                           "tau": self.config.tau,
                           "sim_speedup": self.config.sim_speedup, "seed": self.seed}
        return out


def outcome(engine_winner: np.ndarray, captures: np.ndarray) -> np.ndarray:
    """Winner per game: the team that reached max_score, else the one with more captures when time
    ran out (the engine itself names no winner then, as in 2024), else -1 for a draw."""
    ahead = np.where(captures[:, 0] > captures[:, 1], 0, np.where(captures[:, 1] > captures[:, 0], 1, -1))
    return np.where(engine_winner >= 0, engine_winner, ahead)


def run_match(cfg: CTFConfig, blue: Sequence[str], red: Sequence[str], n_games: int = 1,
              seed: int = 0, trace_game: Optional[int] = None, progress: bool = False) -> MatchResult:
    """Play ``n_games`` games to the end (max_score or max_time) and collect the scores.

    ``blue``/``red`` hold one policy spec per agent (see `side_specs`). ``trace_game`` records that
    game for plotting. The progress bar (stderr) counts simulation steps.
    """
    if n_games < 1:
        raise ValueError(f"n_games: {n_games} must be >= 1")
    if trace_game is not None and not 0 <= trace_game < n_games:
        raise ValueError(f"trace_game: {trace_game} is not one of the {n_games} games")
    for side, specs in zip(TEAMS, (blue, red)):
        if len(specs) != cfg.team_size:
            raise ValueError(f"{side}: {len(specs)} policies for a team of {cfg.team_size}")
    game = CTFGame(cfg, n_games=n_games, seed=seed)   # first: it names a bad seed as such
    policies = team_policies(cfg, 0, blue, n_games, seed) + team_policies(cfg, 1, red, n_games, seed)
    table = action_map(cfg)
    recorder = None if trace_game is None else TraceRecorder(cfg, [trace_game])
    if recorder is not None:
        recorder.record(game)
    with tqdm(total=cfg.max_steps, desc=f"{n_games} game(s)", unit="step", disable=not progress,
              leave=False) as bar:
        while not game.done.all():   # the engine ends every game by its max_steps-th step
            raw = game.observe(normalized=False)
            game.step(joint_actions(table, [p.act(raw[:, i]) for i, p in enumerate(policies)]))
            if recorder is not None:
                recorder.record(game)
            bar.update(1)
    return MatchResult(cfg, tuple(blue), tuple(red), seed, outcome(game.winner, game.captures),
                       np.array(game.captures), np.array(game.grabs), np.array(game.tags),
                       np.array(game.time), None if recorder is None else recorder.trace())


def format_result(result: MatchResult) -> str:
    """Plain-text result table: wins/losses/draws and mean captures, grabs and tags per team."""
    cfg = result.config
    stepping = "" if cfg.sim_speedup == 1 else f" ({cfg.sim_speedup} updates of {cfg.tau:.4g} s a step)"
    lines = [f"{result.games} game(s), profile {cfg.profile}{' (fixed)' if cfg.fixed else ''}{stepping}"
             f"{', varied start' if cfg.varied_start else ''}, "
             f"{cfg.team_size}v{cfg.team_size}, max_time {cfg.max_time:g} s, "
             f"max_score {cfg.max_score}, seed {result.seed}",
             f"{'team':<5} {'wins':>5} {'captures':>9} {'grabs':>7} {'tags':>7}   policies",
             ]
    wins = (result.wins, result.losses)
    for team, name in enumerate(TEAMS):
        lines.append(f"{name:<5} {wins[team]:>5} {result.captures[:, team].mean():>9.2f} "
                     f"{result.grabs[:, team].mean():>7.2f} {result.tags[:, team].mean():>7.2f}   "
                     f"{','.join((result.blue, result.red)[team])}")
    lines.append(f"draws {result.draws:>5}   (captures, grabs, tags: means per game)")
    return "\n".join(lines)
