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
import os
import tempfile
from dataclasses import asdict, dataclass
from typing import Dict, Iterator, List, Optional, Sequence

import numpy as np
from tqdm import tqdm

from splash.ctf.actions import action_map, joint_actions
from splash.ctf.config import CTFConfig
from splash.ctf.game import CTFGame
from splash.ctf.match import side_specs, team_policies
from splash.ctf.policy import make_policy, spec_file, with_file
from splash.executors import Executor, PoolExecutor, checked
from splash.rollouts.noise import noisy_policy
from splash.trajectory import Trajectory, outcome_of, state_snapshot, trajectory_bytes, write_trajectory_bytes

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
    """len(eps) games at once in one engine from seeded varied starts: blue = ``spec`` (one spec for the
    team, or one per agent comma-separated, e.g. a per-agent RL team) with ε-greedy option noise
    ``eps[g]`` (the no-op option throughout where ``noop[g]``), red = ``red``; one fine Trajectory
    (every ``stride`` steps + the final state) per game, from blue's side."""
    n = len(eps)
    game = CTFGame(cfg, n_games=n, seed=seed)
    game.reset(varied=True)
    nb = cfg.team_size
    rng = np.random.default_rng(seed)
    specs = side_specs(spec, nb)
    blue = [noisy_policy(make_policy(specs[a], cfg, a, n, seed), eps, cfg, n, a,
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


def _file_bytes(specs: Sequence[str]) -> Dict[str, bytes]:
    """The content of every file the specs (each maybe one entry per agent) read (a BC policy), sent
    along to shards on other nodes."""
    out: Dict[str, bytes] = {}
    for s in (e for spec in specs for e in spec.split(",")):
        path = spec_file(s)
        if path is not None and path not in out:
            with open(path, "rb") as f:
                out[path] = f.read()
    return out


@contextlib.contextmanager
def _local_specs(specs: Sequence[str], files: Dict[str, bytes]) -> Iterator[List[str]]:
    """``specs`` reading the copies of ``files`` in a private temporary folder (removed after)."""
    with tempfile.TemporaryDirectory(prefix="splash-shard-") as tmp:
        local = {}
        for k, (path, data) in enumerate(files.items()):
            local[path] = os.path.join(tmp, f"{k}_{os.path.basename(path)}")
            with open(local[path], "wb") as f:
                f.write(data)
        yield [",".join(e if spec_file(e) is None else with_file(e, local[spec_file(e)]) for e in s.split(","))
               for s in specs]


def _shard_job(cfg: CTFConfig, specs: Sequence[str], bins: Sequence[BinSpec], seed: int, stride: int,
               files: Dict[str, bytes]) -> Dict[str, object]:
    """One shard's bins (``specs``: blue's, then red's), given and returned by value (the policy
    files' bytes in, the summaries and each bin's file bytes out), so a shard needs no file system
    shared with the process that writes the files. The trajectories name the specs as given."""
    with _local_specs(specs, files) as local:
        res = run_bins(cfg, local[0], local[1:], bins, seed, stride)
    given = dict(zip(local, specs))
    out = {}
    for b in bins:
        fine = res["trajectories"][b.name]
        for t in fine:
            t.meta.update(policy=given.get(t.meta["policy"], t.meta["policy"]), red=list(specs[1:]))
        out[f"{b.name}.npz"] = trajectory_bytes([t.downsample(DOWNSAMPLE // stride) for t in fine], b.name)
        if b.role == "train":
            out[f"{b.name}.fine.npz"] = trajectory_bytes(fine, b.name)
    return {"summaries": res["summaries"], "files": out}


def run_rollouts(cfg: CTFConfig, spec: str, red: Sequence[str], bins: Sequence[BinSpec], out_dir: str,
                 seed: int = 0, workers: int = 2, progress: bool = True, stride: int = STRIDE,
                 executor: Optional[Executor] = None) -> List[Dict[str, object]]:
    """Every bin; the bins dealt round-robin to ``workers`` shards, each stepping its bins' games in
    one engine, run on ``executor`` (default: ``workers`` spawned local processes, one even for one
    shard, for its single-threaded BLAS; Ray tasks with a RayExecutor). This process writes per bin
    ``<name>.npz`` (every 40 steps) and, for training bins, ``<name>.fine.npz`` (every ``stride``
    steps) into ``out_dir``. The dealing, not the executor, fixes the games: the same ``workers``
    give the same files anywhere. Returns the summaries in ``bins`` order."""
    os.makedirs(out_dir, exist_ok=True)
    for agent, s in enumerate(side_specs(spec, cfg.team_size)):
        make_policy(s, cfg, agent, 1, 0)     # a bad spec or file fails here, before any worker starts
    workers = max(1, min(workers, len(bins)))
    # deal by size so both workers get a similar number of games
    order = sorted(range(len(bins)), key=lambda i: -bins[i].games)
    shares = [[bins[i] for i in order[w::workers]] for w in range(workers)]
    specs = [spec, *red]
    files = _file_bytes(specs)
    jobs = [(cfg, specs, share, seed, stride, files) for share in shares]
    executor = executor or PoolExecutor(workers)
    labels = [f"rollout shard {k + 1} of {len(jobs)} (bins {','.join(b.name for b in share)})"
              for k, share in enumerate(shares)]
    done: Dict[str, Dict[str, object]] = {}
    with tqdm(total=len(jobs), desc=f"rollouts ({workers} shard(s))", unit="shard", disable=not progress) as bar:
        for _, shard in checked(executor, _shard_job, jobs, labels):
            for name, data in shard["files"].items():      # written as each shard comes back
                write_trajectory_bytes(os.path.join(out_dir, name), data)
            done.update((s["name"], s) for s in shard["summaries"])
            bar.update(1)
    return [done[b.name] for b in bins]
