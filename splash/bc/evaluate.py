"""Evaluation of a BC runtime policy against an opponent: wins, losses, draws and mean score.

Score = blue captures − red captures (η of splash.md §5). The game settings default to the
demonstrations' (720 s, max 2 captures per team: the paper's mean score of 1.89 implies that cap).
"""
import dataclasses
from typing import Dict

import numpy as np

from splash.ctf.config import CTFConfig
from splash.ctf.match import MatchResult, run_match, side_specs
from splash.runtime.model_file import load_model

EVAL_MAX_TIME = 720.0
EVAL_MAX_SCORE = 2


@dataclasses.dataclass(frozen=True)
class BCEvaluation:
    """One policy file's match and what identifies it."""

    policy: str
    kind: str
    sha256: str
    opponent: str
    sample: bool
    result: MatchResult

    @property
    def score(self) -> np.ndarray:
        return self.result.captures[:, 0] - self.result.captures[:, 1]

    def summary(self) -> Dict[str, object]:
        cfg = self.result.config
        return {"games": self.result.games, "wins": self.result.wins, "losses": self.result.losses,
                "draws": self.result.draws, "mean_score": float(self.score.mean()),
                "policy": self.policy, "kind": self.kind, "sha256": self.sha256, "opponent": self.opponent,
                "choice": "sample" if self.sample else "greedy", "seed": self.result.seed,
                "profile": cfg.profile, "max_time": cfg.max_time, "max_score": cfg.max_score,
                "varied_start": cfg.varied_start}


def evaluate_bc(policy: str, games: int = 100, opponent: str = "heuristic:easy", seed: int = 0,
                profile: str = "splash2024", sample: bool = False, max_time: float = EVAL_MAX_TIME,
                max_score: int = EVAL_MAX_SCORE, varied: bool = True, progress: bool = False) -> BCEvaluation:
    """Play ``games`` games of the policy file (every blue agent; or one file per agent, comma-separated)
    against ``opponent`` (red), each from its own seeded varied start (unless ``varied`` is False: then
    all from the fixed 2024 spawn)."""
    files = [f.strip() for f in policy.split(",")]
    models = [load_model(f) for f in files]
    team_size = int(models[0].obs_layout["team_size"])
    cfg = CTFConfig(profile=profile, team_size=team_size, max_time=max_time, max_score=max_score,
                    varied_start=varied)
    blue = side_specs(",".join(f"{'bc-sample' if sample else 'bc'}:{f}" for f in files), team_size, "policy")
    red = side_specs(opponent, team_size, "opponent")
    result = run_match(cfg, blue, red, n_games=games, seed=seed, progress=progress)
    kinds, hashes = ",".join(sorted({m.kind for m in models})), ",".join(m.sha256 for m in models)
    return BCEvaluation(policy, kinds, hashes, opponent, sample, result)


def format_evaluation(ev: BCEvaluation) -> str:
    """Plain-text table of one evaluation."""
    s = ev.summary()
    head = (f"{s['games']} games: {s['policy']} ({s['kind']}, {s['choice']}) vs {s['opponent']}, "
            f"profile {s['profile']}, {s['max_time']:g} s, max {s['max_score']} captures, seed {s['seed']}"
            f"{', varied start' if s['varied_start'] else ', fixed start'}")
    return "\n".join([head, f"{'wins':>5} {'losses':>7} {'draws':>6} {'mean_score':>11}",
                      f"{s['wins']:>5} {s['losses']:>7} {s['draws']:>6} {s['mean_score']:>11.2f}"])
