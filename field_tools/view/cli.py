"""``splash mission watch`` (the live shoreside view) and ``splash field replay`` (pulled logs).

Both serve the same page on 127.0.0.1 unless ``--bind`` says otherwise (and then say so loudly);
both need the ``view`` extra (``pip install 'splash-moos[view]'``), which never goes on a boat.
"""
import ipaddress
import sys
from typing import Callable, List, Optional

import click

_BIND = click.option("--bind", default="127.0.0.1", show_default=True, metavar="ADDR",
                     help="Address to serve on. Anything but loopback opens the page (and, with --control, the "
                          "buttons) to every machine that reaches it.")
_PORT = click.option("--port", type=click.IntRange(0, 65535), default=8080, show_default=True,
                     help="TCP port of the page (0: any free port, printed).")


def _server():  # noqa: ANN202
    try:
        from . import server
    except ImportError as exc:
        raise click.ClickException("the browser view needs the 'view' extra (aiohttp): pip install "
                                   "'splash-moos[view]' (%s)" % exc)
    return server


def _loud_bind(bind: str, port: int, control: bool) -> None:
    try:
        loopback = ipaddress.ip_address(bind).is_loopback
    except ValueError:
        loopback = bind == "localhost"
    if loopback:
        return
    lines = ["=" * 78,
             "WARNING: --bind %s: this view is open to every machine that can reach port %d" % (bind, port),
             "on this address (the shore network, the dock's WiFi): anyone there sees the game."]
    if control:
        lines.append("AND ANYONE THERE CAN PRESS DEPLOY, RETURN AND STOP (--control).")
    lines.append("=" * 78)
    for line in lines:
        click.secho(line, fg="red", bold=True, err=True)


def _started(what: str) -> Callable[[str], None]:
    def started(url: str) -> None:
        click.echo("serving %s on %s (Ctrl-C stops)" % (what, url))
        sys.stdout.flush()
    return started


@click.command("replay")
@click.argument("logdirs", nargs=-1, required=True, metavar="LOGDIR...")
@click.option("--game", "game_hash", default=None, metavar="MHASH",
              help="The MISSION_HASH of the game to replay when the logs hold several.")
@click.option("--reward", "reward", default=None, metavar="FILE",
              help="A reward runtime file: each team's learned reward under the map, with a cursor at the slider.")
@click.option("--rate", type=click.FloatRange(min=0.5, max=20.0), default=5.0, show_default=True,
              help="Samples per second of the positions sent to the page (it interpolates between them).")
@_BIND
@_PORT
def replay(logdirs: List[str], game_hash: Optional[str], reward: Optional[str], rate: float, bind: str,
           port: int) -> None:
    """Replay pulled logs in the browser: the field, every boat with its trail, a time slider,
    play / pause / speed, the events list (click one to seek there) and, with --reward, each
    team's learned reward with a cursor at the current time.

    Reads the logs as `splash field analyze` does (ours or the real stack's); a game without its
    shoreside log replays the boats it has and says what is missing.
    """
    from ..cli import _reward, _score, _seatable, _warn, load_game
    from ..game import grid
    from .replay import bundle
    server = _server()
    model = _reward(reward)
    game = load_game(logdirs, game_hash)
    frame = grid(game, rate)
    scores = None
    if model is not None:
        if _seatable(game):
            scores = _score(game, frame, model, reward)
        else:
            _warn(["no reward curve: the players %s are not two teams of red_*/blue_* roles" % ", ".join(game.roles)])
    missing = []
    if game.shore is None:
        missing.append("the shoreside log: no tag results, grab reports or scores; events are inferred from the "
                       "vehicles' logs")
    missing += ["the log of %s (its track comes from the node reports)" % r for r in game.roles if r not in game.vehicles]
    missing += ["any position of %s" % r for r in game.roles if r not in game.tracks]
    for line in missing:
        click.echo("missing: %s" % line, err=True)
    view = server.View("replay", "replay %s" % game.game.mission_hash, replay=bundle(game, frame, rate, scores, missing))
    _loud_bind(bind, port, False)
    server.serve(view, bind, port, _started("the replay of %s" % game.game.mission_hash))


@click.command("watch")
@click.option("--shore", required=True, metavar="HOST[:PORT]", help="The shoreside MOOSDB (port 9000 if not given).")
@click.option("--mission", "mission_path", default=None, metavar="FILE", type=click.Path(dir_okay=False),
              help="The shoreside's mission (targ_shoreside.moos or a log's ._moos copy): the field, origin and warp.")
@click.option("--field", "field_name", default=None, metavar="NAME",
              help="A field preset instead of --mission (charles-2025, wp-2025, popolopen, jervis-2023).")
@click.option("--warp", type=click.FloatRange(min=0.01, max=400.0), default=None,
              help="MOOSTimeWarp of the game (default: the mission's, else 1).")
@click.option("--control", is_flag=True,
              help="Show the operator's buttons (DEPLOY / RETURN / STOP, all or per boat); each press posts what "
                   "`splash mission deploy|return|stop` posts, signed with the operator's name (in the shoreside's log).")
@click.option("--operator", default=None, metavar="NAME",
              help="Whom a press is signed by when the page's operator field is empty (default: $SPLASH_OPERATOR, "
                   "else the login name).")
@_BIND
@_PORT
def watch(shore: str, mission_path: Optional[str], field_name: Optional[str], warp: Optional[float], control: bool,
          operator: Optional[str], bind: str, port: int) -> None:
    """Watch a game live in the browser: connect to the shoreside MOOSDB and serve a page with the
    field, every boat (trail, heading, team, tagged / has-flag), score and game clock, the events
    as they happen, each policy's option and backseat health, and each team's SPLASH_REWARD.

    The page updates at the node reports' rate without reloading. An unreachable shore is said
    (why, on stderr and on the page) and retried until Ctrl-C.
    """
    from moos_missions.launch.control import parse_shore

    from .link import ShoreLink
    from .live import LiveGame
    server = _server()
    try:
        host, shore_port = parse_shore(shore)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--shore")
    geometry, warnings = _geometry(mission_path, field_name)
    if warp is not None:
        geometry.warp = warp
    for line in warnings:
        click.echo("warning: %s" % line, err=True)
    game = LiveGame(geometry, "%s:%d" % (host, shore_port), warnings)
    link = ShoreLink(game, host, shore_port, warp=geometry.warp)
    press = None
    if control:
        from .control import Operator
        press = Operator(host, shore_port, game, operator, say=lambda text: click.echo(text, err=True)).press
    view = server.View("live", "live %s:%d" % (host, shore_port), live=game, link=link, press=press)
    _loud_bind(bind, port, control)
    link.start()
    try:
        server.serve(view, bind, port, _started("the live view of %s:%d" % (host, shore_port)))
    finally:
        link.stop()


def _geometry(mission_path: Optional[str], field_name: Optional[str]):  # noqa: ANN202
    from moos_missions.missions.field import FIELDS

    from ..discover import read_mission_copy
    from ..geometry import Geometry, geometry_from_missions
    if mission_path is not None and field_name is not None:
        raise click.UsageError("give --mission or --field, not both")
    if field_name is not None:
        if field_name not in FIELDS:
            raise click.BadParameter("%s is not one of %s" % (field_name, ", ".join(FIELDS)), param_hint="--field")
        return Geometry(FIELDS[field_name]()), []
    missions = []
    if mission_path is not None:
        try:
            missions.append(read_mission_copy(mission_path))
        except OSError as exc:
            raise click.BadParameter("%s: %s" % (mission_path, exc.strerror or exc), param_hint="--mission")
    return geometry_from_missions(missions)
