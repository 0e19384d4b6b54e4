"""``splash reward``: the paper's experiment in one command, and each of its stages on its own."""
import json
import os
import sys
from typing import Dict, List, Sequence

import click
import numpy as np

from splash.ctf.config import PROFILES, CTFConfig
from splash.executors import make_executor

CONTEXT = {"help_option_names": ["-h", "--help"]}
RAY_HELP = ("Run the rollout shards as Ray tasks: 'auto' joins the running cluster, 'local' starts one here, "
            "else a cluster address (needs the 'ray' extra). Same results as the local processes.")


def _fail(exc: Exception) -> None:
    raise click.ClickException(str(exc)) from None


@click.group(context_settings=CONTEXT)
def reward() -> None:
    """Learn rewards from options-level demonstrations: SPLASH (and D-REX for comparison).

    The pipeline (splash.md §5-§10): noise-injected rollouts of an options-level policy -> preference
    pairs (80/20 split, cross product between bins, score/success pruning) -> a reward net trained
    with the SPLASH loss -> evaluation and figures. 'experiment' runs it all; 'rollouts', 'pairs',
    'train', 'evaluate' and 'score' are its stages, so you can stop anywhere or bring your own data.
    """


# ---- experiment ---------------------------------------------------------------------------------
@reward.command(short_help="Run the whole experiment: rollouts, pairs, SPLASH + ablations, D-REX, evaluation.")
@click.option("--preset", type=click.Choice(["paper", "small"]), default="small", show_default=True,
              help="paper: 4 noise bins + no-op x 100 rollouts, unseen 0/0.1/0.25, 750 s; small: a few-minute version.")
@click.option("--demos", type=click.Path(exists=True), help="Folder (or file) of demonstration trajectories.")
@click.option("--out", type=click.Path(file_okay=False), help="Output folder.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--policy", metavar="SPEC[,SPEC]", help="Options-level policy to roll out, for the team or one per "
              "blue agent (default: options-BC trained on the demonstrations, written to OUT/options_bc.npz).")
@click.option("--red", metavar="SPEC[,SPEC]", help="Red team (default: the demonstrations' red, else heuristic:easy).")
@click.option("--games", type=click.IntRange(min=2), help="Rollouts per training bin (overrides the preset: a measured fraction).")
@click.option("--unseen-games", type=click.IntRange(min=1), help="Rollouts per unseen bin (overrides the preset).")
@click.option("--trainer", type=click.Choice(["fast", "paper"]), default="fast", show_default=True)
@click.option("--workers", type=click.IntRange(min=1), default=2, show_default=True,
              help="Rollout shards (processes or Ray tasks; the bins' seeds depend on how they are dealt), and "
                   "processes training the methods side by side.")
@click.option("--ray", "ray_address", metavar="auto|local|ADDRESS", help=RAY_HELP)
@click.option("--threads", type=click.IntRange(min=1), default=1, show_default=True, help="Torch threads for training.")
@click.option("--dry-run", is_flag=True, help="Print the plan (bins, rollouts, split, pairs, estimated time) only.")
@click.option("--json", "as_json", is_flag=True, help="Print the result (or plan) as JSON.")
@click.option("--progress/--no-progress", default=True, show_default=True)
def experiment(preset, demos, out, seed, policy, red, games, unseen_games, trainer, workers, ray_address, threads,
               dry_run, as_json, progress) -> None:
    """Writes OUT/metrics.json, OUT/metrics.md, OUT/pairs.json, OUT/timings.json, the figures, the
    rollouts (OUT/rollouts) and one runtime reward file per method (OUT/models/<method>.npz)."""
    from splash.reward import experiment as ex

    sizes = ex.preset_with(preset, games, unseen_games)
    if dry_run:
        p = ex.plan(preset, seed, sizes)
        click.echo(ex.dump_json(p) if as_json else "\n".join(f"{k}: {v}" for k, v in p.items()))
        return
    if not demos or not out:
        raise click.UsageError("--demos and --out are needed (or --dry-run)")
    _threads(threads)
    try:
        metrics = ex.run_experiment(preset, demos, out, seed, policy, red, trainer, workers, progress, sizes,
                                 executor=make_executor(ray_address, workers))
    except (ValueError, RuntimeError, OSError) as exc:
        _fail(exc)
    if as_json:
        click.echo(ex.dump_json(metrics))
    else:
        with open(os.path.join(out, "metrics.md")) as f:
            click.echo(f.read())


def _threads(n: int) -> None:
    import torch

    torch.set_num_threads(n)


# ---- stages ---------------------------------------------------------------------------------------
@reward.command(short_help="Noise-injected rollouts of an options-level policy, one file per bin.")
@click.option("--policy", metavar="SPEC[,SPEC]", required=True,
              help="Options-level policy: bc:<options-BC or RL file>, demonstrator, option:<name>; one for the "
              "team or one per blue agent (a per-agent RL team: bc:policy.agent0.npz,bc:policy.agent1.npz).")
@click.option("--red", metavar="SPEC[,SPEC]", default="heuristic:easy", show_default=True, help="Red team.")
@click.option("--out", type=click.Path(file_okay=False), required=True, help="Rollouts folder to write.")
@click.option("--preset", type=click.Choice(["paper", "small"]), default="paper", show_default=True,
              help="Bins, rollouts per bin, max time and score.")
@click.option("--games", type=click.IntRange(min=1), help="Rollouts per bin (overrides the preset).")
@click.option("--max-time", type=click.FloatRange(min=0, min_open=True), help="Game length s (overrides the preset).")
@click.option("--profile", type=click.Choice(PROFILES), default=PROFILES[0], show_default=True)
@click.option("--team-size", type=click.IntRange(1, 3), default=2, show_default=True)
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--workers", type=click.IntRange(min=1), default=2, show_default=True,
              help="Rollout shards (processes or Ray tasks; the bins' seeds depend on how they are dealt).")
@click.option("--ray", "ray_address", metavar="auto|local|ADDRESS", help=RAY_HELP)
@click.option("--json", "as_json", is_flag=True)
@click.option("--progress/--no-progress", default=True, show_default=True)
def rollouts(policy, red, out, preset, games, max_time, profile, team_size, seed, workers, ray_address, as_json,
             progress) -> None:
    """Writes OUT/<bin>.npz (every 40 steps), OUT/<bin>.fine.npz (training bins, every 4 steps) and
    OUT/rollouts.json. Training bins keep only rollouts with eta <= 2, topped up to the asked number."""
    from dataclasses import replace

    from splash.ctf.match import side_specs
    from splash.reward import experiment as ex

    p = ex.PRESETS[preset]
    if games:
        p = replace(p, games=games, unseen_games=games)
    if max_time:
        p = replace(p, max_time=max_time)
    try:
        cfg = CTFConfig(profile=profile, team_size=team_size, max_time=p.max_time, max_score=p.max_score)
        summaries = ex.rollout_stage(cfg, policy, side_specs(red, team_size, "red"), p, seed, out, workers, progress,
                                     make_executor(ray_address, workers))
    except (ValueError, RuntimeError, OSError) as exc:
        _fail(exc)
    if as_json:
        click.echo(ex.dump_json(summaries))
        return
    click.echo(f"{'bin':>6} {'role':>6} {'kept':>5} {'played':>6} {'discarded':>9} {'mean eta':>8} {'W/L':>7}")
    for s in summaries:
        click.echo(f"{s['name']:>6} {s['role']:>6} {s['games']:>5} {s['played']:>6} {s['discarded_eta']:>9} "
                   f"{s['mean_eta']:>8.2f} {s['wins']:>3}/{s['losses']:<3}")


def _train_bank(rollout_dir: str):
    from splash.reward import experiment as ex

    trajs, roles = ex.load_rollouts(rollout_dir)
    return trajs, roles, ex.role_bank(trajs, roles, "train")


@reward.command(short_help="Split and build the preference pairs of a rollouts folder; counts per pruning rule.")
@click.argument("rollouts_dir", metavar="ROLLOUTS", type=click.Path(exists=True, file_okay=False))
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of the split.")
@click.option("--train-frac", type=click.FloatRange(0, 1, min_open=True), default=0.8, show_default=True)
@click.option("--out", type=click.Path(dir_okay=False), help="Pairs file (default ROLLOUTS/pairs.npz).")
@click.option("--json", "as_json", is_flag=True)
def pairs(rollouts_dir, seed, train_frac, out, as_json) -> None:
    """Writes the pairs file (split + pruned and unpruned pairs) and prints the counts before and
    after each pruning rule (psi: success, eta: score)."""
    from dataclasses import replace

    from splash.reward import experiment as ex

    try:
        _, _, bank = _train_bank(rollouts_dir)
        train, pruned, full, counts = ex.pair_stage(bank, replace(ex.Preset(), train_frac=train_frac), seed)
        out = out or os.path.join(rollouts_dir, "pairs.npz")
        ex.save_pairs(out, bank, train, pruned, full, counts)
    except (ValueError, OSError) as exc:
        _fail(exc)
    if counts["empty_bins_after_pruning"]:
        click.echo(f"warning: bins {counts['empty_bins_after_pruning']} have no pair left after pruning", err=True)
    if not len(pruned):
        _fail(ValueError(f"{rollouts_dir}: no training pair is left after pruning"))
    click.echo(ex.dump_json(counts) if as_json else "\n".join(f"{k}: {v}" for k, v in counts.items()))


@reward.command(short_help="Train a SPLASH (or D-REX) reward on a rollouts folder; write a runtime reward file.")
@click.argument("rollouts_dir", metavar="ROLLOUTS", type=click.Path(exists=True, file_okay=False))
@click.option("--pairs", "pairs_file", type=click.Path(exists=True, dir_okay=False),
              help="Pairs file (default ROLLOUTS/pairs.npz; made with 'splash reward pairs').")
@click.option("--method", type=click.Choice(["splash", "drex"]), default="splash", show_default=True)
@click.option("--no-pruning", is_flag=True, help="Ablation: train on the unpruned pairs.")
@click.option("--no-if", is_flag=True, help="Ablation: no initial-final term.")
@click.option("--no-dr", is_flag=True, help="Ablation: no first/second difference regularization.")
@click.option("--if-form", type=click.Choice(["bounded", "literal"]), default="bounded", show_default=True,
              help="literal: the paper's eq. 7 as printed (unbounded below for lost games).")
@click.option("--trainer", type=click.Choice(["fast", "paper"]), default="fast", show_default=True,
              help="paper: 32 pairs a step, Adam 1e-5; fast: every valid pair among a step's units.")
@click.option("--epochs", type=click.FloatRange(min=0, min_open=True), default=10.0, show_default=True)
@click.option("--lr", type=click.FloatRange(min=0, min_open=True), help="Learning rate (default per trainer).")
@click.option("--max-steps", type=click.IntRange(min=1), help="Stop after this many steps (timing a fraction).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--threads", type=click.IntRange(min=1), default=1, show_default=True, help="Torch threads.")
@click.option("--out", type=click.Path(dir_okay=False), required=True, help="Runtime reward file to write.")
@click.option("--json", "as_json", is_flag=True)
@click.option("--progress/--no-progress", default=True, show_default=True)
def train(rollouts_dir, pairs_file, method, no_pruning, no_if, no_dr, if_form, trainer, epochs, lr, max_steps,
          seed, threads, out, as_json, progress) -> None:
    """D-REX uses as many snippet pairs as there are training pairs before pruning (splash.md §8)."""
    from splash.reward import experiment as ex
    from splash.reward.drex import snippet_pairs, train_drex
    from splash.reward.loss import LossConfig
    from splash.reward.net import export_reward
    from splash.reward.train import TrainConfig, train_splash

    if method == "drex" and (no_pruning or no_if or no_dr or if_form != "bounded"):
        raise click.UsageError("the ablation switches are SPLASH's; D-REX has no pruning, IF or dR to switch off")
    _threads(threads)
    try:
        trajs, roles, bank = _train_bank(rollouts_dir)
        train_mask, pruned, full = ex.load_pairs(pairs_file or os.path.join(rollouts_dir, "pairs.npz"), bank)
        tcfg = TrainConfig(trainer=trainer, epochs=epochs, lr=lr, seed=seed, max_steps=max_steps)
        if method == "drex":
            fine = ex.fine_bank(rollouts_dir, trajs, roles)
            snips = snippet_pairs(fine, train_mask, len(full), np.random.default_rng(seed + 1))
            net, hist = train_drex(fine, snips, tcfg, progress)
        else:
            lcfg = LossConfig(initial_final=not no_if, dr=not no_dr, if_form=if_form)
            net, hist = train_splash(bank, full if no_pruning else pruned, lcfg, tcfg, progress)
        cfg = next(iter(trajs.values()))[0].config()
        hist["sha256"] = export_reward(net, out, cfg, {"method": method, "seed": seed, "trainer": hist["trainer"],
                                                       "loss": hist["loss_config"], "pairs": hist["pairs"]})
    except (ValueError, RuntimeError, OSError) as exc:
        _fail(exc)
    hist["file"] = out
    if as_json:
        click.echo(ex.dump_json({k: v for k, v in hist.items() if k != "loss"}))
    else:
        click.echo(f"{method}: {hist['steps']} steps, {hist['pair_visits']} pair visits, "
                   f"{hist['seconds']:.1f} s -> {out} (sha256 {hist['sha256'][:12]})")


def _model_args(items: Sequence[str]) -> Dict[str, str]:
    out = {}
    for item in items:
        name, sep, path = item.partition("=")
        if not sep:
            name, path = os.path.splitext(os.path.basename(item))[0], item
        if not os.path.isfile(path):
            raise click.BadParameter(f"{path}: no such file", param_hint="--model")
        out[name] = path
    return out


@reward.command(short_help="Evaluate runtime reward files (splash.md §9): correlations, accuracies, figures.")
@click.option("--rollouts", "rollouts_dir", type=click.Path(exists=True, file_okay=False), required=True)
@click.option("--pairs", "pairs_file", type=click.Path(exists=True, dir_okay=False),
              help="Pairs file whose split is used (default ROLLOUTS/pairs.npz).")
@click.option("--demos", type=click.Path(exists=True), help="Demonstrations (folder or file).")
@click.option("--model", "models", multiple=True, required=True, metavar="[NAME=]FILE",
              help="A runtime reward file; repeat for several.")
@click.option("--out", type=click.Path(file_okay=False), required=True, help="Folder for metrics and figures.")
@click.option("--json", "as_json", is_flag=True)
def evaluate(rollouts_dir, pairs_file, demos, models, out, as_json) -> None:
    """Writes OUT/metrics.json, OUT/metrics.md and the Fig. 3 / Fig. 4 plots."""
    from splash.reward import experiment as ex

    named = _model_args(models)
    try:
        trajs, roles, bank = _train_bank(rollouts_dir)
        train_mask, _, _ = ex.load_pairs(pairs_file or os.path.join(rollouts_dir, "pairs.npz"), bank)
        banks = {"validation": bank.subset(np.flatnonzero(~train_mask))}
        if "unseen" in roles.values():
            banks["unseen"] = ex.role_bank(trajs, roles, "unseen")
        if demos:
            d = ex.load_dir(demos)
            ex.check_demos(d, demos)
            banks["demos"] = ex.demo_bank(d, next(iter(trajs.values()))[0].config())
        metrics = ex.evaluate_models(named, banks, bank.subset(np.flatnonzero(train_mask)), out)
    except (ValueError, OSError) as exc:
        _fail(exc)
    md = ex.metrics_markdown(metrics, f"# reward evaluation of {rollouts_dir}")
    with open(os.path.join(out, "metrics.json"), "w") as f:
        f.write(ex.dump_json(metrics))
    with open(os.path.join(out, "metrics.md"), "w") as f:
        f.write(md)
    click.echo(ex.dump_json(metrics) if as_json else md)


@reward.command(short_help="Score trajectories with a runtime reward file: returns and reward over time.")
@click.argument("model", type=click.Path(exists=True, dir_okay=False))
@click.argument("trajectories", nargs=-1, required=True, type=click.Path(exists=True, dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Per trajectory: return, eta, psi and the team reward over time.")
def score(model, trajectories, as_json) -> None:
    """Numpy only, as on a boat: the team reward is the mean of its agents' rewards at each row."""
    from splash.runtime import load_model
    from splash.trajectory import load_trajectories

    try:
        m = load_model(model, kind="reward")
    except ValueError as exc:
        _fail(exc)
    rows = []
    for path in trajectories:
        try:
            trajs = load_trajectories(path)
        except ValueError as exc:
            _fail(exc)
        for k, tr in enumerate(trajs):
            T, A, D = tr.obs.shape
            if D != len(m.obs_layout.get("names", [None] * D)):
                _fail(ValueError(f"{path}: trajectory {k} has {D} observation entries, {model} expects "
                                 f"{len(m.obs_layout['names'])}"))
            r = np.asarray(m.forward(tr.obs.reshape(T * A, D)), dtype=float).reshape(T, A)
            team = r.mean(axis=1)
            rows.append({"file": path, "index": k, "states": T, "return": float(team.mean()),
                         "eta": tr.meta.get("eta"), "psi": tr.meta.get("psi"), "time": tr.time.tolist(),
                         "reward": team.tolist()})
    if as_json:
        click.echo(json.dumps(rows, indent=1))      # plain values: no torch-side helper on this numpy path
        return
    click.echo(f"{'file':<40} {'#':>3} {'states':>6} {'return':>9} {'eta':>4} {'psi':>4}")
    for r in rows:
        click.echo(f"{r['file'][-40:]:<40} {r['index']:>3} {r['states']:>6} {r['return']:>9.4f} "
                   f"{str(r['eta']):>4} {str(r['psi']):>4}")


# ---- sweep ----------------------------------------------------------------------------------------
def _csv(text: str) -> List[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


@reward.command(short_help="The experiment over a grid of seeds/methods/opponents/team sizes/profiles, "
                           "on a process pool or Ray; summary with 95 % intervals.")
@click.option("--preset", type=click.Choice(["paper", "small"]), default="small", show_default=True)
@click.option("--seeds", required=True, metavar="A-B[,C]", help="Seeds, e.g. 0-9 or 0,3,5.")
@click.option("--methods", default="all", show_default=True, metavar="M[,M]",
              help="Methods to train in each run: all, or some of splash, drex, splash_no_pruning, splash_no_if, "
                   "splash_no_dr.")
@click.option("--opponents", default="heuristic:easy", show_default=True, metavar="SPEC[,SPEC]",
              help="Red teams, one run each; a mixed team joins its per-agent specs with '+' "
                   "(attacker:easy+defender:easy).")
@click.option("--team-size", "team_sizes", default="2", show_default=True, metavar="N[,N]", help="Team sizes (1-3).")
@click.option("--profile", "profiles", default=PROFILES[0], show_default=True, metavar="P[,P]",
              help=f"Dynamics profiles ({', '.join(PROFILES)}).")
@click.option("--demos", type=click.Path(exists=True), help="Demonstrations for every run (must match the grid's "
              "single profile and team size); default: the scripted demonstrator's, generated per profile and "
              "team size into OUT/demos/.")
@click.option("--demo-games", type=click.IntRange(min=1), default=20, show_default=True,
              help="Demonstrations generated per profile and team size (without --demos).")
@click.option("--games", type=click.IntRange(min=2), help="Rollouts per training bin (overrides the preset).")
@click.option("--unseen-games", type=click.IntRange(min=1), help="Rollouts per unseen bin (overrides the preset).")
@click.option("--max-time", type=click.FloatRange(min=0, min_open=True),
              help="Game length s of rollouts and generated demonstrations (overrides the preset).")
@click.option("--trainer", type=click.Choice(["fast", "paper"]), default="fast", show_default=True)
@click.option("--workers", type=click.IntRange(min=1), default=2, show_default=True,
              help="Process-pool size (runs at once); ignored with --ray.")
@click.option("--rollout-workers", type=click.IntRange(min=1), default=1, show_default=True,
              help="Rollout shards inside each run (part of a run's settings: its seeds depend on it): local "
                   "processes, or with --ray Ray tasks of 1 CPU each, spread over the cluster.")
@click.option("--ray", "ray_address", metavar="auto|local|ADDRESS",
              help="Run on Ray: 'auto' joins the running cluster, 'local' starts one here, else a cluster "
                   "address (needs the 'ray' extra).")
@click.option("--out", type=click.Path(file_okay=False), required=True, help="Sweep folder.")
@click.option("--dry-run", is_flag=True, help="List the runs and which are already finished; run nothing.")
@click.option("--json", "as_json", is_flag=True, help="Print summary.json.")
def sweep(preset, seeds, methods, opponents, team_sizes, profiles, demos, demo_games, games, unseen_games, max_time,
          trainer, workers, rollout_workers, ray_address, out, dry_run, as_json) -> None:
    """Each run is `splash reward experiment` into OUT/runs/<condition>_s<seed>/ with its done.json
    written last; a rerun skips finished runs (a sweep stopped halfway resumes) and reruns failed or
    partial ones. A failed run is reported (OUT/runs/.../error.json) and the others go on. Writes
    OUT/summary.md, OUT/summary.json (per condition, method and split: mean, std and 95 % interval
    of each metric over seeds) and OUT/kendall_tau.png. Exit status 1 if any run failed."""
    from splash.reward import experiment as ex
    from splash.reward import sweep as sw

    try:
        sizes_ = [int(t) for t in _csv(team_sizes)]
        if any(n not in (1, 2, 3) for n in sizes_):
            raise ValueError(f"--team-size: {team_sizes!r}: team sizes are 1, 2 or 3")
        bad = [p for p in _csv(profiles) if p not in PROFILES]
        if bad:
            raise ValueError(f"--profile: unknown {bad}; known: {', '.join(PROFILES)}")
        specs = sw.expand(preset, sw.parse_seeds(seeds), sw.METHODS if methods == "all" else _csv(methods),
                          [o.replace("+", ",") for o in _csv(opponents)], sizes_, _csv(profiles), games=games, unseen_games=unseen_games, max_time=max_time,
                          trainer=trainer, rollout_workers=rollout_workers)
    except ValueError as exc:
        raise click.UsageError(str(exc)) from None
    if dry_run:
        rows = [{"run": s.name, "finished": sw.finished(os.path.join(out, "runs", s.name), s.as_dict(),
                                                         demos or sw.demos_folder(out, s)) is not None}
                for s in specs]
        click.echo(ex.dump_json(rows) if as_json else "\n".join(f"{r['run']}: {'finished' if r['finished'] else 'to run'}"
                                                        for r in rows))
        return
    try:
        demo_dirs = sw.prepare_demos(out, specs, demos, demo_games, max_time)
        summary = sw.run_sweep(specs, demo_dirs, out, make_executor(ray_address, workers),
                               on_event=lambda name, what: click.echo(f"{name}: {what}", err=True))
    except (ValueError, RuntimeError, OSError) as exc:
        _fail(exc)
    if as_json:
        click.echo(ex.dump_json(summary))
    else:
        with open(os.path.join(out, "summary.md")) as f:
            click.echo(f.read())
    if summary["failed"]:
        sys.exit(1)
