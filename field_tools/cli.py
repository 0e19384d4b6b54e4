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
