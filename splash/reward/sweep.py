"""Sweeps of the reward experiment (issue 13): a grid of seeds x opponents x team sizes x profiles
expanded into independent ``run_experiment`` runs, each in its own folder, executed by one small
executor interface (a local process pool, or Ray on a cluster), resumable, summarized over seeds.

A run is finished when its ``done.json`` exists (written last, after the experiment's own files), so
a sweep stopped anywhere (Ctrl-C, a lost node) resumes by skipping finished runs; a partial folder is
cleared and run again. A failed run writes ``error.json`` and does not stop the others.
"""
import json
import math
import os
import re
import shutil
import time
from dataclasses import asdict, dataclass, replace
from typing import Callable, Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from splash.executors import Executor
from splash.reward.experiment import METHODS, REFERENCE, SPLITS, Preset, preset_with, run_experiment

SPLIT_METRICS = ("pearson", "spearman", "kendall", "pair_accuracy")
EVENT_METRICS = ("event_sign_accuracy", "score_diff_correlation")
DONE, ERROR = "done.json", "error.json"


@dataclass(frozen=True)
class RunSpec:
    """One experiment of a sweep; ``condition`` is everything but the seed (what seeds are pooled over)."""

    preset: str
    seed: int
    opponent: str
    team_size: int
    profile: str
    methods: Tuple[str, ...]
    games: Optional[int] = None
    unseen_games: Optional[int] = None
    max_time: Optional[float] = None
    trainer: str = "fast"
    rollout_workers: int = 1    # a run's rollout shards (its bins' seeds depend on how they are dealt)

    @property
    def condition(self) -> str:
        return f"{self.preset}_{self.profile}_{self.team_size}v{self.team_size}_{_slug(self.opponent)}"

    @property
    def name(self) -> str:
        return f"{self.condition}_s{self.seed}"

    def as_dict(self) -> Dict[str, object]:
        """JSON-able (done.json's ``spec``; ``RunSpec(**d)`` rebuilds it, methods as a list)."""
        return dict(asdict(self), methods=list(self.methods))

    def sizes(self) -> Preset:
        p = preset_with(self.preset, self.games, self.unseen_games)
        return p if self.max_time is None else replace(p, max_time=self.max_time)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.]+", "-", text).strip("-")


def parse_seeds(text: str) -> List[int]:
    """``0-9``, ``0,3,5`` or ``0-3,7`` -> sorted distinct seeds; a ValueError naming the bad part."""
    out = set()
    for part in text.split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m:
            raise ValueError(f"--seeds: {part!r} is not a seed or a range a-b")
        lo, hi = int(m.group(1)), int(m.group(2) if m.group(2) else m.group(1))
        if hi < lo:
            raise ValueError(f"--seeds: range {part!r} runs backwards")
        out.update(range(lo, hi + 1))
    return sorted(out)


def expand(preset: str, seeds: Sequence[int], methods: Sequence[str], opponents: Sequence[str],
           team_sizes: Sequence[int], profiles: Sequence[str], **sizes) -> List[RunSpec]:
    """The grid, condition by condition, seeds innermost."""
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise ValueError(f"--methods: unknown {bad}; known: {','.join(METHODS)}")
    return [RunSpec(preset, s, o, n, p, tuple(methods), **sizes)
            for p in profiles for n in team_sizes for o in opponents for s in seeds]


# ---- one run -------------------------------------------------------------------------------------
def run_one(spec: Dict[str, object], demos_dir: str, folder: str, shards: Optional[Executor] = None) -> Dict[str, object]:
    """One experiment into ``folder`` (cleared first if a previous attempt left it unfinished), its
    rollout shards on ``shards`` (default: local processes); ``done.json`` last. Top-level so pool
    and Ray workers can import it."""
    import torch


    torch.set_num_threads(1)
    s = RunSpec(**dict(spec, methods=tuple(spec["methods"])))
    if os.path.isdir(folder):
        shutil.rmtree(folder)
    os.makedirs(folder)
    t0 = time.perf_counter()
    metrics = run_experiment(s.preset, demos_dir, folder, s.seed, None, s.opponent, s.trainer, s.rollout_workers,
                             False, s.sizes(), methods=s.methods, executor=shards)
    result = {"spec": spec, "demos": demos_dir, "seconds": round(time.perf_counter() - t0, 2), "metrics": metrics}
    _write_json(os.path.join(folder, DONE), result)
    return result


def _write_json(path: str, obj) -> None:
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(obj, f, indent=1, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))
    os.replace(tmp, path)


def finished(folder: str, spec: Dict[str, object], demos_dir: str) -> Optional[Dict[str, object]]:
    """The result of a finished run of exactly this spec on these demonstrations, else None."""
    try:
        with open(os.path.join(folder, DONE)) as f:
            result = json.load(f)
    except (OSError, ValueError):
        return None
    return result if result.get("spec") == spec and result.get("demos") == demos_dir else None


# ---- the sweep -----------------------------------------------------------------------------------
def run_sweep(specs: Sequence[RunSpec], demos: Dict[Tuple[str, int], str], out: str, executor: Executor,
              on_event: Callable[[str, str], None] = lambda name, what: None) -> Dict[str, object]:
    """Run every unfinished spec through ``executor``; then write the summaries. ``demos`` maps
    (profile, team size) to the demonstrations folder of those runs. Returns summary.json's content."""
    runs_dir = os.path.join(out, "runs")
    os.makedirs(runs_dir, exist_ok=True)
    results: Dict[str, Dict[str, object]] = {}
    errors: Dict[str, str] = {}
    todo = []
    for s in specs:
        folder, demos_dir = os.path.join(runs_dir, s.name), demos[(s.profile, s.team_size)]
        prev = finished(folder, s.as_dict(), demos_dir)
        if prev is not None:
            results[s.name] = prev
            on_event(s.name, "skipped (finished before)")
        else:
            todo.append((s, (s.as_dict(), demos_dir, folder, executor.inner(s.rollout_workers))))
    t0 = time.perf_counter()
    for k, res, err in executor.run(run_one, [job for _, job in todo]):
        s = todo[k][0]
        folder = todo[k][1][2]
        if err is None:
            results[s.name] = res
            on_event(s.name, f"done in {res['seconds']:.1f} s")
        else:
            errors[s.name] = err
            os.makedirs(folder, exist_ok=True)
            _write_json(os.path.join(folder, ERROR), {"spec": todo[k][1][0], "error": err})
            on_event(s.name, "FAILED: " + err.splitlines()[0])
    wall = time.perf_counter() - t0
    summary = summarize(specs, results, errors)
    summary.update(executor=executor.describe(), wall_seconds=round(wall, 2), ran=len(todo),
                   skipped=len(specs) - len(todo))
    _write_json(os.path.join(out, "summary.json"), summary)
    with open(os.path.join(out, "summary.md"), "w") as f:
        f.write(summary_markdown(summary))
    kendall_plot(os.path.join(out, "kendall_tau.png"), summary)
    return summary


def interval(values: Iterable[float]) -> Dict[str, object]:
    """Mean, sample standard deviation and the 95 % Student-t interval of the mean (NaNs dropped)."""
    from scipy import stats

    v = np.asarray([x for x in values if x is not None and not math.isnan(x)], dtype=float)
    n = len(v)
    if n == 0:
        return {"n": 0, "mean": None, "std": None, "ci95": [None, None]}
    mean = float(v.mean())
    if n == 1:
        return {"n": 1, "mean": mean, "std": None, "ci95": [None, None]}
    std = float(v.std(ddof=1))
    half = float(stats.t.ppf(0.975, n - 1)) * std / math.sqrt(n)
    return {"n": n, "mean": mean, "std": std, "ci95": [mean - half, mean + half]}


def summarize(specs: Sequence[RunSpec], results: Dict[str, Dict], errors: Dict[str, str]) -> Dict[str, object]:
    """Per condition, method and split, each metric over the condition's finished seeds."""
    conditions: Dict[str, Dict[str, object]] = {}
    for s in specs:
        c = conditions.setdefault(s.condition, {
            "preset": s.preset, "profile": s.profile, "team_size": s.team_size, "opponent": s.opponent,
            "seeds": [], "failed": {}, "metrics": {}})
        if s.name in results:
            c["seeds"].append(s.seed)
        elif s.name in errors:
            c["failed"][str(s.seed)] = errors[s.name].splitlines()[0]
    for name, c in conditions.items():
        runs = [results[f"{name}_s{seed}"]["metrics"] for seed in c["seeds"]]
        methods = [m for m in METHODS + (REFERENCE,) if any(m in r for r in runs)]
        for m in methods:
            per = {}
            for split in SPLITS:
                if any(split in r.get(m, {}) for r in runs):
                    per[split] = {k: interval(r[m][split][k] for r in runs if split in r.get(m, {}))
                                  for k in SPLIT_METRICS}
            per["events"] = {k: interval(r[m][k] for r in runs if k in r.get(m, {})) for k in EVENT_METRICS}
            c["metrics"][m] = per
    return {"conditions": conditions, "runs": len(specs), "finished": len(results), "failed": len(errors),
            "errors": errors}


def _fmt(x: Dict[str, object]) -> str:
    if x["mean"] is None:
        return "-"
    if x["std"] is None:
        return f"{x['mean']:.3f}"
    lo, hi = x["ci95"]
    return f"{x['mean']:.3f} ± {x['std']:.3f} [{lo:.3f}, {hi:.3f}]"


def summary_markdown(summary: Dict[str, object]) -> str:
    """summary.json as tables: mean ± std [95 % interval] over seeds."""
    lines = [f"# Reward sweep: {summary['finished']} of {summary['runs']} runs finished, {summary['failed']} failed",
             "", f"executor: {summary.get('executor')}, wall {summary.get('wall_seconds')} s "
             f"({summary.get('ran')} run, {summary.get('skipped')} skipped as finished)", "",
             "Cells: mean ± standard deviation [95 % Student-t interval of the mean] over seeds.", ""]
    for name, c in summary["conditions"].items():
        lines += [f"## {name}: {c['team_size']}v{c['team_size']} {c['profile']}, opponent {c['opponent']}, "
                  f"seeds {c['seeds']}", ""]
        for seed, err in c["failed"].items():
            lines.append(f"- seed {seed} FAILED: {err}")
        lines += ["", "| method | split | Pearson | Spearman | Kendall τ | pair acc. |", "|---|---|---|---|---|---|"]
        for m, per in c["metrics"].items():
            for split in SPLITS:
                if split in per:
                    v = per[split]
                    lines.append(f"| {m} | {split} | " + " | ".join(_fmt(v[k]) for k in SPLIT_METRICS) + " |")
        lines += ["", "| method | capture-event sign accuracy | corr. with running score difference |", "|---|---|---|"]
        for m, per in c["metrics"].items():
            lines.append(f"| {m} | " + " | ".join(_fmt(per["events"][k]) for k in EVENT_METRICS) + " |")
        lines.append("")
    if summary["errors"]:
        lines += ["## Errors", ""] + [f"- {n}: {e.splitlines()[0]} (runs/{n}/error.json)"
                                      for n, e in summary["errors"].items()]
    return "\n".join(lines) + "\n"


def kendall_plot(path: str, summary: Dict[str, object]) -> None:
    """Kendall τ per method (x) and split (markers), error bars the 95 % interval; a panel a condition."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conds = list(summary["conditions"].items())
    fig, axes = plt.subplots(1, max(1, len(conds)), figsize=(max(5.0, 4.5 * len(conds)), 3.6), squeeze=False)
    for ax, (name, c) in zip(axes[0], conds):
        methods = list(c["metrics"])
        for j, split in enumerate(SPLITS):
            xs, ys, err = [], [], [[], []]
            for i, m in enumerate(methods):
                v = c["metrics"][m].get(split, {}).get("kendall")
                if not v or v["mean"] is None:
                    continue
                xs.append(i + (j - 1) * 0.2)
                ys.append(v["mean"])
                lo, hi = v["ci95"]
                err[0].append(0.0 if lo is None else v["mean"] - lo)
                err[1].append(0.0 if hi is None else hi - v["mean"])
            if xs:
                ax.errorbar(xs, ys, yerr=err, fmt="o", capsize=3, label=split)
        ax.set_xticks(range(len(methods)))
        ax.set_xticklabels(methods, rotation=30, ha="right", fontsize=8)
        ax.set_ylabel("Kendall τ (95 % interval)")
        ax.set_title(f"{name} (n={len(c['seeds'])})", fontsize=8)
        ax.axhline(0.0, color="grey", lw=0.5)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---- demonstrations per (profile, team size) -----------------------------------------------------
def demos_folder(out: str, spec: RunSpec) -> str:
    """Where a sweep generates the demonstrations of a run's profile and team size."""
    return os.path.join(out, "demos", f"{spec.profile}_{spec.team_size}v{spec.team_size}")


def prepare_demos(out: str, specs: Sequence[RunSpec], given: Optional[str], n_games: int,
                  max_time: Optional[float]) -> Dict[Tuple[str, int], str]:
    """The demonstrations folder of each (profile, team size) of the grid: ``given`` if it matches
    them all (a ValueError naming the mismatch otherwise), else the scripted demonstrator's games
    against heuristic:easy (seed 0) in OUT/demos/<profile>_<N>vN/, generated once and reused."""
    from splash.reward.experiment import check_demos, load_dir

    first = {(s.profile, s.team_size): s for s in reversed(specs)}    # one spec per (profile, team size)
    keys = sorted(first)
    if given:
        demos = load_dir(given)
        check_demos(demos, given)
        c = demos[0].config()
        for p, n in keys:
            if (p, n) != (c.profile, c.team_size):
                raise ValueError(f"{given}: demonstrations are {c.profile} {c.team_size}v{c.team_size}, the grid "
                                 f"asks for {p} {n}v{n} (leave out --demos to have them generated)")
        return {k: given for k in keys}
    from splash.demos.generate import DEMO_MAX_TIME, demo_config, generate_demos
    from splash.trajectory import save_trajectories

    out_map = {}
    for p, n in keys:
        folder = demos_folder(out, first[(p, n)])
        path = os.path.join(folder, "demos.npz")
        if not os.path.exists(path):           # save_trajectories replaces a file only when complete
            cfg = replace(demo_config(p, max_time or DEMO_MAX_TIME), team_size=n)
            save_trajectories(path, generate_demos(n_games, "heuristic:easy", 0, cfg))
        out_map[(p, n)] = folder
    return out_map
