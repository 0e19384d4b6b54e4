"""Options-level demonstrations played by the scripted demonstrator (a stand-in for the human), all
games of a batch stepped together, recorded as `splash.trajectory` trajectories, and replayed.

A demonstration is replayable from its seed, initial state and option stream (`replay`): blue's
recorded options drive blue, red's policy is rebuilt from its spec. That is exact for deterministic
opponents (``heuristic:easy``, ``heuristic:hard``, the attacker/defender heuristics); the medium
heuristics draw random numbers per batch and replay only in distribution.
"""
from typing import List, Optional, Sequence, Tuple

import numpy as np
from tqdm import tqdm

from splash.ctf.actions import action_map, joint_actions
from splash.ctf.config import CTFConfig
from splash.ctf.game import CTFGame
from splash.ctf.match import side_specs, team_policies
from splash.ctf.trace import Trace, TraceRecorder
from splash.demos.demonstrator import NAME
from splash.options.geometry import commands_to_actions
from splash.options.policy import OptionLevelPolicy
from splash.trajectory import META_KEYS, Trajectory, TrajectoryRecorder, config_to_dict, state_snapshot

DEMO_MAX_TIME = 720.0     # the paper's demonstrations: 720 s, at most 2 captures per team
DEMO_MAX_SCORE = 2


def demo_config(profile: str = "splash2024", max_time: float = DEMO_MAX_TIME,
                max_score: int = DEMO_MAX_SCORE) -> CTFConfig:
    """The demonstrations' game settings, with the seeded varied start on."""
    return CTFConfig(profile=profile, max_time=max_time, max_score=max_score, varied_start=True)


def play_options_games(cfg: CTFConfig, blue: Sequence[str], red: Sequence[str], n_games: int, seed: int,
                       progress: bool = False, source: str = "demo", **meta: object) -> List[Trajectory]:
    """Play ``n_games`` games at once; blue's policies must be options-level (e.g. ``demonstrator``).

    Returns blue's trajectory of every game with its options and the 4-set low-level actions they
    executed; ``meta`` extras (and the policy specs) go into every trajectory's meta.
    """
    game = CTFGame(cfg, n_games=n_games, seed=seed)
    policies = team_policies(cfg, 0, blue, n_games, seed) + team_policies(cfg, 1, red, n_games, seed)
    if not all(isinstance(p, OptionLevelPolicy) for p in policies[:cfg.team_size]):
        raise ValueError(f"blue policies {list(blue)} must all be options-level (option:<name>, demonstrator)")
    recorder = TrajectoryRecorder(cfg, 0, [state_snapshot(game, g) for g in range(n_games)])
    table = action_map(cfg)
    n = cfg.team_size
    with tqdm(total=cfg.max_steps, desc=f"{n_games} demonstration(s)", unit="step", disable=not progress,
              leave=False) as bar:
        while not game.done.all():
            raw = game.observe(normalized=False)
            outputs = [p.act(raw[:, i]) for i, p in enumerate(policies)]
            options = np.stack([p.last_option for p in policies[:n]], axis=1)
            actions = np.stack([commands_to_actions(cfg, out[:, 0], out[:, 1]) for out in outputs[:n]], axis=1)
            recorder.record(raw, options, actions)
            game.step(joint_actions(table, outputs))
            bar.update(1)
    return recorder.finish(game, seed=seed, source=source, blue=list(blue), red=list(red), **meta)


def generate_demos(n: int, opponent: str = "heuristic:easy", seed: int = 0, cfg: Optional[CTFConfig] = None,
                   progress: bool = False) -> List[Trajectory]:
    """``n`` demonstrations of the scripted demonstrator (stand-in for the human) against ``opponent``."""
    cfg = demo_config() if cfg is None else cfg
    red = side_specs(opponent, cfg.team_size, "opponent")
    return play_options_games(cfg, ["demonstrator"] * cfg.team_size, red, n, seed, progress,
                              demonstrator=NAME, opponent=opponent)


class _Replayed:
    """Chooser that plays back one recorded option stream (held past its end)."""

    def __init__(self, options: np.ndarray):
        self.options, self.t = options, 0

    def __call__(self, raw_obs: np.ndarray, norm_obs: np.ndarray) -> np.ndarray:
        row = self.options[min(self.t, len(self.options) - 1)]
        self.t += 1
        return np.array([max(int(row), 0)], dtype=np.intp)


def replay(traj: Trajectory) -> Tuple[Trajectory, Trace]:
    """Play a demonstration again from its seed, initial state and option stream.

    Returns the replayed trajectory (equal to ``traj`` row for row when red is deterministic) and
    the game's `Trace` for plotting.
    """
    cfg = traj.config()
    if traj.meta.get("team") != 0 or not isinstance(traj.meta.get("red"), list):
        raise ValueError("replay needs a blue options-level trajectory that names its red policies")
    seed = traj.meta["seed"]
    game = CTFGame(cfg, n_games=1, seed=seed)
    start = traj.meta["initial_state"]
    game.reset(pos=np.array(start["pos"])[None], heading=np.array(start["heading"])[None],
               speed=np.array(start["speed"])[None])
    blue = [OptionLevelPolicy(_Replayed(traj.option[:, k]), cfg, 1, k) for k in range(cfg.team_size)]
    policies = blue + team_policies(cfg, 1, traj.meta["red"], 1, seed)
    recorder = TrajectoryRecorder(cfg, 0, [start])
    tracer = TraceRecorder(cfg, [0])
    tracer.record(game)
    table = action_map(cfg)
    n = cfg.team_size
    while not game.done.all():
        raw = game.observe(normalized=False)
        outputs = [p.act(raw[:, i]) for i, p in enumerate(policies)]
        recorder.record(raw, np.stack([p.last_option for p in blue], axis=1),
                        np.stack([commands_to_actions(cfg, out[:, 0], out[:, 1]) for out in outputs[:n]], axis=1))
        game.step(joint_actions(table, outputs))
        tracer.record(game)
    extras = {k: v for k, v in traj.meta.items() if k not in META_KEYS + ("game",)}
    return recorder.finish(game, **dict(extras, seed=seed, source=traj.meta["source"]))[0], tracer.trace()


def summarize(trajs: Sequence[Trajectory]) -> dict:
    """Record of a set of demonstrations: games, wins/losses/draws, η > 0 count and distribution, and
    per agent how often (share of decided rows) each option was used."""
    from splash.options.geometry import OPTIONS

    eta = np.array([t.eta for t in trajs], dtype=int)
    psi = np.array([t.psi for t in trajs], dtype=int)
    usage = []
    n_agents = max((t.n_agents for t in trajs), default=0)
    for k in range(n_agents):
        opts = np.concatenate([t.option[:, k][t.option[:, k] >= 0] for t in trajs if t.n_agents > k])
        counts = np.bincount(opts, minlength=len(OPTIONS)) if opts.size else np.zeros(len(OPTIONS), int)
        usage.append({name: round(float(c) / max(1, opts.size), 4) for name, c in zip(OPTIONS, counts)})
    values, counts = np.unique(eta, return_counts=True)
    return {"games": len(trajs), "wins": int((psi > 0).sum()), "losses": int((psi < 0).sum()),
            "draws": int((psi == 0).sum()), "eta_positive": int((eta > 0).sum()),
            "mean_eta": float(eta.mean()) if len(eta) else 0.0,
            "eta": {str(int(v)): int(c) for v, c in zip(values, counts)},
            "option_use": usage,
            "settings": config_to_dict(trajs[0].config()) if trajs else {}}
