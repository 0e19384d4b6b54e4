"""`splash mission ...`: simulated MOOS games, mission launch and preflight, and the apps we ship."""
import json
import sys
from typing import Optional

import click


@click.group()
def mission() -> None:
    """Missions: a whole simulated MOOS game, launching real MOOS-IvP missions, preflight checks."""


@mission.command("game")
@click.option("--blue", default="heuristic:hard", show_default=True, help="Policy spec of the blue team.")
@click.option("--red", default="heuristic:easy", show_default=True, help="Policy spec of the red team.")
@click.option("--warp", type=click.FloatRange(min=0.1, max=100.0), default=10.0, show_default=True,
              help="MOOS time warp of every community.")
@click.option("--duration", type=click.FloatRange(min=1.0), default=600.0, show_default=True,
              help="Game time (MOOS s) from DEPLOY to PAUSE.")
@click.option("--logdir", type=click.Path(file_okay=False), default="logs", show_default=True,
              help="Where the communities' LOG_* directories and targ_*.moos files go.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="Start poses (the simulator's for this seed) and policy seeds.")
@click.option("--team-size", type=click.IntRange(1, 3), default=2, show_default=True, help="Players a side.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of the table.")
def game(blue: str, red: str, warp: float, duration: float, logdir: str, seed: int, team_size: int,
         as_json: bool) -> None:
    """Play one capture-the-flag game over MOOS on this machine and print the score.

    One MOOSDB per community (the shoreside and one per player), all on 127.0.0.1, each with its
    apps as threads of this process: simulated Herons, helm stand-ins, pShare routes opened by the
    broker handshake, the game managers and a pLogger per community. The players are pSplashAgent
    (the stand-in pPolicyPlayer until it is installed). DEPLOY is pressed once every vehicle is
    brokered, PAUSE after DURATION; everything is stopped on the way out, Ctrl-C included.
    """
    import os

    from tqdm import tqdm

    from moos_missions.missions.game import run_game
    from splash.ctf.policy import make_policy
    from splash.ctf.config import CTFConfig

    for spec in (blue, red):  # a bad spec is a usage error, said before anything starts
        try:
            make_policy(spec, CTFConfig(profile="heron"), 0, 1, 0)
        except (ValueError, OSError) as exc:
            raise click.BadParameter(str(exc), param_hint="--blue/--red")
    try:
        os.makedirs(logdir, exist_ok=True)
    except OSError as exc:
        raise click.ClickException("--logdir %s: %s" % (logdir, exc.strerror))
    bar = tqdm(total=duration, unit="s", desc="game", disable=as_json or not sys.stderr.isatty())
    try:
        result = run_game(blue, red, warp=warp, duration=duration, logdir=logdir, seed=seed,
                          team_size=team_size, progress=lambda t: bar.update(max(0.0, min(t, duration) - bar.n)))
    except RuntimeError as exc:
        raise click.ClickException(str(exc))
    finally:
        bar.close()
    if as_json:
        click.echo(json.dumps(result, indent=1))
        return
    click.echo("%s (blue) vs %s (red), %g s at warp %g, seed %d" % (blue, red, duration, warp, seed))
    click.echo("%-5s %9s %6s %5s" % ("team", "captures", "grabs", "tags"))
    for team in ("blue", "red"):
        s = result[team]
        click.echo("%-5s %9d %6d %5d" % (team, s["captures"], s["grabs"], s["tags"]))
    click.echo("wall %.1f s, cpu %.1f s; logs:" % (result["wall_s"], result["cpu_s"]))
    for name, path in result["logdirs"].items():
        click.echo("  %-10s %s" % (name, path))


def _app_classes() -> list:
    from moos_missions.apps.game_managers import FlagManager, TagManager
    from moos_missions.apps.policy_player import PolicyPlayer
    from moos_missions.apps.share import GameClock, MissionHash, NodeBroker, NodeComms, Share, ShoreBroker
    from moos_missions.apps.vehicle import HelmSplash, NodeReporter, NodeReportParse, RangeEvent, SimHeron
    return [SimHeron, NodeReporter, HelmSplash, RangeEvent, NodeReportParse, Share, NodeBroker, ShoreBroker,
            NodeComms, TagManager, FlagManager, MissionHash, GameClock, PolicyPlayer]


class _Apps(click.Group):
    """The apps as subcommands, built on demand (each answers --help, --example, --interface)."""

    def list_commands(self, ctx: click.Context) -> list:
        return [cls.app_name for cls in _app_classes()]

    def get_command(self, ctx: click.Context, name: str) -> Optional[click.Command]:
        for cls in _app_classes():
            if cls.app_name.lower() == name.lower():
                return cls.command()
        return None


@mission.group("app", cls=_Apps)
def app() -> None:
    """Run one of the game's MOOS apps: `splash mission app uFldTagManager targ_shoreside.moos`."""
