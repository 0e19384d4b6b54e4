"""`splash bc ...`: train options-BC / vanilla BC on demonstrations, and evaluate the result.

`splash policy eval` is the same evaluation under the name that fits any policy runtime file (BC or RL).
"""
import glob
import json
import os
from typing import List, Sequence, Tuple

import click

from splash.cli import load_trajectory_files
from splash.ctf.config import PROFILES


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
def bc() -> None:
    """Behavioural cloning (splash.md §4): options-BC and vanilla BC.

    Training writes a runtime file (weights + JSON metadata + SHA-256) that the `bc:<file>` policy
    spec, `splash sim play` and the boat all read with numpy only.
    """


def _demo_files(paths: Sequence[str]) -> List[str]:
    files: List[str] = []
    for path in paths:
        if os.path.isdir(path):
            found = sorted(glob.glob(os.path.join(path, "*.npz")))
            if not found:
                raise click.BadParameter(f"{path} holds no .npz demonstration files", param_hint="DEMOS")
            files += found
        else:
            files.append(path)
    return files


@bc.command(short_help="Train options-BC or vanilla BC on demonstrations; write a runtime file.")
@click.argument("demos", nargs=-1, required=True, type=click.Path(exists=True))
@click.option("--kind", type=click.Choice(["options", "vanilla"]), required=True,
              help="options: predict the option (7 classes); vanilla: the low-level action (16, 4, 1, 7).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="Fixes initial weights and shuffling: same demos + seed = same file.")
@click.option("--out", type=click.Path(dir_okay=False), required=True, help="Runtime file to write (.npz).")
@click.option("--epochs", type=click.IntRange(min=1), default=10, show_default=True,
              help="Passes over the data (splash.md §4: 10).")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as one JSON object.")
@click.option("--progress/--no-progress", default=True, show_default=True, help="Progress bar on stderr.")
def train(demos: Tuple[str, ...], kind: str, seed: int, out: str, epochs: int, as_json: bool,
          progress: bool) -> None:
    """Train on DEMOS (trajectory files, or folders of them) and write the policy to --out.

    2 x 256 Tanh MLP, Adam lr 1e-3, batch 32, cross-entropy; every agent of every demonstration
    pooled. The file records the demonstrations' SHA-256, the seed and library versions.

    \b
    Example:
      splash bc train demos/ --kind options --seed 0 --out options_bc.npz
    """
    from splash.bc.train import BCSettings, train_from_trajectories

    files = _demo_files(demos)
    trajs = load_trajectory_files(files)
    try:
        summary = train_from_trajectories(trajs, kind, seed, out, sources=files,
                                          settings=BCSettings(epochs=epochs), progress=progress)
    except ValueError as exc:
        raise click.UsageError(str(exc)) from None
    if as_json:
        click.echo(json.dumps(summary))
    else:
        click.echo(f"wrote {out}: {summary['kind']} from {summary['trajectories']} trajectories "
                   f"({summary['rows']} rows), seed {seed}, final loss {summary['final_loss']:.4f}, "
                   f"training accuracy {summary['final_accuracy']:.3f}, sha256 {summary['sha256'][:16]}...")


@bc.command("eval", short_help="Play a policy runtime file against an opponent; wins, losses, draws, mean score.")
@click.argument("policy", metavar="POLICY[,POLICY...]")
@click.option("--games", type=click.IntRange(min=1), default=100, show_default=True,
              help="Games, each from its own varied start.")
@click.option("--opponent", default="heuristic:easy", show_default=True, metavar="SPEC[,SPEC...]",
              help="Red policies: one spec for the team or one per agent.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of the match.")
@click.option("--profile", type=click.Choice(PROFILES), default=PROFILES[0], show_default=True,
              help="splash2024 dynamics, or heron (Heron dynamics, same rules).")
@click.option("--sample", is_flag=True, help="Draw each choice from the policy's distribution (default: argmax).")
@click.option("--max-time", type=click.FloatRange(min=0, min_open=True), default=720.0, show_default=True,
              help="Game length in seconds (the demonstrations').")
@click.option("--max-score", type=click.IntRange(min=1), default=2, show_default=True,
              help="Captures that end a game (the demonstrations').")
@click.option("--varied-start/--fixed-start", default=True, show_default=True,
              help="Each game from its own seeded varied start, or all from the fixed 2024 spawn "
                   "(a greedy policy against a deterministic heuristic then plays one game N times).")
@click.option("--json", "as_json", is_flag=True,
              help="One JSON object: games, wins, losses, draws, mean_score and the settings.")
@click.option("--progress/--no-progress", default=True, show_default=True, help="Progress bar on stderr.")
def eval_cmd(policy: str, games: int, opponent: str, seed: int, profile: str, sample: bool,
             max_time: float, max_score: int, varied_start: bool, as_json: bool, progress: bool) -> None:
    """Play POLICY (a runtime file: options-BC, vanilla BC or RL; every blue agent, or one file per
    agent, comma-separated, as an RL run with --roles agent writes them) against --opponent and print
    the result. `splash policy eval` and `splash bc eval` are the same command.

    Score = blue captures - red captures. Defaults are the demonstrations' settings.

    \b
    Example:
      splash policy eval options_bc.npz --games 100 --opponent heuristic:easy --seed 0 --json
    """
    from splash.bc.evaluate import evaluate_bc, format_evaluation

    for path in policy.split(","):
        if not os.path.isfile(path.strip()):
            raise click.BadParameter(f"no such file: {path.strip()!r}", param_hint="POLICY")
    try:
        ev = evaluate_bc(policy, games=games, opponent=opponent, seed=seed, profile=profile, sample=sample,
                         max_time=max_time, max_score=max_score, varied=varied_start, progress=progress)
    except ValueError as exc:
        raise click.UsageError(str(exc)) from None
    click.echo(json.dumps(ev.summary()) if as_json else format_evaluation(ev))


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
def policy() -> None:
    """Policy runtime files, whoever trained them (`splash bc train`, `splash rl train`).

    A file's path is a policy spec everywhere a policy is named (`splash sim play`, pSplashAgent).
    """


policy.add_command(eval_cmd, "eval")
