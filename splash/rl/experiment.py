"""`splash rl experiment`: does the learned reward make a better policy than its demonstrator?

From one set of demonstrations and one options-BC: the SPLASH and D-REX rewards (the reward
experiment, or a finished one's models), then RL initialised from options-BC on the SPLASH reward, on
the D-REX reward and on the true score, the same agent-steps each, side by side on the Executor;
then each policy and options-BC played 100 games a cell against easy, medium and hard (seeded varied
starts, 720 s, max 2 captures), the cells on the Executor too. A fifth row, options-BC held as the RL
policies hold their choice (the same file with ``meta.decision_steps``), tells what the hold alone does
(BENCHMARKS.md, RL: holding an option 1 s is itself worth ~13 wins of 100 vs hard), so the RL rows'
difference from it is what learning did. Every stage resumes: finished RL runs
and evaluation cells are kept, an interrupted RL run continues from its checkpoint.
"""
import dataclasses
import json
import os
import time
from typing import Dict, List, Optional, Tuple

from splash.executors import Executor, PoolExecutor, checked

RUNS = ("splash", "drex", "score")
EVAL_OPPONENTS = ("heuristic:easy", "heuristic:medium", "heuristic:hard")


@dataclasses.dataclass(frozen=True)
class RLPreset:
    """Sizes of one experiment: the RL budget and settings, the evaluation, the rewards' experiment."""

    steps: int                      # agent-steps per RL run
    n_games: int
    n_steps: int
    batch_size: int
    eval_every: int                 # updates between curve points
    curve_games: int                # games of each curve point (vs heuristic:hard)
    eval_games: int                 # games of each final evaluation cell
    max_time: float                 # the RL games' and the evaluation's length
    reward_preset: str              # `splash reward experiment --preset`
    reward_games: Optional[int] = None
    reward_unseen: Optional[int] = None
    reward_max_time: Optional[float] = None
    bc_epochs: int = 10
    decision_steps: int = 10        # engine steps an option is held (1 s); see `with_hold`
    # red while learning: the games dealt evenly among these team specs (hard twice: the hardest
    # opponent gets half the games, easy and medium a quarter each)
    opponents: Tuple[str, ...] = ("heuristic:easy", "heuristic:medium", "heuristic:hard", "heuristic:hard")


PRESETS = {
    # one run: 18.5 min of wall time alone on this 2-core machine, 29 min beside the other two (BENCHMARKS.md)
    "paper": RLPreset(steps=20_000_000, n_games=128, n_steps=32, batch_size=2048, eval_every=80, curve_games=100,
                      eval_games=100, max_time=720.0, reward_preset="small", reward_games=20, reward_unseen=6),
    "small": RLPreset(steps=1_000_000, n_games=64, n_steps=16, batch_size=1024, eval_every=25, curve_games=10,
                      eval_games=100, max_time=720.0, reward_preset="small"),
    # CI only: seconds per stage, numbers without meaning
    "tiny": RLPreset(steps=6_000, n_games=4, n_steps=8, batch_size=32, eval_every=2, curve_games=1, eval_games=2,
                     max_time=30.0, reward_preset="small", reward_games=3, reward_unseen=2, reward_max_time=30.0,
                     bc_epochs=1),
}


def with_hold(p: RLPreset, decision_steps: int) -> RLPreset:
    """The preset with another hold: each rollout keeps its game time a slot (n_steps x hold, at least 8
    decisions), an update its four minibatches, the curve its agent-steps between points."""
    if decision_steps == p.decision_steps:
        return p
    n_steps = max(8, round(p.n_steps * p.decision_steps / decision_steps))
    growth = n_steps * decision_steps / (p.n_steps * p.decision_steps)       # agent-steps an update, x
    return dataclasses.replace(p, decision_steps=decision_steps, n_steps=n_steps,
                               batch_size=max(1, p.batch_size * n_steps // p.n_steps),
                               eval_every=max(1, round(p.eval_every / growth)))


def rl_settings(p: RLPreset, profile: str, team_size: int, roles: str = "shared"):
    """The `RLSettings` of a preset (the rest at their defaults; the discount 0.99 a second)."""
    from splash.ctf.config import CTFConfig
    from splash.rl.train import RLSettings, horizon_gamma

    step_dt = CTFConfig(profile=profile, team_size=team_size).step_dt
    return RLSettings(n_games=p.n_games, n_steps=p.n_steps, batch_size=p.batch_size, eval_every=p.eval_every,
                      eval_games=p.curve_games, max_time=p.max_time, profile=profile, team_size=team_size,
                      roles=roles, decision_steps=p.decision_steps, gamma=horizon_gamma(p.decision_steps, step_dt))


def _rl_job(name: str, reward: str, out: str, settings, init: str, steps: int, seed: int,
            opponents: Tuple[str, ...]) -> Dict[str, object]:
    """One RL run in a worker (torch single-threaded there too), resuming from its checkpoint."""
    from splash.rl.train import train_rl

    summary = train_rl(reward, out, settings=settings, init=init, steps=steps, seed=seed, opponents=opponents,
                       progress=False, label=name)
    summary = dict(summary, init=init)
    with open(os.path.join(os.path.dirname(out), "done.json"), "w") as fh:
        json.dump(summary, fh, indent=1)
    return summary


def _eval_job(policy: str, opponent: str, games: int, seed: int, profile: str, max_time: float) -> Dict[str, object]:
    from splash.bc.evaluate import evaluate_bc

    return evaluate_bc(policy, games=games, opponent=opponent, seed=seed, profile=profile, max_time=max_time).summary()


def _read(path: str) -> Optional[dict]:
    try:
        with open(path) as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


def _write(path: str, data) -> None:
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w") as fh:
        json.dump(data, fh, indent=1)
    os.replace(tmp, path)


class Experiment:
    """The stages over one output folder; ``run()`` returns results.json's content."""

    def __init__(self, preset: str, demos: str, out: str, seed: int = 0, rewards: Optional[str] = None,
                 bc: Optional[str] = None, executor: Optional[Executor] = None, workers: int = 3,
                 progress: bool = True, say=print, roles: str = "shared", init: str = "bc",
                 decision_steps: Optional[int] = None, steps: Optional[int] = None):
        if init not in ("bc", "scratch"):
            raise ValueError(f"init {init!r}: expected bc (the experiment's options-BC) or scratch")
        if preset not in PRESETS:
            raise ValueError(f"preset {preset!r} is not one of {sorted(PRESETS)}")
        p = PRESETS[preset]
        p = with_hold(p, decision_steps) if decision_steps else p
        if steps is not None:
            if steps <= 0:
                raise ValueError(f"steps: {steps} must be > 0 agent-steps")
            p = dataclasses.replace(p, steps=int(steps))     # a finished run goes on from its checkpoint
        self.name, self.p, self.demos, self.out, self.seed = preset, p, demos, out, seed
        self.rewards_dir, self.bc_file, self.roles, self.init = rewards, bc, roles, init
        self.executor = executor or PoolExecutor(workers)
        self.workers, self.progress, self.say = workers, progress, say
        self.timings: Dict[str, float] = {}

    def run(self) -> Dict[str, object]:
        from splash.reward.experiment import check_demos, load_dir

        os.makedirs(self.out, exist_ok=True)
        t0 = time.perf_counter()
        demos = load_dir(self.demos)
        check_demos(demos, self.demos)
        cfg = demos[0].config()
        self.profile, self.team_size = cfg.profile, cfg.team_size
        bc = self._bc(demos)
        rewards = self._rewards(bc)
        runs = self._rl(bc, rewards)
        cells = self._evaluate(bc, runs)
        self.timings["total"] = round(time.perf_counter() - t0, 1)
        return self._report(bc, rewards, runs, cells)

    # ---- stages --------------------------------------------------------------------------------
    def _timed(self, name: str, t: float) -> None:
        self.timings[name] = round(time.perf_counter() - t, 1)

    def _bc(self, demos) -> str:
        if self.bc_file:
            return self.bc_file
        from splash.bc.train import BCSettings, train_from_trajectories

        path = os.path.join(self.out, "options_bc.npz")
        if not os.path.exists(path):
            t = time.perf_counter()
            self.say(f"options-BC on {len(demos)} demonstrations -> {path}")
            train_from_trajectories(demos, "options", self.seed, path, settings=BCSettings(epochs=self.p.bc_epochs),
                                    progress=self.progress)
            self._timed("options_bc", t)
        return path

    def _rewards(self, bc: str) -> Dict[str, str]:
        folder = os.path.join(self.rewards_dir or os.path.join(self.out, "reward"), "models")
        files = {m: os.path.join(folder, f"{m}.npz") for m in ("splash", "drex")}
        if self.rewards_dir:
            missing = [f for f in files.values() if not os.path.exists(f)]
            if missing:
                raise ValueError(f"--rewards {self.rewards_dir}: no {', '.join(missing)}")
            return files
        if not all(os.path.exists(f) for f in files.values()):
            from splash.reward.experiment import run_experiment
            from splash.reward.experiment import PRESETS as REWARD_PRESETS

            p = self.p
            sizes = dataclasses.replace(REWARD_PRESETS[p.reward_preset],
                                        **{k: v for k, v in (("games", p.reward_games), ("unseen_games", p.reward_unseen),
                                                             ("max_time", p.reward_max_time)) if v is not None})
            t = time.perf_counter()
            self.say(f"SPLASH and D-REX rewards (reward experiment, preset {p.reward_preset}) -> {folder}")
            run_experiment(p.reward_preset, self.demos, os.path.dirname(folder), self.seed, f"bc:{bc}", None, "fast",
                           min(self.workers, 2), self.progress, sizes=sizes, methods=["splash", "drex"])
            self._timed("rewards", t)
        return files

    def _rl(self, bc: str, rewards: Dict[str, str]) -> Dict[str, dict]:
        s = rl_settings(self.p, self.profile, self.team_size, self.roles)
        specs = {"splash": rewards["splash"], "drex": rewards["drex"], "score": "score"}
        done: Dict[str, dict] = {}
        jobs, names = [], []
        for name in RUNS:
            folder = os.path.join(self.out, "rl", name)
            os.makedirs(folder, exist_ok=True)
            init = f"bc:{bc}" if self.init == "bc" else "none"
            finished = _read(os.path.join(folder, "done.json"))
            if finished:      # a run finished before roles, init and the hold were kept: session 7's
                finished = dict({"roles": "shared", "init": f"bc:{bc}", "policy": finished.get("out"),
                                 "decision_steps": 10}, **finished)
            asked = (self.roles, init, self.p.decision_steps)
            if finished and (finished["roles"], finished["init"], finished["decision_steps"]) != asked:
                raise ValueError(f"{folder} holds an RL run with roles {finished['roles']}, init "
                                 f"{finished['init']}, decision steps {finished['decision_steps']}; this experiment "
                                 f"asks roles {self.roles}, init {init}, decision steps {self.p.decision_steps}: "
                                 "give a fresh --out")
            if (finished and finished.get("agent_steps", 0) >= self.p.steps
                    and all(os.path.exists(f) for f in finished["policy"].split(","))):
                done[name] = finished
                continue
            jobs.append((name, specs[name], os.path.join(folder, "policy.npz"), s, init, self.p.steps, self.seed,
                         self.p.opponents))
            names.append(name)
        if jobs:
            t = time.perf_counter()
            self.say(f"RL on {', '.join(names)}: {self.p.steps:,} agent-steps each, side by side on "
                     f"{self.executor.describe()}")
            for k, summary in checked(self.executor, _rl_job, jobs, [f"RL run {n}" for n in names]):
                done[names[k]] = summary
                self.say(f"  {names[k]} done: {summary['final_eval']} ({summary['wall_seconds']:.0f} s)")
            self._timed("rl", t)
        return {n: done[n] for n in RUNS}

    def _held_bc(self, bc: str) -> str:
        """options-BC holding its choice for the RL policies' decision interval (the control)."""
        path = os.path.join(self.out, "options_bc_held.npz")
        held_copy(bc, path, self.p.decision_steps)
        return path

    def _evaluate(self, bc: str, runs: Dict[str, dict]) -> Dict[Tuple[str, str], dict]:
        policies = dict([("options_bc", bc), ("options_bc_held", self._held_bc(bc))] +
                        [(f"rl_{n}", runs[n]["policy"]) for n in RUNS])
        folder = os.path.join(self.out, "eval")
        os.makedirs(folder, exist_ok=True)
        cells: Dict[Tuple[str, str], dict] = {}
        jobs, keys = [], []
        for name, path in policies.items():
            sha = _sha256(path)
            for opp in EVAL_OPPONENTS:
                cell = _read(os.path.join(folder, f"{name}_vs_{opp.replace(':', '_')}.json"))
                if cell and cell.get("games") == self.p.eval_games and cell.get("sha256") == sha:
                    cells[(name, opp)] = cell
                    continue
                jobs.append((path, opp, self.p.eval_games, self.seed, self.profile, self.p.max_time))
                keys.append((name, opp))
        if jobs:
            t = time.perf_counter()
            self.say(f"evaluation: {len(jobs)} cells of {self.p.eval_games} games on {self.executor.describe()}")
            for k, summary in checked(self.executor, _eval_job, jobs, [f"{n} vs {o}" for n, o in keys]):
                name, opp = keys[k]
                cells[(name, opp)] = summary
                _write(os.path.join(folder, f"{name}_vs_{opp.replace(':', '_')}.json"), summary)
            self._timed("evaluate", t)
        return cells

    # ---- outputs -------------------------------------------------------------------------------
    def _report(self, bc: str, rewards: Dict[str, str], runs: Dict[str, dict],
                cells: Dict[Tuple[str, str], dict]) -> Dict[str, object]:
        from splash.rl.train import curve_plot

        curves = {n: _curve_rows(runs[n]["curve"]) for n in RUNS}
        curve_plot(os.path.join(self.out, "curves.png"), {f"RL on {n}": rows for n, rows in curves.items()})
        table = {f"{n}|{o}": {k: c[k] for k in ("games", "wins", "losses", "draws", "mean_score")}
                 for (n, o), c in cells.items()}
        results = {"preset": self.name, "settings": dataclasses.asdict(self.p), "roles": self.roles, "init": self.init,
                   "seed": self.seed,
                   "demos": os.path.abspath(self.demos), "options_bc": os.path.abspath(bc),
                   "rewards": {k: os.path.abspath(v) for k, v in rewards.items()},
                   "runs": {n: {k: r[k] for k in ("policy", "sha256", "agent_steps", "updates", "wall_seconds",
                                                  "final_eval", "curve")} for n, r in runs.items()},
                   "cells": table, "timings": self.timings}
        _write(os.path.join(self.out, "results.json"), results)
        with open(os.path.join(self.out, "results.md"), "w") as fh:
            fh.write(results_markdown(results))
        return results


def held_copy(src: str, out: str, decision_steps: int) -> str:
    """``src`` (an options policy file) as a new file whose choice is held ``decision_steps`` calls."""
    from splash.runtime import load_model, save_model

    m = load_model(src, kind="options_policy")
    meta = dict(m.meta, decision_steps=int(decision_steps),
                held_from={"file": os.path.basename(src), "sha256": m.sha256})
    return save_model(out, m.kind, m.layers, m.activations, m.obs_layout, meta)


def _sha256(policy: str) -> str:
    """The policy's file hashes as its evaluation cell records them (comma-joined for a file per agent):
    a cell of an older file (a run trained on) is played again."""
    from splash.runtime import load_model

    return ",".join(load_model(f).sha256 for f in policy.split(","))


def _curve_rows(path: str) -> List[dict]:
    import csv

    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    out = []
    for r in rows:
        out.append({k: (float(v) if v not in ("", None) else None) for k, v in r.items()})
    return out


def results_markdown(results: Dict[str, object]) -> str:
    """results.md: W / L / D and mean score per policy and opponent, and the runs' cost."""
    names = ["options_bc", "options_bc_held"] + [f"rl_{n}" for n in RUNS]
    lines = [f"# RL experiment, preset {results['preset']}, seed {results['seed']}, roles {results['roles']}, "
             f"RL from {'options-BC' if results['init'] == 'bc' else 'scratch'}, an option held "
             f"{results['settings'].get('decision_steps', 10)} engine steps (options_bc_held too)", "",
             f"{results['settings']['eval_games']} games a cell, seeded varied starts, "
             f"{results['settings']['max_time']:g} s, max 2 captures; W / L / D, mean score (blue − red captures).", "",
             "| policy | " + " | ".join(EVAL_OPPONENTS) + " |", "|---|" + "---|" * len(EVAL_OPPONENTS)]
    for n in names:
        row = []
        for o in EVAL_OPPONENTS:
            c = results["cells"].get(f"{n}|{o}")
            row.append(f"{c['wins']} / {c['losses']} / {c['draws']}, {c['mean_score']:.2f}" if c else "–")
        lines.append(f"| {n} | " + " | ".join(row) + " |")
    lines += ["", "| run | agent-steps | updates | wall s | last curve point vs hard (wins / games, mean score) |",
              "|---|---|---|---|---|"]
    for n, r in results["runs"].items():
        e = r["final_eval"]
        lines.append(f"| RL on {n} | {r['agent_steps']:,} | {r['updates']} | {r['wall_seconds']:.0f} | "
                     f"{e['eval_wins']} / {e['eval_games']}, {e['eval_mean_score']:.2f} |")
    return "\n".join(lines) + "\n"
