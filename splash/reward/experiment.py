"""The paper's experiment end to end (issue 8): rollouts, pairs, SPLASH and its ablations, D-REX,
evaluation, figures, runtime files. Each stage is a function the CLI also exposes on its own."""
import glob
import json
import math
import os
import sys
import time
from dataclasses import dataclass, replace
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from splash.ctf.config import CTFConfig
from splash.executors import Executor, PoolExecutor, checked
from splash.pairs import (NOOP_BIN, AgentBank, PairSet, bank_from_trajectories, bin_name, build_pairs,
                          pairs_per_bin, split_games)
from splash.rollouts import DOWNSAMPLE, STRIDE, BinSpec, run_rollouts
from splash.trajectory import Trajectory, load_trajectories

METHODS = ("splash", "drex", "splash_no_pruning", "splash_no_if", "splash_no_dr")
# not learned, evaluated beside the methods: the running score difference read off each state
# (splash.evaluate.score_reward), what a reward that knows only the score reaches
REFERENCE = "score_reference"
SPLITS = ("validation", "unseen", "demos")


@dataclass(frozen=True)
class Preset:
    """Sizes of one experiment (paper: splash.md §5-§7)."""

    train_eps: Tuple[float, ...] = (0.5, 0.67, 0.83, 1.0)
    unseen_eps: Tuple[float, ...] = (0.0, 0.1, 0.25)
    games: int = 100            # per training bin (and the no-op bin)
    unseen_games: int = 100
    max_time: float = 750.0
    max_score: int = 10
    max_eta: int = 2
    train_frac: float = 0.8
    epochs: float = 10.0


PRESETS = {"paper": Preset(), "small": Preset(games=10, unseen_games=6, max_time=300.0)}


def experiment_config(demos: Sequence[Trajectory], preset: Preset) -> CTFConfig:
    """The rollouts' configuration: the demonstrations' profile and team size, the preset's time/score."""
    cfg = demos[0].config()
    return replace(cfg, max_time=preset.max_time, max_score=preset.max_score)


def check_demos(demos: Sequence[Trajectory], where: str) -> None:
    """All demonstrations of one profile and team size, or a ValueError naming the odd one out."""
    if not demos:
        raise ValueError(f"{where}: no demonstrations found")
    c0 = demos[0].config()
    for k, d in enumerate(demos):
        c = d.config()
        if (c.profile, c.team_size) != (c0.profile, c0.team_size):
            raise ValueError(f"{where}: demonstration {k} is profile {c.profile} {c.team_size}v{c.team_size}, "
                             f"the first is {c0.profile} {c0.team_size}v{c0.team_size}")


def load_dir(path: str, pattern: str = "*.npz") -> List[Trajectory]:
    """Every trajectory of every matching file of a folder (or one file), in name order."""
    files = [path] if os.path.isfile(path) else sorted(glob.glob(os.path.join(path, pattern)))
    if not files:
        raise ValueError(f"{path}: no trajectory files ({pattern})")
    out: List[Trajectory] = []
    for f in files:
        out.extend(load_trajectories(f))
    return out


def bins_of(preset: Preset) -> List[BinSpec]:
    """Training bins (noise schedule + no-op) then the unseen bins."""
    out = [BinSpec(bin_name(e), float(e), preset.games, "train", preset.max_eta) for e in preset.train_eps]
    out.append(BinSpec(NOOP_BIN, None, preset.games, "train", preset.max_eta))
    out += [BinSpec(bin_name(e), float(e), preset.unseen_games, "unseen", None) for e in preset.unseen_eps]
    return out


def preset_with(name: str, games: Optional[int] = None, unseen_games: Optional[int] = None) -> Preset:
    """A preset with its rollout counts overridden (to run a measured fraction of it)."""
    p = PRESETS[name]
    return replace(p, games=games or p.games, unseen_games=unseen_games or p.unseen_games)


def plan(preset_name: str, seed: int, p: Optional[Preset] = None, team_size: int = 2) -> Dict[str, object]:
    """What an experiment will do, without doing it (``--dry-run``)."""
    p = p or PRESETS[preset_name]
    bins = bins_of(p)
    n_train_bins = len(p.train_eps) + 1
    per_bin = int(round(p.train_frac * p.games)) * team_size
    pairs = math.comb(n_train_bins, 2) * per_bin ** 2
    steps = int(round(p.max_time / 0.1))
    agent_steps = sum(b.games for b in bins) * steps * 2 * team_size
    # rates measured on this project's idle 2-core machine (BENCHMARKS.md, 2026-12-17): ~1.5e5
    # agent-steps/s over both workers with options-BC in the loop; at the paper's 100 rollouts a bin
    # and 10 epochs a fast SPLASH run costs ~130 s and D-REX (snippets of the every-4-steps rollouts,
    # ~90,000 states a step) ~720 (both grow with the states, not the pairs); with 2 workers D-REX
    # runs beside SPLASH and its 3 ablations
    scale = p.games / 100 * p.epochs / 10
    est = agent_steps / 1.5e5 + max(720.0, 130.0 * (len(METHODS) - 1)) * scale + 30
    return {"preset": preset_name, "seed": seed, "rollouts_per_training_bin": p.games,
            "bins": [{"name": b.name, "eps": b.eps, "role": b.role, "rollouts": b.games} for b in bins],
            "split": {"train": p.train_frac, "validation": round(1 - p.train_frac, 6)},
            "max_time": p.max_time, "max_score": p.max_score, "discard_eta_above": p.max_eta,
            "downsample": DOWNSAMPLE, "pairs_before_pruning": pairs, "methods": list(METHODS),
            "estimated_seconds": round(est),
            "estimate_note": "idle 2-core machine; a busy one takes several times longer"}


def rollout_stage(cfg: CTFConfig, policy: str, red: Sequence[str], preset: Preset, seed: int, out_dir: str,
                  workers: int = 2, progress: bool = True, executor: Optional[Executor] = None) -> List[Dict[str, object]]:
    summaries = run_rollouts(cfg, policy, red, bins_of(preset), out_dir, seed, workers, progress, executor=executor)
    with open(os.path.join(out_dir, "rollouts.json"), "w") as f:
        json.dump({"policy": policy, "red": list(red), "bins": summaries}, f, indent=1)
    return summaries


def load_rollouts(rollout_dir: str) -> Tuple[Dict[str, List[Trajectory]], Dict[str, str]]:
    """Trajectories (every 40 steps) per bin and each bin's role, from a rollouts folder."""
    info_path = os.path.join(rollout_dir, "rollouts.json")
    if not os.path.exists(info_path):
        raise ValueError(f"{rollout_dir}: no rollouts.json (run 'splash reward rollouts' first)")
    with open(info_path) as f:
        info = json.load(f)
    trajs, roles = {}, {}
    for b in info["bins"]:
        trajs[b["name"]] = load_trajectories(os.path.join(rollout_dir, f"{b['name']}.npz"))
        roles[b["name"]] = b["role"]
    return trajs, roles


def role_bank(trajs: Dict[str, List[Trajectory]], roles: Dict[str, str], role: str = "train") -> AgentBank:
    """One bank of every bin of a role ("train" or "unseen"), bins in folder order."""
    names = [n for n in trajs if roles[n] == role]
    flat = [t for n in names for t in trajs[n]]
    return bank_from_trajectories(flat)


def pair_stage(bank: AgentBank, preset: Preset, seed: int) -> Tuple[np.ndarray, PairSet, PairSet, Dict]:
    """Split, then pruned and unpruned training pairs; the counts for pairs.json."""
    train = split_games(bank, preset.train_frac, seed)
    pruned = build_pairs(bank, train, prune=True)
    full = build_pairs(bank, train, prune=False)
    per_bin = pairs_per_bin(bank, pruned)
    empty = [b for b, n in per_bin.items() if n == 0]
    counts = dict(pruned.counts, pairs_per_bin_after_pruning=per_bin,
                  training_units=int(train.sum()), validation_units=int((~train).sum()),
                  empty_bins_after_pruning=empty)
    return train, pruned, full, counts


def fine_bank(rollout_dir: str, trajs: Dict[str, List[Trajectory]], roles: Dict[str, str]) -> AgentBank:
    """The training bins every 4 steps (D-REX's snippet source), unit for unit the same as role_bank."""
    names = [n for n in trajs if roles[n] == "train"]
    return bank_from_trajectories([t for n in names for t in load_trajectories(os.path.join(rollout_dir, f"{n}.fine.npz"))])


def train_one(method: str, bank: AgentBank, fine: Optional[AgentBank], train: np.ndarray, pruned: PairSet,
              full: PairSet, cfg: CTFConfig, out_dir: str, seed: int, epochs: float, trainer: str = "fast",
              progress: bool = True) -> Dict[str, object]:
    """Train one method and export it as a runtime reward file ``out_dir/<method>.npz``; its history."""
    from splash.reward.drex import snippet_pairs, train_drex
    from splash.reward.loss import LossConfig
    from splash.reward.net import export_reward
    from splash.reward.train import TrainConfig, train_splash

    if method not in METHODS:
        raise ValueError(f"method {method!r} is not one of {METHODS}")
    os.makedirs(out_dir, exist_ok=True)
    tcfg = TrainConfig(trainer=trainer, epochs=epochs, seed=seed)
    runs = {"splash": (pruned, LossConfig()), "splash_no_pruning": (full, LossConfig()),
            "splash_no_if": (pruned, LossConfig(initial_final=False)), "splash_no_dr": (pruned, LossConfig(dr=False))}
    t0 = time.perf_counter()
    if method == "drex":
        if fine is None:
            raise ValueError("D-REX needs the fine (every 4 steps) rollouts of the training bins")
        snips = snippet_pairs(fine, train, full.counts["before_pruning"], np.random.default_rng(seed + 1), STRIDE)
        net, hist = train_drex(fine, snips, tcfg, progress)
    else:
        pairs, lcfg = runs[method]
        net, hist = train_splash(bank, pairs, lcfg, tcfg, progress, desc=method)
    path = os.path.join(out_dir, f"{method}.npz")
    sha = export_reward(net, path, cfg, {"method": method, "seed": seed, "trainer": hist["trainer"],
                                         "loss": hist["loss_config"], "pairs": hist["pairs"]})
    return dict(hist, file=path, sha256=sha, wall_seconds=time.perf_counter() - t0)


def train_methods(bank: AgentBank, fine: Optional[AgentBank], train: np.ndarray, pruned: PairSet, full: PairSet,
                  cfg: CTFConfig, out_dir: str, seed: int, epochs: float, trainer: str = "fast",
                  methods: Sequence[str] = METHODS, progress: bool = True) -> Dict[str, Dict[str, object]]:
    """Train each method in this process, one after the other (see ``train_methods_parallel``)."""
    return {m: train_one(m, bank, fine, train, pruned, full, cfg, out_dir, seed, epochs, trainer, progress)
            for m in methods}


def _train_job(method: str, rollout_dir: str, pairs_path: str, cfg: CTFConfig, out_dir: str, seed: int,
               epochs: float, trainer: str) -> Tuple[str, Dict[str, object]]:
    """One method in a spawned worker: it reads the rollouts and pairs files itself (no large arrays
    cross the process boundary) and trains with one torch thread."""
    import torch

    torch.set_num_threads(1)
    trajs, roles = load_rollouts(rollout_dir)
    bank = role_bank(trajs, roles, "train")
    train, pruned, full = load_pairs(pairs_path, bank)
    fine = fine_bank(rollout_dir, trajs, roles) if method == "drex" else None
    return method, train_one(method, bank, fine, train, pruned, full, cfg, out_dir, seed, epochs, trainer, False)


def train_methods_parallel(rollout_dir: str, pairs_path: str, cfg: CTFConfig, out_dir: str, seed: int,
                           epochs: float, trainer: str = "fast", methods: Sequence[str] = METHODS,
                           workers: int = 2, progress: bool = True) -> Dict[str, Dict[str, object]]:
    """The methods' trainings spread over ``workers`` spawned local processes (each method is
    independent and single-threaded torch is the efficient setting for this small net, so two cores
    train two methods at once; local, also under Ray: the jobs read the run's files). Same files and
    histories as ``train_methods``, returned in ``methods`` order."""
    from tqdm import tqdm

    order = sorted(methods, key=lambda m: m != "drex")          # the longest first, so the pool ends together
    jobs = [(m, rollout_dir, pairs_path, cfg, out_dir, seed, epochs, trainer) for m in order]
    done: Dict[str, Dict[str, object]] = {}
    with tqdm(total=len(jobs), desc=f"training ({workers} worker(s))", unit="method", disable=not progress) as bar:
        for _, (m, hist) in checked(PoolExecutor(workers), _train_job, jobs, [f"training {m}" for m in order]):
            done[m] = hist
            bar.update(1)
    return {m: done[m] for m in methods}


def _rewards(model, bank: AgentBank) -> np.ndarray:
    return np.asarray(model.forward(bank.states), dtype=np.float64).reshape(-1)


def evaluate_models(models: Dict[str, str], banks: Dict[str, AgentBank], train_bank: AgentBank,
                    out_dir: str) -> Dict[str, Dict[str, object]]:
    """§9 for each runtime reward file: per split correlations and pair accuracy, events, figures."""
    from splash.evaluate.figures import extrapolation_plot, reward_over_game_plot
    from splash.evaluate.metrics import score_reward, team_series, unit_returns
    from splash.runtime import load_model

    os.makedirs(out_dir, exist_ok=True)
    metrics: Dict[str, Dict[str, object]] = {}
    fig3, curves = {}, {}
    games = [b for s, b in banks.items() if s in ("validation", "unseen")]
    event_bank = _concat(games)
    series = team_series(event_bank, np.zeros(len(event_bank.states)))
    # Fig. 4 game: the one with the most captures by both sides (ties: the first)
    pick = max(range(len(series)), key=lambda k: (min(series[k]["team"][-1], series[k]["opponent"][-1]),
                                                  series[k]["team"][-1] + series[k]["opponent"][-1]))
    for name, path in models.items():
        model = load_model(path, kind="reward")
        metrics[name] = _method_metrics(lambda b: _rewards(model, b), banks, event_bank)
        if name in ("splash", "drex"):
            fig3[name] = {s: {"pred": unit_returns(b, _rewards(model, b)), "eta": b.eta}
                          for s, b in dict(banks, train=train_bank).items() if s != "validation"}
        curves[name] = team_series(event_bank, _rewards(model, event_bank))[pick]["reward"]
    if fig3:
        extrapolation_plot(os.path.join(out_dir, "fig3_extrapolation.png"), fig3)
    s = series[pick]
    t = np.arange(len(s["team"])) * DOWNSAMPLE * 0.1
    reward_over_game_plot(os.path.join(out_dir, "fig4_reward_over_game.png"), curves, t, s["team"], s["opponent"],
                          title=f"team reward over one game ({int(s['team'][-1])}:{int(s['opponent'][-1])})")
    metrics[REFERENCE] = _method_metrics(score_reward, banks, event_bank)
    return metrics


def _method_metrics(reward, banks: Dict[str, AgentBank], event_bank: AgentBank) -> Dict[str, object]:
    """One reward's numbers: per split, then over the capture events of ``event_bank``."""
    from splash.evaluate.metrics import event_metrics, split_metrics

    m: Dict[str, object] = {split: split_metrics(b, reward(b)) for split, b in banks.items()}
    m.update(event_metrics(event_bank, reward(event_bank)))
    return m


def _concat(banks: Sequence[AgentBank]) -> AgentBank:
    states = np.concatenate([b.states for b in banks])
    offs, base, games, g0 = [np.zeros(1, np.int64)], 0, [], 0
    for b in banks:
        offs.append(b.offsets[1:] + base)
        base += len(b.states)
        games.append(b.game + g0)
        g0 += int(b.game.max()) + 1
    cat = lambda f: np.concatenate([getattr(b, f) for b in banks])  # noqa: E731
    return AgentBank(states, np.concatenate(offs), cat("eta"), cat("psi"), cat("bin"), np.concatenate(games),
                     cat("agent"), cat("raw_scores"))


def metrics_markdown(metrics: Dict[str, Dict[str, object]], header: str) -> str:
    """The ablation table and the per-split numbers as Markdown."""
    lines = [header, "", f"`{REFERENCE}` is not learned: the running score difference read off each state, "
             "what a reward that knows only the score reaches. τ max: the highest Kendall τ-b a ranking "
             "without ties can reach on the split (η, a capture count, ties often; learned returns do not).", "",
             "| method | split | Pearson | Spearman | Kendall τ | τ max | pair acc. |", "|---|---|---|---|---|---|---|"]
    for name, m in metrics.items():
        for split in SPLITS:
            if split in m:
                v = m[split]
                lines.append(f"| {name} | {split} (n={v['n']}) | {v['pearson']:.3f} | {v['spearman']:.3f} | "
                             f"{v['kendall']:.3f} | {v.get('kendall_ceiling', float('nan')):.3f} | "
                             f"{v['pair_accuracy']:.3f} |")
    lines += ["", "| method | capture-event sign accuracy | events | corr. with running score difference |",
              "|---|---|---|---|"]
    for name, m in metrics.items():
        lines.append(f"| {name} | {m['event_sign_accuracy']:.3f} | {m['capture_events']} | "
                     f"{m['score_diff_correlation']:.3f} |")
    return "\n".join(lines) + "\n"


def demo_bank(demos: Sequence[Trajectory], cfg: CTFConfig) -> AgentBank:
    """Demonstrations at the rollouts' sampling (every 40 steps of the engine), normalized by the
    rollouts' configuration ``cfg`` (the demonstrations' own max score of 2 would put their score
    entries on another scale than the reward was trained on)."""
    out = []
    for d in demos:
        every = DOWNSAMPLE // int(d.meta.get("downsample", 1))
        out.append(d.downsample(max(1, every)).normalized_for(cfg))
    return bank_from_trajectories(out, bins=["demo"] * len(out))


PAIRS_FORMAT, PAIRS_VERSION = "splash-pairs", 1


def save_pairs(path: str, bank: AgentBank, train: np.ndarray, pruned: PairSet, full: PairSet, counts: Dict) -> None:
    """Pairs file (npz, no pickles): the split and both pair sets as unit indices of the rollouts'
    training bank, with a JSON header that lets ``load_pairs`` check it belongs to those rollouts."""
    header = {"format": PAIRS_FORMAT, "version": PAIRS_VERSION, "units": int(bank.n),
              "bins": sorted(set(bank.bin.tolist())), "counts": counts}
    np.savez(path, header=np.array(json.dumps(header)), train=train, worse=pruned.worse, better=pruned.better,
             worse_all=full.worse, better_all=full.better)


def load_pairs(path: str, bank: AgentBank) -> Tuple[np.ndarray, PairSet, PairSet]:
    """The split and the (pruned, unpruned) pairs of a pairs file, checked against ``bank``."""
    try:
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(str(z["header"]))
            arrays = {k: z[k] for k in ("train", "worse", "better", "worse_all", "better_all")}
    except (OSError, KeyError, ValueError) as exc:
        raise ValueError(f"{path}: not a pairs file ({exc})") from None
    if header.get("format") != PAIRS_FORMAT or header.get("version") != PAIRS_VERSION:
        raise ValueError(f"{path}: format {header.get('format')!r} version {header.get('version')!r}, "
                         f"expected {PAIRS_FORMAT!r} version {PAIRS_VERSION}")
    if header["units"] != bank.n:
        raise ValueError(f"{path}: made for {header['units']} training units, these rollouts have {bank.n}")
    counts = header["counts"]
    return (arrays["train"], PairSet(arrays["worse"], arrays["better"], counts),
            PairSet(arrays["worse_all"], arrays["better_all"], {"before_pruning": counts["before_pruning"]}))


def dump_json(obj) -> str:
    """JSON text of metrics and histories (numpy values as lists, anything else as its text)."""
    return json.dumps(obj, indent=1, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))


def _red_of(demos, red: Optional[str], team_size: int) -> List[str]:
    from splash.ctf.match import side_specs

    if red:
        return side_specs(red, team_size, "red")
    found = demos[0].meta.get("red") if demos else None
    if isinstance(found, list) and len(found) == team_size:
        return [str(s) for s in found]
    return side_specs(found if isinstance(found, str) else "heuristic:easy", team_size, "red")


def run_experiment(preset: str, demos_dir: str, out: str, seed: int, policy: Optional[str], red: Optional[str],
                   trainer: str, workers: int, progress: bool, sizes=None,
                   methods: Optional[Sequence[str]] = None, executor=None) -> Dict[str, object]:
    """The experiment behind the command; returns metrics.json's content. ``methods``: a subset of
    ``experiment.METHODS`` to train (default all; a sweep's --methods); ``executor``: where the
    ``workers`` rollout shards run (default local processes)."""
    p = sizes or PRESETS[preset]
    timings: Dict[str, float] = {}
    t0 = time.perf_counter()
    demos = load_dir(demos_dir)
    check_demos(demos, demos_dir)
    cfg = experiment_config(demos, p)
    os.makedirs(out, exist_ok=True)
    if policy is None:
        from splash.bc.train import train_from_trajectories

        path = os.path.join(out, "options_bc.npz")
        train_from_trajectories(demos, "options", seed, path)
        policy = f"bc:{path}"
        timings["options_bc"] = time.perf_counter() - t0
    reds = _red_of(demos, red, cfg.team_size)
    t = time.perf_counter()
    roll_dir = os.path.join(out, "rollouts")
    rollout_stage(cfg, policy, reds, p, seed, roll_dir, workers, progress, executor)
    timings["rollouts"] = time.perf_counter() - t
    t = time.perf_counter()
    trajs, roles = load_rollouts(roll_dir)
    bank = role_bank(trajs, roles, "train")
    train, pruned, full, counts = pair_stage(bank, p, seed)
    pairs_path = os.path.join(out, "pairs.npz")
    save_pairs(pairs_path, bank, train, pruned, full, counts)
    with open(os.path.join(out, "pairs.json"), "w") as f:
        json.dump(counts, f, indent=1)
    if counts["empty_bins_after_pruning"]:
        print(f"warning: bins {counts['empty_bins_after_pruning']} have no pair left after pruning", file=sys.stderr)
    timings["pairs"] = time.perf_counter() - t
    t = time.perf_counter()
    models_dir, methods = os.path.join(out, "models"), list(methods or METHODS)
    if workers > 1:
        hist = train_methods_parallel(roll_dir, pairs_path, cfg, models_dir, seed, p.epochs, trainer, methods,
                                         workers, progress)
    else:
        fine = fine_bank(roll_dir, trajs, roles) if "drex" in methods else None
        hist = train_methods(bank, fine, train, pruned, full, cfg, models_dir, seed, p.epochs, trainer,
                                methods=methods, progress=progress)
    timings["train"] = time.perf_counter() - t
    for m, h in hist.items():
        timings[f"train_{m}"] = h["wall_seconds"]
    t = time.perf_counter()
    banks = {"validation": bank.subset(np.flatnonzero(~train)),
             "unseen": role_bank(trajs, roles, "unseen"), "demos": demo_bank(demos, cfg)}
    metrics = evaluate_models({m: h["file"] for m, h in hist.items()}, banks, bank.subset(np.flatnonzero(train)), out)
    timings["evaluate"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t0
    header = (f"# SPLASH experiment, preset {preset} ({p.games} rollouts a training bin, {p.unseen_games} an "
              f"unseen one, {p.max_time:g} s), seed {seed}, policy {policy}, red {','.join(reds)}, trainer {trainer}")
    with open(os.path.join(out, "metrics.json"), "w") as f:
        f.write(dump_json(metrics))
    with open(os.path.join(out, "metrics.md"), "w") as f:
        f.write(metrics_markdown(metrics, header))
    with open(os.path.join(out, "timings.json"), "w") as f:
        json.dump({k: round(v, 2) for k, v in timings.items()}, f, indent=1)
    with open(os.path.join(out, "training.json"), "w") as f:
        f.write(dump_json({m: {k: v for k, v in h.items() if k != "loss"} for m, h in hist.items()}))
    return metrics
