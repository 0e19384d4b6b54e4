"""Noise-injected rollouts (splash.md §5): the games of several bins stepped together in one array
engine per worker process (the per-step Python cost of the policies is shared by all of them), each
rollout from its own seeded varied start.

A bin is recorded every ``stride`` (4) steps plus its final state: the SPLASH trajectories are these
rows downsampled to every 40 steps, and D-REX cuts its snippets (every 4th step kept) from the fine
rows. Training bins are topped up with further seeded batches until ``games`` rollouts with η ≤
``max_eta`` are kept (the paper discards training rollouts with η > 2), so the pair count stays the
paper's.
"""
import contextlib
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
    role: str = "train"
    max_eta: Optional[int] = 2


def bin_seed(seed: int, name: str, batch: int = 0) -> int:
    """A seed per (experiment seed, bin, batch): bins and their top-up batches never share a game."""
    words = [int(seed), batch] + list(name.encode())
    return int(np.random.SeedSequence(words).generate_state(1)[0])


def play_games(cfg: CTFConfig, spec: str, red: Sequence[str], eps: np.ndarray, noop: np.ndarray, seed: int,
               stride: int = STRIDE, progress: bool = False, desc: str = "rollouts") -> List[Trajectory]:
    """len(eps) games at once in one engine from seeded varied starts: blue = ``spec`` with ε-greedy
    option noise ``eps[g]`` (the no-op option throughout where ``noop[g]``), red = ``red``; one fine
    Trajectory (every ``stride`` steps + the final state) per game, from blue's side."""
    n = len(eps)
    game = CTFGame(cfg, n_games=n, seed=seed)
    game.reset(varied=True)
    nb = cfg.team_size
    rng = np.random.default_rng(seed)
    blue = [noisy_policy(make_policy(spec, cfg, a, n, seed), eps, cfg, n, a,
                         np.random.default_rng(rng.integers(1 << 62)), noop) for a in range(nb)]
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
        trajs.append(Trajectory.build(
            cfg, raw[:t, k], option[:t, k].astype(np.int64), np.full((t, nb), -1), times[:t, k],
            seed=int(seed), game=k, team=0, agents=list(range(nb)), initial_state=starts[k],
            captures={"blue": int(game.captures[k, 0]), "red": int(game.captures[k, 1])}, source="rollout",
            eps=None if noop[k] else float(eps[k]), policy="option:noop" if noop[k] else spec,
            red=list(red), downsample=stride, **outcome_of(game.captures[k], 0)))
    return trajs


def run_bins(cfg: CTFConfig, spec: str, red: Sequence[str], bins: Sequence[BinSpec], seed: int,
             stride: int = STRIDE, progress: bool = False) -> Dict[str, object]:
    """All ``bins`` in one engine; training bins topped up (in further joint batches) past discarded
    η > max_eta games. Returns the fine trajectories per bin and a summary per bin."""
    kept: Dict[str, List[Trajectory]] = {b.name: [] for b in bins}
    info = {b.name: {"played": 0, "discarded_eta": 0} for b in bins}
    for batch in range(MAX_BATCHES):
        need = {b.name: b.games - len(kept[b.name]) for b in bins}
        todo = [b for b in bins if need[b.name] > 0]
        if not todo:
            break
        # a first batch of exactly the bins' sizes; top-ups play twice what is missing (at most a bin)
        sizes = [need[b.name] if batch == 0 else min(b.games, 2 * need[b.name]) for b in todo]
        eps = np.concatenate([np.full(k, 0.0 if b.eps is None else b.eps) for b, k in zip(todo, sizes)])
        noop = np.concatenate([np.full(k, b.eps is None) for b, k in zip(todo, sizes)])
        which = np.repeat(np.arange(len(todo)), sizes)
        bseed = bin_seed(seed, "+".join(b.name for b in todo), batch)
        trajs = play_games(cfg, spec, red, eps, noop, bseed, stride, progress,
                           desc=f"bins {','.join(b.name for b in todo)}")
        for tr, w in zip(trajs, which):
            b = todo[w]
            tr.meta["bin"] = b.name
            info[b.name]["played"] += 1
            if b.role == "train" and b.max_eta is not None and tr.eta > b.max_eta:
                info[b.name]["discarded_eta"] += 1
            elif len(kept[b.name]) < b.games:
                kept[b.name].append(tr)
    short = [b.name for b in bins if len(kept[b.name]) < b.games]
    if short:
        raise RuntimeError(f"bins {short}: fewer than the asked rollouts with eta <= max_eta after "
                           f"{MAX_BATCHES} batches; ask for fewer games or raise max_eta")
    summaries = []
    for b in bins:
        k = kept[b.name]
        summaries.append(dict(asdict(b), **info[b.name], mean_eta=float(np.mean([t.eta for t in k])),
                              wins=int(sum(t.psi > 0 for t in k)), losses=int(sum(t.psi < 0 for t in k))))
    return {"trajectories": kept, "summaries": summaries}


@contextlib.contextmanager
def _single_threaded_blas():
    """Workers start with one BLAS thread: the policies' small matrix products are many times slower
    with a thread pool per process on a busy machine (measured 17 ms vs 115 ms a forward pass)."""
    names = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
    old = {k: os.environ.get(k) for k in names}
    os.environ.update({k: "1" for k in names})
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _worker_job(args) -> List[Dict[str, object]]:
    cfg, spec, red, bins, seed, out_dir, stride = args
    res = run_bins(cfg, spec, red, bins, seed, stride)
    for b in bins:
        fine = res["trajectories"][b.name]
        save_trajectories(os.path.join(out_dir, f"{b.name}.npz"), [t.downsample(DOWNSAMPLE // stride) for t in fine])
        if b.role == "train":
            save_trajectories(os.path.join(out_dir, f"{b.name}.fine.npz"), fine)
    return res["summaries"]


def run_rollouts(cfg: CTFConfig, spec: str, red: Sequence[str], bins: Sequence[BinSpec], out_dir: str,
                 seed: int = 0, workers: int = 2, progress: bool = True, stride: int = STRIDE) -> List[Dict[str, object]]:
    """Every bin; the bins dealt round-robin to ``workers`` spawned processes (one is spawned too, for
    its single-threaded BLAS), each stepping its bins' games in one engine. Per bin ``<name>.npz``
    (every 40 steps) and, for training bins, ``<name>.fine.npz`` (every ``stride`` steps) in
    ``out_dir``. Returns the summaries in ``bins`` order."""
    os.makedirs(out_dir, exist_ok=True)
    make_policy(spec, cfg, 0, 1, 0)          # a bad spec or file fails here, before any worker starts
    workers = max(1, min(workers, len(bins)))
    # deal by size so both workers get a similar number of games
    order = sorted(range(len(bins)), key=lambda i: -bins[i].games)
    shares = [[bins[i] for i in order[w::workers]] for w in range(workers)]
    jobs = [(cfg, spec, list(red), share, seed, out_dir, stride) for share in shares]
    results = []
    with tqdm(total=len(jobs), desc=f"rollouts ({workers} worker(s))", unit="worker", disable=not progress) as bar, \
            _single_threaded_blas(), multiprocessing.get_context("spawn").Pool(workers) as pool:
        for r in pool.imap_unordered(_worker_job, jobs):
            results.append(r)
            bar.update(1)
    done: Dict[str, Dict[str, object]] = {}
    for r in results:
        for s in r:
            done[s["name"]] = s
    return [done[b.name] for b in bins]
