"""The `splash demo` command (the `demo` entry point of ``splash.commands`` in setup.cfg)."""
import json
import os
import sys
from typing import Optional

import click

from .report import score_text
from .settings import SCALES, STEPS, TITLES

BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def single_threaded_blas() -> None:
    """One BLAS thread for this process (unless the user set one), taking effect when numpy has not been
    imported yet: the policies' matrix products are small, and a BLAS thread pool on a busy 2-core
    machine spins (measured here: 50 evaluation games x 100 steps took 6.8 CPU s with it, 0.9 without)."""
    if "numpy" not in sys.modules:
        for name in BLAS_THREADS:
            os.environ.setdefault(name, "1")


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--out", "out", type=click.Path(file_okay=False), default=os.path.join("out", "demo"),
              show_default=True, help="Folder of the six steps and report/index.html.")
@click.option("--preset", type=click.Choice(sorted(SCALES)), default="small", show_default=True,
              help="small: about ten minutes on 2 cores; paper: the paper's sizes; tiny: CI only (seconds a step).")
@click.option("--demos", "demos", type=click.Path(exists=True, file_okay=False), default=None,
              help="Use these recorded demonstrations (a folder of trajectory .npz files) instead of generating.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of every step.")
@click.option("--force", is_flag=True, help="Run every step again, even where its outputs are already there.")
@click.option("--json", "as_json", is_flag=True, help="Print the report's summary as one JSON object.")
@click.option("--progress/--no-progress", default=True, show_default=True, help="Progress bars on stderr.")
def demo(out: str, preset: str, demos: Optional[str], seed: int, force: bool, as_json: bool, progress: bool) -> None:
    """The whole mission end to end into OUT, then OUT/report/index.html (open it first).

    \b
    1. OUT/1_demos   demonstrations (the scripted demonstrator, or --demos DIR)
    2. OUT/2_bc      options-BC and vanilla BC, trained and evaluated against the heuristic
    3. OUT/3_reward  SPLASH and D-REX rewards: metrics.md, figures, runtime reward files
    4. OUT/4_rl      PPO on the SPLASH reward from options-BC; it and options-BC vs heuristic:hard
    5. OUT/5_game    a 2v2 MOOS game over TCP: blue two pSplashAgents on the RL policy if it beat
                     options-BC vs heuristic:hard, else on the options-BC file
    6. OUT/6_field   the field tools on the game's logs, scored with the SPLASH reward

    Each step is a `splash` command of its own (`splash demos generate`, `splash bc train/eval`,
    `splash reward experiment`, `splash rl train`, `splash mission game`, `splash field analyze`); a second run reuses
    every step whose settings and inputs are unchanged.

    \b
    Example:
      splash demo --out out/demo                 # the small preset
      splash demo --out out/paper --preset paper --demos my_demos/
    """
    single_threaded_blas()
    from .pipeline import Pipeline     # after: it imports numpy, which reads the BLAS settings once

    say = (lambda line: click.echo(line, err=True)) if as_json else click.echo
    pipeline = Pipeline(out, preset, demos, seed, force, progress, say)
    try:
        summary = pipeline.run()
    except (ValueError, RuntimeError, OSError) as exc:
        raise click.ClickException(str(exc)) from None
    if as_json:
        click.echo(json.dumps(summary, indent=1))
        return
    say("")
    for step in STEPS:
        say(f"{TITLES[step]:<32} {pipeline.folder(step)}  ({summary['seconds'][step]:.0f} s)")
    say(f"game score {score_text(summary['game_score'])}, in the logs {score_text(summary['log_score'])}; "
        f"reward sha256 {summary['reward_sha256'][:16]}...")
    say(f"flew in the MOOS game: {summary['flew']} ({summary['why']})")
    say(f"open {summary['outputs']['report']['index']}")
    if not all(summary["checks"].values()):
        raise click.ClickException("a check failed: " + ", ".join(k for k, v in summary["checks"].items() if not v))
