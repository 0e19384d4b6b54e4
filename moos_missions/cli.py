"""`splash mission ...`: simulated MOOS games, mission launch and preflight, and the apps we ship."""
import json
import sys
from typing import Optional

import click

from splash.cli import plugin_group

from .apps.psplashagent import SplashAgent


@click.group(cls=plugin_group("splash.mission_commands"))
def mission() -> None:
    """Missions: a whole simulated MOOS game, launching real MOOS-IvP missions, preflight checks,
    and (from the field tools' view, entry points of splash.mission_commands) watching a game live."""


mission.add_command(SplashAgent.command(), "agent")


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
@click.option("--operator-deploy", is_flag=True,
              help="Do not press DEPLOY: wait for an operator's (`splash mission watch --control`, or a "
                   "DEPLOY_ALL=true posted to the shoreside); DURATION counts from then.")
@click.option("--reward", "reward", default=None, type=click.Path(exists=True, dir_okay=False), metavar="FILE",
              help="A reward runtime file: every player posts SPLASH_REWARD, its team's learned reward (live view).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of the table.")
def game(blue: str, red: str, warp: float, duration: float, logdir: str, seed: int, team_size: int,
         operator_deploy: bool, reward: Optional[str], as_json: bool) -> None:
    """Play one capture-the-flag game over MOOS on this machine and print the score.

    One MOOSDB per community (the shoreside and one per player), all on 127.0.0.1, each with its
    apps as threads of the community's own process: simulated Herons, helm stand-ins, pShare routes opened by the
    broker handshake, the game managers and a pLogger per community. The players are pSplashAgent.
    DEPLOY is pressed once every vehicle is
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
        if operator_deploy:
            click.echo("waiting for an operator's DEPLOY (the shoreside's mission: %s)"
                       % os.path.join(logdir, "targ_shoreside.moos"), err=True)
        result = run_game(blue, red, warp=warp, duration=duration, logdir=logdir, seed=seed,
                          team_size=team_size, progress=lambda t: bar.update(max(0.0, min(t, duration) - bar.n)),
                          operator_deploy=operator_deploy, reward=reward)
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
    from moos_missions.apps.share import GameClock, MissionHash, NodeBroker, NodeComms, Share, ShoreBroker
    from moos_missions.apps.vehicle import HelmSplash, NodeReporter, NodeReportParse, RangeEvent, SimHeron
    return [SimHeron, NodeReporter, HelmSplash, RangeEvent, NodeReportParse, Share, NodeBroker, ShoreBroker,
            NodeComms, TagManager, FlagManager, MissionHash, GameClock]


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


@mission.group("launch")
def launch() -> None:
    """Render a Heron or shoreside mission (targ_*.moos/.bhv) and start it.

    With MOOS-IvP on PATH it starts pAntler on the rendered file; otherwise (or with --engine
    python) our Python community runs the same role on the same ports, with the simulated Heron.
    """


def _start(rendered, engine: str, dry_run: bool, python_render) -> None:
    import subprocess
    import threading

    for path, what in rendered.files.items():
        click.echo("rendered %s (from %s)" % (path, what))
    if engine == "python":
        rendered = python_render()
        for path, what in rendered.files.items():
            click.echo("rendered %s (from %s, python engine)" % (path, what))
    click.echo("would start: " + " ".join(rendered.command) if dry_run else "starting: " + " ".join(rendered.command))
    if dry_run:
        return
    if engine == "pantler":
        proc = subprocess.Popen(rendered.command)
        try:
            sys.exit(proc.wait())
        except KeyboardInterrupt:
            proc.terminate()
            proc.wait(10)
            return
    from moos_missions.missions.game import run_community
    stop = threading.Event()
    try:
        run_community(rendered.command[-1], stop)
    except KeyboardInterrupt:
        stop.set()


_COMMON = [
    click.option("--warp", type=float, default=1.0, show_default=True, help="Time warp (only with --sim)."),
    click.option("--sim", is_flag=True, help="Simulated boat (uSimMarineV22 instead of iM300)."),
    click.option("--field", "field_name", default="charles-2025", show_default=True, help="Field preset."),
    click.option("--outdir", type=click.Path(file_okay=False), default=".", show_default=True,
                 help="Where targ_* files go."),
    click.option("--logpath", default="./logs", show_default=True, help="pLogger's Path."),
    click.option("--engine", type=click.Choice(["pantler", "python"]), default=None,
                 help="pantler (MOOS-IvP) or python; default: pantler when pAntler is on PATH."),
    click.option("--dry-run", is_flag=True, help="Render and print what would start, start nothing."),
]


def _common(func):
    for option in reversed(_COMMON):
        func = option(func)
    return func


@launch.command("vehicle")
@click.option("--boat", required=True, help="Boat name (abe, ben, ... pip): sets the IPs.")
@click.option("--role", required=True, help="Role (red_one ... blue_three): community, port, team.")
@click.option("--shore", required=True, help="The shoreside's IP (always given).")
@click.option("--policy", required=True, help="Policy spec or runtime file for pSplashAgent.")
@click.option("--players", default="blue_one,blue_two,red_one,red_two", show_default=True, help="Roles in the game.")
@_common
def launch_vehicle(boat, role, shore, policy, players, warp, sim, field_name, outdir, logpath, engine, dry_run) -> None:
    """Render targ_<ROLE>.moos/.bhv for BOAT and start it (field.md A.3.2)."""
    from moos_missions.launch.launch import LaunchError, check_warp, engine_for, render_python, render_vehicle
    try:
        check_warp(warp, sim)
        eng = engine_for(engine)
        if eng == "python" and not sim:
            raise LaunchError("--engine python simulates the boat: add --sim (no iM300 in Python), or install MOOS-IvP")
        rendered = render_vehicle(outdir, boat, role, shore, policy, sim=sim, warp=warp, field_name=field_name,
                                  logpath=logpath, players=players)
    except LaunchError as exc:
        raise click.UsageError(str(exc))
    _start(rendered, eng, dry_run, lambda: render_python(outdir, role.lower(), rendered.macros, players, policy))


@launch.command("shoreside")
@click.option("--ip", "ip", required=True, help="The shoreside's own IP (pShare listens there).")
@click.option("--players", default="blue_one,blue_two,red_one,red_two", show_default=True, help="Roles in the game.")
@_common
def launch_shoreside(ip, players, warp, sim, field_name, outdir, logpath, engine, dry_run) -> None:
    """Render targ_shoreside.moos and start it."""
    from moos_missions.launch.launch import LaunchError, engine_for, render_python, render_shoreside
    try:
        eng = engine_for(engine)
        rendered = render_shoreside(outdir, ip, warp=warp, sim=sim, field_name=field_name, logpath=logpath)
    except LaunchError as exc:
        raise click.UsageError(str(exc))
    _start(rendered, eng, dry_run, lambda: render_python(outdir, "shoreside", rendered.macros, players, ""))


@mission.command("preflight")
@click.argument("mission_file", metavar="TARG.moos", type=click.Path(exists=True, dir_okay=False))
@click.option("--fseat", "fseat_ip", default=None, help="Frontseat IP (default: from the boat's 192.168.N.1 if known).")
@click.option("--shore", "shore_ip", default=None, help="Shoreside IP to reach on TCP 9000.")
@click.option("--field", "field_name", default=None, help="Field preset whose origin LatOrigin must match.")
@click.option("--wait", type=float, default=2.0, show_default=True, help="Seconds to listen to the MOOSDB.")
@click.option("--json", "as_json", is_flag=True, help="One JSON object: checks and whether all passed.")
def preflight(mission_file, fseat_ip, shore_ip, field_name, wait, as_json) -> None:
    """The backseat preflight checks of field.md A.6.3 item 9; each says what it read.

    Exit status 1 when any check fails.
    """
    from moos_missions.launch.preflight import read_vars, run_checks
    from moos_missions.moos.mission import MissionFile
    mission = MissionFile.read(mission_file)
    origins = {"charles-2025": (42.358436, -71.087448)}
    if field_name is not None and field_name not in origins:
        raise click.BadParameter("no origin known for %s; known: %s" % (field_name, ", ".join(origins)),
                                 param_hint="--field")
    try:
        values = read_vars(mission.value("ServerHost") or "localhost", int(mission.value("ServerPort") or 9000),
                           wait=wait)
    except (ConnectionError, OSError, ValueError):
        values = None
    checks = run_checks(mission, values, fseat_ip, shore_ip, origins.get(field_name) if field_name else None)
    passed = all(c.ok for c in checks)
    if as_json:
        click.echo(json.dumps({"passed": passed, "checks": [c.as_dict() for c in checks]}, indent=1))
    else:
        for c in checks:
            click.echo("%s  %-32s %s" % ("PASS" if c.ok else "FAIL", c.name, c.read))
    sys.exit(0 if passed else 1)


def _control_command(action: str, summary: str) -> click.Command:
    """`splash mission deploy|return|stop`: the shoreside's buttons from a terminal (launch/control.py)."""

    @click.option("--shore", required=True, metavar="HOST[:PORT]",
                  help="The shoreside MOOSDB (port 9000 unless given).")
    @click.option("--boat", "boats", multiple=True, metavar="NAME",
                  help="A vehicle's community name (blue_one ...); repeatable.")
    @click.option("--all", "all_boats", is_flag=True, help="Every boat (the *_ALL variables).")
    @click.option("--operator", default=None,
                  help="Who presses, for the shoreside log (default: $SPLASH_OPERATOR or the login name).")
    @click.option("--timeout", type=click.FloatRange(min=0.1), default=5.0, show_default=True,
                  help="Seconds to reach the DB and read the posts back.")
    @click.option("--dry-run", is_flag=True, help="Print what would be posted, connect to nothing.")
    @click.option("--json", "as_json", is_flag=True, help="One JSON object: every post and whether the DB holds it.")
    def command(shore, boats, all_boats, operator, timeout, dry_run, as_json) -> None:
        from moos_missions.launch.control import ControlError, parse_shore, posts_for, send, sender
        if bool(boats) == all_boats:
            raise click.UsageError("give --boat NAME (repeatable) or --all, not both and not neither")
        try:
            host, port = parse_shore(shore)
            posts = posts_for(action, boats)
            name, aux = sender(operator)
        except ControlError as exc:
            raise click.UsageError(str(exc))
        if dry_run:
            if as_json:
                click.echo(json.dumps({"shore": "%s:%d" % (host, port), "sender": name, "src_aux": aux,
                                       "posts": [{"var": v, "value": x} for v, x in posts]}, indent=1))
            else:
                for var, value in posts:
                    click.echo("would post %s=%s (as %s, %s) in %s:%d" % (var, value, name, aux, host, port))
            return
        try:
            sent = send(host, port, posts, operator=operator, timeout=timeout)
        except ConnectionError as exc:
            raise click.ClickException(str(exc))
        if as_json:
            click.echo(json.dumps(sent.as_dict(), indent=1))
        else:
            for (var, value), ok in zip(sent.posts, sent.confirmed):
                held = sent.held.get(var)
                note = "" if ok else "  NOT CONFIRMED (DB holds %s)" % (
                    "%s from %s" % held[:2] if held else "nothing")
                click.echo("posted %s=%s%s" % (var, value, note))
            click.echo("%s %s:%d as %s (%s)" % ("done:" if sent.ok else "INCOMPLETE:", host, port,
                                                sent.name, sent.src_aux))
        sys.exit(0 if sent.ok else 1)

    command.__doc__ = summary
    return click.command(action)(command)


for _action, _summary in (
        ("deploy", "DEPLOY: the boats drive (DEPLOY=true, manual override off), as the viewer's DEPLOY.\n\n"
                   "Posts in the shoreside MOOSDB what its uFldShoreBroker bridges to each boat, reads it\n"
                   "back, and names the sender (MOOS name uSplashCtl_<operator>, aux operator/host/pid)."),
        ("return", "RETURN: the boats go to their off-field return points, also from a stop.\n\n"
                   "Posts DEPLOY=true, override off and RETURN=true for the boats (the viewer's RETURN command)."),
        ("stop", "STOP: the boats all-stop and drift (DEPLOY=false, manual override on), as PAUSE.\n\n"
                 "The helm parks, pMarinePID zeroes thrust; `deploy` starts them again.")):
    mission.add_command(_control_command(_action, _summary))
