"""Noise-injected rollouts (splash.md §5): every game of a bin stepped together in the array engine,
bins spread over worker processes, each rollout from its own seeded varied start.

A bin is recorded every ``stride`` (4) steps plus its final state: the SPLASH trajectories are these
rows downsampled to every 40 steps, and D-REX cuts its snippets (every 4th step kept) from the fine
rows. Training bins are topped up with further seeded batches until ``games`` rollouts with η ≤
``max_eta`` are kept (the paper discards training rollouts with η > 2), so the pair count stays the
paper's.
"""
import multiprocessing
import os
from dataclasses import asdict, dataclass
from typing import Dict, List, Optional, Sequence

import numpy as np
from tqdm import tqdm

from splash.ctf.actions import action_map, joint_actions
from splash.ctf.config import CTFConfig
from splash.ctf.game import CTFGame
from splash.ctf.match import team_policies
from splash.ctf.policy import make_policy
from splash.options import OPTION_INDEX, FixedOption, OptionLevelPolicy
from splash.pairs import NOOP_BIN
from splash.rollouts.noise import noisy_policy
from splash.trajectory import Trajectory, outcome_of, save_trajectories, state_snapshot

STRIDE = 4          # fine rows (D-REX keeps every 4th step)
DOWNSAMPLE = 40     # SPLASH rows (splash.md §5: 7500 steps -> 188 states)
MAX_BATCHES = 20    # a training bin that cannot fill up after this many batches is an error


@dataclass(frozen=True)
class BinSpec:
    """One rollout bin: ``eps`` None = the no-op bin; ``role`` "train" (filtered by max_eta) or "unseen"."""

    name: str
    eps: Optional[float]
    games: int
    seed: int
    role: str = "train"
    max_eta: Optional[int] = 2


def bin_seed(seed: int, name: str, batch: int = 0) -> int:
    """A seed per (experiment seed, bin, batch): bins and their top-up batches never share a game."""
    words = [int(seed), batch] + list(name.encode())
    return int(np.random.SeedSequence(words).generate_state(1)[0])


def _blue_policies(cfg: CTFConfig, spec: str, eps: Optional[float], n: int, seed: int):
    rng = np.random.default_rng(seed)
    out = []
    for agent in range(cfg.team_size):
        if eps is None:
            out.append(OptionLevelPolicy(FixedOption("noop"), cfg, n, agent))
            continue
        base = make_policy(spec, cfg, agent, n, seed)
        out.append(noisy_policy(base, eps, cfg, n, agent, np.random.default_rng(rng.integers(1 << 62))))
    return out


def play_batch(cfg: CTFConfig, spec: str, red: Sequence[str], eps: Optional[float], n: int, seed: int,
               stride: int = STRIDE, progress: bool = False, desc: str = "") -> List[Trajectory]:
    """``n`` games at once, blue = ``spec`` with ε-greedy option noise (no-op if ``eps`` is None), red =
    ``red``; one fine Trajectory (every ``stride`` steps + the final state) per game, blue's side."""
    game = CTFGame(cfg, n_games=n, seed=seed)
    game.reset(varied=True)
    nb = cfg.team_size
    blue = _blue_policies(cfg, spec, eps, n, seed)
    policies = blue + team_policies(cfg, 1, list(red), n, seed)
    table = action_map(cfg)
    starts = [state_snapshot(game, g) for g in range(n)]
    rows = cfg.max_steps // stride + 2
    raw = np.zeros((rows, n, nb, cfg.obs_dim), np.float32)
    option = np.full((rows, n, nb), -1, np.int8)
    times = np.zeros((rows, n))
    count = np.zeros(n, np.int64)
    step = 0
    with tqdm(total=cfg.max_steps, desc=desc, unit="step", disable=not progress, leave=False) as bar:
        while not game.done.all():
            obs = game.observe(normalized=False)
            out = [p.act(obs[:, i]) for i, p in enumerate(policies)]
            if step % stride == 0:
                live = np.flatnonzero(~game.done)
                raw[count[live], live] = obs[live, :nb]
                option[count[live], live] = np.stack([p.last_option for p in blue], 1)[live]
                times[count[live], live] = game.time[live]
                count[live] += 1
            game.step(joint_actions(table, out))
            step += 1
            bar.update(1)
    final = game.observe(normalized=False)
    g = np.arange(n)
    raw[count, g] = final[:, :nb]
    times[count, g] = game.time
    count += 1
    trajs = []
    for k in range(n):
        t = count[k]
        res = outcome_of(game.captures[k], 0)
        trajs.append(Trajectory.build(
            cfg, raw[:t, k], option[:t, k].astype(np.int64), np.full((t, nb), -1), times[:t, k],
            seed=int(seed), game=k, team=0, agents=list(range(nb)), initial_state=starts[k],
            captures={"blue": int(game.captures[k, 0]), "red": int(game.captures[k, 1])}, source="rollout",
            eps=eps, bin=NOOP_BIN if eps is None else None, policy=spec if eps is not None else "option:noop",
            red=list(red), downsample=stride, **res))
    return trajs


def run_bin(cfg: CTFConfig, spec: str, red: Sequence[str], b: BinSpec, stride: int = STRIDE,
            progress: bool = False) -> Dict[str, object]:
    """Roll out one bin (topping training bins up past discarded η > max_eta games); returns the fine
    trajectories and a summary."""
    kept: List[Trajectory] = []
    discarded = played = batch = 0
    while len(kept) < b.games:
        if batch >= MAX_BATCHES:
            raise RuntimeError(f"bin {b.name}: only {len(kept)} of {b.games} rollouts with eta <= {b.max_eta} "
                               f"after {played} games; lower the bin's games or raise max_eta")
        need = b.games - len(kept)
        n = need if batch == 0 else max(need, min(b.games, 2 * need))
        seed = bin_seed(b.seed, b.name, batch)
        for tr in play_batch(cfg, spec, red, b.eps, n, seed, stride, progress, desc=f"bin {b.name}"):
            tr.meta["bin"] = b.name
            if b.role == "train" and b.max_eta is not None and tr.eta > b.max_eta:
                discarded += 1
            elif len(kept) < b.games:
                kept.append(tr)
        played += n
        batch += 1
    summary = dict(asdict(b), played=played, discarded_eta=discarded,
                   mean_eta=float(np.mean([t.eta for t in kept])),
                   wins=int(sum(t.psi > 0 for t in kept)), losses=int(sum(t.psi < 0 for t in kept)))
    return {"trajectories": kept, "summary": summary}


def _bin_job(args) -> Dict[str, object]:
    cfg, spec, red, b, out_dir, stride = args
    res = run_bin(cfg, spec, red, b, stride)
    fine = res["trajectories"]
    save_trajectories(os.path.join(out_dir, f"{b.name}.npz"), [t.downsample(DOWNSAMPLE // stride) for t in fine])
    if b.role == "train":
        save_trajectories(os.path.join(out_dir, f"{b.name}.fine.npz"), fine)
    return res["summary"]


def run_rollouts(cfg: CTFConfig, spec: str, red: Sequence[str], bins: Sequence[BinSpec], out_dir: str,
                 workers: int = 2, progress: bool = True, stride: int = STRIDE) -> List[Dict[str, object]]:
    """Every bin, ``workers`` processes at once; per bin ``<name>.npz`` (every 40 steps) and, for
    training bins, ``<name>.fine.npz`` (every ``stride`` steps) in ``out_dir``. Returns the summaries."""
    os.makedirs(out_dir, exist_ok=True)
    make_policy(spec, cfg, 0, 1, 0)          # a bad spec or file fails here, before any worker starts
    jobs = [(cfg, spec, list(red), b, out_dir, stride) for b in bins]
    summaries = []
    with tqdm(total=len(jobs), desc="rollouts", unit="bin", disable=not progress) as bar:
        if workers <= 1:
            for job in jobs:
                summaries.append(_bin_job(job))
                bar.update(1)
        else:
            with multiprocessing.get_context("spawn").Pool(min(workers, len(jobs))) as pool:
                for s in pool.imap(_bin_job, jobs):
                    summaries.append(s)
                    bar.update(1)
    return summaries
