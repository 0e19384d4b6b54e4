"""``splash field``: analyse the logs of field (or simulated MOOS) capture-the-flag games."""
import json
import os
import sys
from typing import List, Optional, Sequence

import click
from tqdm import tqdm

from .discover import find_alogs, find_games
from .game import RebuiltGame, rebuild

_LOGDIRS = click.argument("logdirs", nargs=-1, required=True, metavar="LOGDIR...")
_GAME = click.option("--game", "game_hash", default=None, metavar="MHASH",
                     help="The MISSION_HASH of the game to use when the logs hold several (default: the one with "
                          "the most logs).")


def _warn(lines: Sequence[str]) -> None:
    for line in lines:
        click.echo(f"warning: {line}", err=True)


def load_game(logdirs: Sequence[str], game_hash: Optional[str] = None, quiet: bool = False) -> RebuiltGame:
    """Read the logs, pick the game, rebuild it; warnings go to stderr, user errors are ClickExceptions."""
    alogs, _ = find_alogs(logdirs)
    bar = tqdm(total=len(alogs), desc="reading logs", unit="log", disable=quiet or not alogs, file=sys.stderr,
               leave=False)
    games, warnings = find_games(logdirs, progress=lambda _path: bar.update(1))
    bar.close()
    _warn(warnings)
    if not games:
        raise click.ClickException(f"no readable log of a game in {', '.join(logdirs)}")
    if game_hash is not None:
        chosen = [g for g in games if g.mission_hash == game_hash]
        if not chosen:
            raise click.ClickException(f"no game with MISSION_HASH {game_hash}; the logs hold: "
                                       + ", ".join(g.mission_hash for g in games))
        game = chosen[0]
    else:
        game = games[0]
        if len(games) > 1:
            _warn([f"the logs hold {len(games)} games ({', '.join(g.mission_hash for g in games)}); using "
                   f"{game.mission_hash} (choose with --game)"])
    rebuilt = rebuild(game)
    _warn(rebuilt.warnings)
    return rebuilt


def events_text(game: RebuiltGame) -> str:
    """The events table and Table I as text."""
    summary = game.summary()
    lines = [f"game {game.game.mission_hash}: {len(game.game.logs)} logs, roles "
             + ", ".join(f"{r}={b or '?'}" for r, b in game.roles.items()),
             f"{'time':>9}  {'kind':<13} {'role':<10} detail"]
    for e in game.events:
        lines.append(f"{e.time:9.2f}  {e.kind:<13} {e.role:<10} {e.detail}")
    lines.append("")
    lines.append(f"duration {game.duration:.1f} s (from the first DEPLOY to the end of the logs)")
    for key in ("captures", "grabs", "tags", "boundary_tags", "denied_grabs", "untags", "flag_resets"):
        counts = summary[key]
        lines.append(f"{key:<14} blue {counts['blue']:>3}   red {counts['red']:>3}")  # type: ignore[index]
    return "\n".join(lines)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
def field() -> None:
    """Analyse the pLogger logs of a capture-the-flag game.

    Give the log directories (or the folder holding them; plain .alog or .alog.gz). Logs are grouped
    into games by MISSION_HASH and lined up on LOGSTART + t; the boat and role come from the log
    names and the ._moos copies. Damaged lines, cut-short files, missing logs and clock offsets are
    reported as warnings naming the file and line, and the results use what is good.
    """


@field.command()
@_LOGDIRS
@_GAME
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object: captures, grabs, tags (by the tagger's "
              "team), boundary_tags, roles (role -> boat), events (time, kind, role, detail), duration, ...")
def events(logdirs: List[str], game_hash: Optional[str], as_json: bool) -> None:
    """The game's events table: grabs, denied grabs, tags (by whom), boundary tags, untags, captures,
    flag resets; then Table I (duration, captures and grabs per team).

    Times are seconds since the shoreside LOGSTART (the earliest LOGSTART without a shoreside log).
    """
    game = load_game(logdirs, game_hash, quiet=as_json)
    if as_json:
        click.echo(json.dumps(game.summary(), indent=1))
    else:
        click.echo(events_text(game))


def _out_dir(path: str) -> str:
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise click.ClickException(f"cannot create the output folder {path}: {exc.strerror}")
    return path


_RATE = click.option("--rate", type=click.FloatRange(min=0.1, max=100.0), default=10.0, show_default=True,
                     help="Grid rate (Hz) of the rebuilt game.")


def _grid(game: RebuiltGame, rate: float):
    from .game import grid
    return grid(game, rate)


@field.command()
@_LOGDIRS
@_GAME
@_RATE
@click.option("--out", "out", default="field_export", show_default=True, metavar="DIR",
              help="Folder for export.{parquet,csv} (every logged value: time, community, variable, source, "
                   "value, double) and grid.{parquet,csv} (every role at RATE Hz).")
def export(logdirs: List[str], game_hash: Optional[str], rate: float, out: str) -> None:
    """The tidy export of every logged value, and the rebuilt game on a regular grid."""
    from .export import tidy, write_table
    game = load_game(logdirs, game_hash)
    folder = _out_dir(out)
    written = write_table(tidy(game), os.path.join(folder, "export"))
    written.update({"grid_" + k: v for k, v in write_table(_grid(game, rate), os.path.join(folder, "grid")).items()})
    for path in written.values():
        click.echo(path)


@field.command()
@_LOGDIRS
@_GAME
@_RATE
@click.option("--out", "out", default="field_plots", show_default=True, metavar="DIR",
              help="Folder for tracks.png, tracks_latlon.png (when the origin is known), timeline.png, speeds.png "
                   "and reward.png (with --reward).")
@click.option("--reward", "reward", default=None, metavar="FILE", help="A reward runtime file: adds the reward curve.")
def plot(logdirs: List[str], game_hash: Optional[str], rate: float, out: str, reward: Optional[str]) -> None:
    """Pictures: tracks with time marks and tagged states (field frame and lat/lon), events timeline,
    commanded vs achieved speed, and the reward curve with capture lines."""
    from . import plots
    model = _reward(reward)
    game = load_game(logdirs, game_hash)
    frame = _grid(game, rate)
    folder = _out_dir(out)
    figures = {"tracks": plots.tracks(game, frame), "timeline": plots.timeline(game), "speeds": plots.speeds(frame)}
    if game.geometry.origin is not None:
        figures["tracks_latlon"] = plots.tracks(game, frame, latlon=True)
    if model is not None and _seatable(game):
        figures["reward"] = plots.reward_curve(game, _score(game, frame, model, reward))
    elif model is not None:
        _warn([f"no reward curve: the players {', '.join(game.roles)} are not two teams of red_*/blue_* roles"])
    import matplotlib.pyplot as plt
    for name, fig in figures.items():
        if fig is None:
            continue
        path = os.path.join(folder, f"{name}.png")
        fig.savefig(path, dpi=120)
        plt.close(fig)
        click.echo(path)


@field.command("trajectories")
@_LOGDIRS
@_GAME
@_RATE
@click.option("--out", "out", default="field_trajectories.npz", show_default=True, metavar="FILE",
              help="The trajectories file (splash.trajectory format: one trajectory per team).")
@click.option("--profile", type=click.Choice(["splash2024", "heron"]), default="splash2024", show_default=True,
              help="Simulator profile whose observation the trajectories hold.")
def trajectories_cmd(logdirs: List[str], game_hash: Optional[str], rate: float, out: str, profile: str) -> None:
    """Each team's observation sequence, computed by the simulator's observation code in the field
    frame, as the project's trajectory type (source 'field')."""
    from splash.trajectory import save_trajectories

    from .trajectories import field_config, trajectories
    game = load_game(logdirs, game_hash)
    try:
        trajs = trajectories(game, _grid(game, rate), field_config(game, profile=profile))
    except ValueError as exc:
        raise click.ClickException(f"no trajectories: {exc}")
    folder = os.path.dirname(out)
    if folder:
        _out_dir(folder)
    try:
        save_trajectories(out, trajs)
    except OSError as exc:
        raise click.ClickException(f"cannot write {out}: {exc.strerror or exc}")
    for t in trajs:
        click.echo(f"{', '.join(t.meta['roles'])}: {len(t)} steps, psi {t.psi:+d}, eta {t.eta:+d}")
    click.echo(out)


def _seatable(game: RebuiltGame) -> bool:
    """Whether the simulator can seat the players: red_* and blue_* roles, as many a side."""
    teams = [r.split("_")[0] for r in game.roles]
    return bool(teams) and set(teams) == {"blue", "red"} and teams.count("blue") == teams.count("red")


def _reward(path: Optional[str]):  # noqa: ANN202
    if path is None:
        return None
    from splash.runtime import RuntimeFileError

    from .scores import load_reward
    try:
        return load_reward(path)
    except FileNotFoundError:
        raise click.ClickException(f"{path}: no such reward file")
    except (RuntimeFileError, OSError, ValueError) as exc:
        raise click.ClickException(str(exc))


def _score(game: RebuiltGame, frame, model, path: Optional[str]):  # noqa: ANN001, ANN202
    from splash.runtime import RuntimeFileError

    from .scores import score
    try:
        return score(game, frame, model, path or "")
    except (RuntimeFileError, ValueError) as exc:
        raise click.ClickException(str(exc))


@field.command()
@_LOGDIRS
@_GAME
@_RATE
@click.option("--reward", "reward", default=None, metavar="FILE",
              help="A reward runtime file (kind 'reward'): each team's reward over time and each agent's return.")
@click.option("--out", "out", default="field_report", show_default=True, metavar="DIR",
              help="Folder for report.html, events.json, export/grid .parquet and .csv, trajectories.npz, scores.csv.")
@click.option("--json", "as_json", is_flag=True, help="Print the written files and the event counts as JSON.")
def analyze(logdirs: List[str], game_hash: Optional[str], rate: float, reward: Optional[str], out: str,
            as_json: bool) -> None:
    """Everything: a self-contained HTML report (figures embedded, events table, Table I, per-agent
    scores) that opens offline, the tidy export, the grid and the trajectories."""
    from .report import write_analysis
    model = _reward(reward)
    game = load_game(logdirs, game_hash, quiet=as_json)
    frame = _grid(game, rate)
    scores = None
    seen = len(game.warnings)
    if model is not None:
        if _seatable(game):
            scores = _score(game, frame, model, reward)
        else:
            game.warnings.append(f"no scores: the players {', '.join(game.roles)} are not two teams of "
                                 "red_*/blue_* roles")
    folder = _out_dir(out)
    try:
        files = write_analysis(game, frame, folder, scores)
    except OSError as exc:
        raise click.ClickException(f"cannot write into {folder}: {exc.strerror or exc}")
    _warn(game.warnings[seen:])
    if as_json:
        summary = game.summary()
        keep = ("captures", "grabs", "tags", "boundary_tags", "roles", "duration", "mission_hash")
        payload = {k: summary[k] for k in keep}
        payload["files"] = files
        if scores is not None:
            payload["returns"] = scores.returns()
        click.echo(json.dumps(payload, indent=1))
    else:
        click.echo(events_text(game).splitlines()[0])
        for name, path in files.items():
            click.echo(f"{name:<16} {path}")


def _view_commands() -> None:
    from .view.cli import replay
    field.add_command(replay)


_view_commands()
