"""`splash demos ...`: generate, show and record options-level demonstrations.

Heavy modules are imported inside the commands so that ``splash --help`` stays fast.
"""
import glob
import json
import os
from typing import List, Optional, Tuple

import click

from splash.ctf.config import PROFILES

STAND_IN = "the scripted demonstrator, a stand-in for the paper's human demonstrator"


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
def demos() -> None:
    """Options-level demonstrations (splash.md §3): blue is played one option per agent at a time.

    Files are `splash.trajectory` .npz files, one per game; each keeps the game's seed, initial state
    and option stream, so it can be replayed. Defaults are the paper's: max time 720 s, at most 2
    captures per team, red runs heuristic:easy, seeded varied start.
    """


def _settings(f):
    for decorator in reversed([
        click.option("--opponent", default="heuristic:easy", show_default=True, metavar="SPEC[,SPEC]",
                     help="Red's policies: one spec for the team or one per agent."),
        click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
                     help="Seed of the games (starts, demonstrator, opponents)."),
        click.option("--profile", type=click.Choice(PROFILES), default=PROFILES[0], show_default=True,
                     help="Dynamics profile."),
        click.option("--max-time", type=click.FloatRange(min=0, min_open=True), default=720.0,
                     show_default=True, help="Game length, s."),
        click.option("--max-score", type=click.IntRange(min=1), default=2, show_default=True,
                     help="Captures that end a game."),
    ]):
        f = decorator(f)
    return f


def _config(profile: str, max_time: float, max_score: int):
    from splash.demos.generate import demo_config

    try:
        return demo_config(profile, max_time, max_score)
    except ValueError as exc:
        raise click.UsageError(str(exc)) from None


def _check_opponent(cfg, opponent: str, seed: int) -> List[str]:
    from splash.ctf.match import side_specs, team_policies

    try:
        specs = side_specs(opponent, cfg.team_size, "opponent")
        team_policies(cfg, 1, specs, 1, seed)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--opponent") from None
    return specs


def _record_text(summary: dict, who: str) -> str:
    eta = ", ".join(f"{k}: {v}" for k, v in sorted(summary["eta"].items(), key=lambda kv: int(kv[0])))
    lines = [f"{summary['games']} demonstration(s) by {who}",
             f"eta > 0 in {summary['eta_positive']} of {summary['games']} (the paper's human: 47 of 50); "
             f"wins {summary['wins']}, losses {summary['losses']}, draws {summary['draws']}, "
             f"mean eta {summary['mean_eta']:.2f}",
             f"eta (blue captures - red captures) -> games: {eta}"]
    for k, usage in enumerate(summary["option_use"]):
        used = ", ".join(f"{name} {share:.0%}" for name, share in usage.items() if share > 0)
        lines.append(f"agent {k} options: {used}")
    return "\n".join(lines)


@demos.command(short_help="Play demonstrations with the scripted demonstrator (a stand-in for the human).")
@click.option("--n", "n_games", type=click.IntRange(min=1), default=50, show_default=True,
              help="Games (one file each), stepped together.")
@_settings
@click.option("--out", "out_dir", type=click.Path(file_okay=False), required=True,
              help="Folder for demo_000.npz, demo_001.npz, ... (created).")
@click.option("--json", "as_json", is_flag=True, help="Print the record as one JSON object.")
@click.option("--progress/--no-progress", default=True, show_default=True, help="Progress bar on stderr.")
def generate(n_games: int, opponent: str, seed: int, profile: str, max_time: float, max_score: int,
             out_dir: str, as_json: bool, progress: bool) -> None:
    """Play N games of the scripted demonstrator - a rule-based STAND-IN for the paper's human, with
    reaction delays and a share of poor choices - against OPPONENT, save them, print its record.

    \b
    Example:
      splash demos generate --n 50 --opponent heuristic:easy --seed 0 --out demos/
    """
    from splash.demos.generate import generate_demos, summarize
    from splash.trajectory import save_trajectories

    cfg = _config(profile, max_time, max_score)
    _check_opponent(cfg, opponent, seed)
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise click.BadParameter(f"{out_dir} is not a folder", param_hint="--out")
    try:
        os.makedirs(out_dir, exist_ok=True)
    except OSError as exc:
        raise click.BadParameter(f"cannot create {out_dir}: {exc.strerror}", param_hint="--out") from None
    trajs = generate_demos(n_games, opponent, seed, cfg, progress=progress)
    for k, traj in enumerate(trajs):
        save_trajectories(os.path.join(out_dir, f"demo_{k:03d}.npz"), [traj])
    summary = dict(summarize(trajs), demonstrator=STAND_IN, opponent=opponent, seed=seed, out=out_dir)
    click.echo(json.dumps(summary) if as_json else _record_text(summary, STAND_IN) + f"\nwrote {out_dir}")


def load_demo_files(target: str) -> Tuple[list, List[str]]:
    """Trajectories of a file or of every .npz in a folder, and an error line per unreadable file."""
    from splash.trajectory import load_trajectories

    paths = sorted(glob.glob(os.path.join(target, "*.npz"))) if os.path.isdir(target) else [target]
    trajs, errors = [], []
    for path in paths:
        try:
            trajs.extend(load_trajectories(path))
        except (ValueError, OSError) as exc:
            errors.append(str(exc) if path in str(exc) else f"{path}: {exc}")
    return trajs, errors


@demos.command(short_help="Record, η distribution and option use of demonstrations.")
@click.argument("target", type=click.Path(exists=True))
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              help="Draw one demonstration (replayed) with the simulator's Fig. 2 plot (.png/.pdf/.svg).")
@click.option("--game", type=click.IntRange(min=0), default=0, show_default=True,
              help="Which demonstration --plot draws (in file order).")
@click.option("--json", "as_json", is_flag=True, help="Print the record as one JSON object.")
def show(target: str, plot_path: Optional[str], game: int, as_json: bool) -> None:
    """Summarize the demonstrations in TARGET (a .npz file or a folder of them): games, wins, η
    distribution, how often each agent used each option. Unreadable files are reported on stderr
    and the rest are still shown."""
    from splash.demos.generate import summarize

    trajs, errors = load_demo_files(target)
    for line in errors:
        click.echo(f"skipped {line}", err=True)
    if not trajs:
        raise click.ClickException(f"no readable demonstrations in {target}")
    if plot_path is not None:
        _plot(trajs, game, plot_path)
    summary = summarize(trajs)
    who = trajs[0].meta.get("demonstrator", trajs[0].meta.get("policy", "unknown demonstrator"))
    click.echo(json.dumps(summary) if as_json else _record_text(summary, who))
    if errors:
        raise SystemExit(1)


def _plot(trajs: list, game: int, path: str) -> None:
    from splash.ctf.render import check_plot_path, save_plot
    from splash.demos.generate import replay

    if game >= len(trajs):
        raise click.BadParameter(f"there are {len(trajs)} demonstration(s)", param_hint="--game")
    try:
        check_plot_path(path)
        _, trace = replay(trajs[game])
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--plot") from None
    save_plot(trace, path)
    click.echo(f"wrote {path}", err=True)


@demos.command(short_help="Play blue yourself at the options level (keyboard, pygame window).")
@click.option("--games", "n_games", type=click.IntRange(min=1), default=1, show_default=True,
              help="Finished games to record before the tool closes.")
@_settings
@click.option("--out", "out_dir", type=click.Path(file_okay=False), required=True,
              help="Folder for human_000.npz, ... (created; existing files are kept).")
@click.option("--fps", type=click.FloatRange(min=0), default=10.0, show_default=True,
              help="Simulator steps per second (10 = real time; 0 = as fast as the machine goes).")
def record(n_games: int, opponent: str, seed: int, profile: str, max_time: float, max_score: int,
           out_dir: str, fps: float) -> None:
    """Record demonstrations by keyboard, as in the paper: each blue agent follows the option of its
    last key until another is pressed; red runs OPPONENT.

    \b
    Keys (one per option: attack flank avoid retreat guard tag no-op):
      blue agent 0: 1 2 3 4 5 6 7      blue agent 1: q w e r t y u      blue agent 2: a s d f g h j
      space: pause / resume            Escape (or closing the window): quit
    Every finished game is saved; a game cut short by quitting is not.
    """
    from splash.demos.record import run_recorder

    cfg = _config(profile, max_time, max_score)
    specs = _check_opponent(cfg, opponent, seed)
    try:
        written = run_recorder(cfg, specs, seed, out_dir, n_games=n_games, fps=fps)
    except ImportError as exc:
        raise click.ClickException(f"the keyboard tool needs pygame ({exc})") from None
    except Exception as exc:
        if type(exc).__module__.startswith("pygame") or "video" in str(exc).lower():
            raise click.ClickException(f"cannot open the game window: {exc} (set SDL_VIDEODRIVER=dummy "
                                       "to run without a display)") from None
        raise
    for path in written:
        click.echo(f"wrote {path}")
    click.echo(f"{len(written)} game(s) recorded")
