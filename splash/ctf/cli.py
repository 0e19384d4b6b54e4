"""`splash sim ...`: play simulated capture-the-flag matches and draw them.

Heavy modules (engine, heuristics, matplotlib) are imported inside the commands so that
``splash --help`` stays fast and works even while a part of the simulator is missing.
"""
import json
import os
import sys
from typing import TYPE_CHECKING, List, Optional

import click

from splash.ctf.config import PROFILE_DOCS, PROFILES, CTFConfig

if TYPE_CHECKING:
    from splash.ctf.trace import Trace


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
def sim() -> None:
    """Capture-the-flag simulator: matches between policies, plots and animations of games.

    Agents are numbered blue then red; blue defends the right (east) half, red the left.
    """


def _side(text: str, team_size: int, option: str) -> List[str]:
    from splash.ctf.match import side_specs

    try:
        return side_specs(text, team_size, option.lstrip("-"))
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint=option) from None


def _check_picture(path: str, hint: str) -> None:
    """Refuse a file name we could not write, before any (long) match runs."""
    from splash.ctf.render import check_animation_path, check_plot_path

    animated = path.lower().endswith((".gif", ".mp4")) or hint == "--animate"
    try:
        (check_animation_path if animated else check_plot_path)(path)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint=hint) from None


def _check_writable(path: str, hint: str) -> None:
    """Refuse an output file whose folder can't be made or written, before any (long) match runs."""
    folder = os.path.dirname(os.path.abspath(path))
    while not os.path.isdir(folder):   # the nearest existing folder must let us create the rest
        if os.path.exists(folder):
            raise click.BadParameter(f"{folder} is not a folder", param_hint=hint)
        folder = os.path.dirname(folder)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise click.BadParameter(f"cannot write in {folder}", param_hint=hint)


def _picture_path(ctx: click.Context, param: click.Parameter, value: Optional[str]) -> Optional[str]:
    if value is not None:
        _check_picture(value, param.opts[0])
        _check_writable(value, param.opts[0])
    return value


def _trace_path(ctx: click.Context, param: click.Parameter, value: Optional[str]) -> Optional[str]:
    if value is not None:
        _check_writable(value, param.opts[0])
    return value


# `splash sim play --help` lists every profile with what its dynamics are faithful to
_PROFILES_EPILOG = "\b\nProfiles (--profile), each faithful to:\n" + "\n".join(
    f"  {name:<17}{doc}" for name, doc in PROFILE_DOCS.items())


@sim.command(short_help="Play a match between policies and print its result table.", epilog=_PROFILES_EPILOG)
@click.option("--blue", default="heuristic:hard", show_default=True, metavar="SPEC[,SPEC...]",
              help="Blue policies: one spec for the whole team or one per agent, comma-separated. "
                   "Specs: heuristic|attacker|defender:easy|medium|hard, noop, random, "
                   "option:attack|flank|avoid|retreat|guard|tag|noop, demonstrator.")
@click.option("--red", default="heuristic:medium", show_default=True, metavar="SPEC[,SPEC...]",
              help="Red policies, as for --blue (e.g. attacker:easy,defender:easy).")
@click.option("--games", "n_games", type=click.IntRange(min=1), default=1, show_default=True,
              help="Independent games, stepped together.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="Seed of the whole match (an integer >= 0).")
@click.option("--profile", type=click.Choice(PROFILES), default=PROFILES[0], show_default=True,
              help="Rules and vehicle dynamics: the 2024-IRL rules with the profile's vehicle model "
                   "(see Profiles below).")
@click.option("--team-size", type=click.IntRange(min=1), default=2, show_default=True,
              help="Agents per team.")
@click.option("--max-time", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Game length in seconds  [default: 750, the SPLASH rollouts].")
@click.option("--max-score", type=click.IntRange(min=1), default=None,
              help="Captures that end a game  [default: 10].")
@click.option("--fixed", is_flag=True, help="Turn off the 2024 bugs that change trajectories.")
@click.option("--varied-start", is_flag=True,
              help="Seeded varied start: spawns jittered by up to ±W/8, ±0.45·H/(n+1) inside each "
                   "team's half, headings by up to ±45° (CTFConfig.varied_start).")
@click.option("--rendered-physics", is_flag=True,
              help="Step as the original does with its render mode on: 3 motion updates of 1/30 s "
                   "per 0.1 s step. Only that; ctf.md §6.4's reference scores are headless (the default).")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              callback=_picture_path, help="Save a Fig. 2-style picture of game 0 (.png, .pdf, .svg).")
@click.option("--animate", "animate_path", type=click.Path(dir_okay=False), default=None,
              callback=_picture_path, help="Save an animation of game 0 (.gif; .mp4 needs ffmpeg).")
@click.option("--save-trace", "trace_path", type=click.Path(dir_okay=False), default=None,
              callback=_trace_path, help="Save the recording of game 0 as a .npz (for `splash sim plot`).")
@click.option("--json", "as_json", is_flag=True,
              help="Print the result as one JSON object on stdout instead of the table.")
@click.option("--progress/--no-progress", default=True, show_default=True,
              help="Progress bar on stderr.")
def play(blue: str, red: str, n_games: int, seed: int, profile: str, team_size: int,
         max_time: Optional[float], max_score: Optional[int], fixed: bool, varied_start: bool, rendered_physics: bool,
         plot_path: Optional[str],
         animate_path: Optional[str], trace_path: Optional[str], as_json: bool, progress: bool) -> None:
    """Play a match and print wins, losses and draws (blue's side) and mean captures, grabs, tags.

    A game is won by reaching --max-score, or, when --max-time runs out first, by having more
    captures; level games are draws. All games start alike unless --varied-start, so otherwise
    differences between games come from the policies' randomness (medium heuristics, random).

    \b
    Examples:
      splash sim play --blue heuristic:hard --red attacker:easy,defender:easy --games 100
      splash sim play --blue attacker:easy --red defender:easy --max-time 600 --rendered-physics
    """
    from splash.ctf.match import format_result, run_match, team_policies

    overrides = {k: v for k, v in (("max_time", max_time), ("max_score", max_score)) if v is not None}
    if rendered_physics:
        overrides.update(tau=1.0 / 30.0, sim_speedup=3)
    try:
        cfg = CTFConfig(profile=profile, team_size=team_size, fixed=fixed, varied_start=varied_start,
                        **overrides)
    except ValueError as exc:   # e.g. --max-time nan, or too long to count in steps
        raise click.UsageError(str(exc)) from None
    blue_specs, red_specs = _side(blue, team_size, "--blue"), _side(red, team_size, "--red")
    for team, (option, specs) in enumerate((("--blue", blue_specs), ("--red", red_specs))):
        try:   # check every spec before the (possibly long) match starts
            team_policies(cfg, team, specs, 1, seed)
        except ValueError as exc:
            raise click.BadParameter(str(exc), param_hint=option) from None
    want_trace = any(p is not None for p in (plot_path, animate_path, trace_path))
    result = run_match(cfg, blue_specs, red_specs, n_games=n_games, seed=seed,
                       trace_game=0 if want_trace else None, progress=progress)
    if as_json:
        click.echo(json.dumps(result.summary()))
    else:
        click.echo(format_result(result))
    if result.trace is not None:
        _save_pictures(result.trace, plot_path, animate_path, trace_path, progress)


def _save_pictures(trace: "Trace", plot_path: Optional[str], animate_path: Optional[str],
                   trace_path: Optional[str], progress: bool) -> None:
    from splash.ctf.render import animate_game, save_plot

    saved = []
    if trace_path is not None:
        trace.save(trace_path)
        saved.append(trace_path)
    if plot_path is not None:
        save_plot(trace, plot_path)
        saved.append(plot_path)
    if animate_path is not None:
        animate_game(trace, animate_path, progress=progress)
        saved.append(animate_path)
    for path in saved:   # on stderr so that --json output stays one object
        click.echo(f"wrote {path}", err=True)


@sim.command("plot", short_help="Draw or animate a saved game trace.")
@click.argument("trace_file", type=click.Path(exists=True, dir_okay=False))
@click.argument("out", type=click.Path(dir_okay=False))
@click.option("--game", type=click.IntRange(min=0), default=0, show_default=True,
              help="Which recorded game to draw.")
@click.option("--marks", type=click.IntRange(min=2), default=6, show_default=True,
              help="Numbered time marks along the tracks.")
def plot_cmd(trace_file: str, out: str, game: int, marks: int) -> None:
    """Draw a saved trace (.npz from `play --save-trace`) to OUT; .gif/.mp4 make an animation."""
    from splash.ctf.render import animate_game, save_plot
    from splash.ctf.trace import Trace

    try:
        trace = Trace.load(trace_file)
    except ValueError as exc:
        raise click.FileError(trace_file, str(exc)) from None
    if game >= trace.n_games:
        raise click.BadParameter(f"{trace_file} holds {trace.n_games} game(s)", param_hint="--game")
    _check_picture(out, "OUT")
    _check_writable(out, "OUT")
    if out.lower().endswith((".gif", ".mp4")):
        animate_game(trace, out, game=game, progress=sys.stderr.isatty())
    else:
        save_plot(trace, out, game=game, n_marks=marks)
    click.echo(f"wrote {out}", err=True)
