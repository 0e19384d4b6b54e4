"""`splash mission ...`: simulated MOOS games, mission launch and preflight, and the apps we ship."""
import json
import os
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


def _check_policy(spec: str, hint: str = "--policy", team_size: int = 2, agent: Optional[int] = None) -> None:
    """A bad policy spec is a usage error, said before anything starts: a team's (one spec, or one per
    agent), or with ``agent`` one boat's, as that agent of its team of ``team_size``."""
    from splash.ctf.config import CTFConfig
    from splash.ctf.match import side_specs
    from splash.ctf.policy import make_policy
    try:
        specs = dict(enumerate(side_specs(spec, team_size, hint))) if agent is None else {agent: spec}
        for k, entry in specs.items():
            make_policy(entry, CTFConfig(profile="heron", team_size=team_size), k, 1, 0)
    except (ValueError, OSError) as exc:
        raise click.BadParameter(str(exc), param_hint=hint)


@mission.command("game")
@click.option("--blue", default="heuristic:hard", show_default=True,
              help="Policy spec of the blue team: one for every boat, or one per boat in role order, comma-separated.")
@click.option("--red", default="heuristic:easy", show_default=True,
              help="Policy spec of the red team (as --blue).")
@click.option("--warp", type=click.FloatRange(min=0.1, max=100.0), default=10.0, show_default=True,
              help="MOOS time warp of every community.")
@click.option("--duration", type=click.FloatRange(min=1.0), default=600.0, show_default=True,
              help="Game time (MOOS s) from DEPLOY to PAUSE.")
@click.option("--logdir", type=click.Path(file_okay=False), default="logs", show_default=True,
              help="Where the communities' LOG_* directories and targ_*.moos files go.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="Start poses (the simulator's for this seed) and policy seeds.")
@click.option("--team-size", type=click.IntRange(1, 3), default=2, show_default=True, help="Players a side.")
@click.option("--stack", type=click.Choice(["python", "real"]), default="python", show_default=True,
              help="python: our MOOSDB and app stand-ins; real: MOOS-IvP's apps under pAntler (on PATH "
                   "or under REAL_MOOS), rendered from the boats' own templates.")
@click.option("--netns", is_flag=True, help="Run the game in a private network namespace (unshare -n, "
                                            "loopback only): no other game on the machine is met.")
@click.option("--operator-deploy", is_flag=True,
              help="Do not press DEPLOY: wait for an operator's (`splash mission watch --control`, or "
                   "`splash mission deploy`); DURATION counts from then. Python stack, no --netns.")
@click.option("--reward", "reward", default=None, type=click.Path(exists=True, dir_okay=False), metavar="FILE",
              help="A reward runtime file: every player posts SPLASH_REWARD, its team's learned reward (the "
                   "live view draws it). Python stack, no --netns.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of the table.")
def game(blue: str, red: str, warp: float, duration: float, logdir: str, seed: int, team_size: int, stack: str,
         netns: bool, operator_deploy: bool, reward: Optional[str], as_json: bool) -> None:
    """Play one capture-the-flag game over MOOS on this machine and print the score.

    One MOOSDB per community (the shoreside and one per player), all on this host. --stack python:
    each community's apps are threads of its own process (simulated Herons, helm stand-ins, pShare
    routes opened by the broker handshake, the game managers, a pLogger per community). --stack
    real: every community runs under the real pAntler with the real MOOS-IvP and Aquaticus apps
    (helm + BHV_RLAgent, uSimMarineV22 + pMarinePIDV22, ...), rendered as `splash mission launch
    --sim` renders a boat; use --netns (the conventional ports 9000, 9011... are fixed). The players
    are pSplashAgent. DEPLOY is pressed once every vehicle is brokered, PAUSE after DURATION;
    everything is stopped on the way out, Ctrl-C included.
    """
    from tqdm import tqdm

    from moos_missions.missions.game import run_game

    for spec, hint in ((blue, "--blue"), (red, "--red")):
        _check_policy(spec, hint, team_size=team_size)
    if (operator_deploy or reward) and (stack != "python" or netns):
        raise click.UsageError("--operator-deploy and --reward are for --stack python without --netns")
    if stack == "real":
        from moos_missions.launch.realmoos import locate, require
        try:
            require(locate())
        except RuntimeError as exc:
            raise click.ClickException("--stack real: %s" % exc)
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
                          stack=stack, netns=netns, operator_deploy=operator_deploy, reward=reward)
    except RuntimeError as exc:
        raise click.ClickException(str(exc))
    finally:
        bar.close()
    if as_json:
        click.echo(json.dumps(result, indent=1))
        return
    click.echo("%s (blue) vs %s (red), %g s at warp %g, seed %d, %s stack"
               % (blue, red, duration, warp, seed, result.get("stack", stack)))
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
    import threading

    for path, what in rendered.files.items():
        click.echo("rendered %s (from %s)" % (path, what))
    if engine == "python":
        rendered = python_render()
        for path, what in rendered.files.items():
            click.echo("rendered %s (from %s, python engine)" % (path, what))
    click.echo("would start: " + " ".join(rendered.command) if dry_run else "starting: " + " ".join(rendered.command))
    if engine == "pantler":
        from moos_missions.launch.realmoos import locate, require
        from moos_missions.moos.mission import MissionFile
        real = locate()
        apps = [program for program, _ in MissionFile.read(rendered.command[-1]).antler_apps()]
        try:
            require(real, [a for a in apps if a != "pSplashAgent"] + ["pAntler"])
        except RuntimeError as exc:
            if not dry_run:
                raise click.ClickException(str(exc))
            click.echo("warning: " + str(exc), err=True)
    if dry_run:
        return
    if engine == "pantler":
        import signal

        from moos_missions.launch.antler import Antler

        def interrupt(signum, frame):
            raise KeyboardInterrupt
        previous = signal.signal(signal.SIGTERM, interrupt)   # a SIGTERM stops the community as Ctrl-C does
        antler = Antler(rendered.command[-1], env=real.environment())
        code = 0
        try:
            antler.start()
            code = antler.wait()
        except KeyboardInterrupt:
            click.echo("stopping %s" % rendered.command[-1], err=True)
        finally:
            antler.stop()
            signal.signal(signal.SIGTERM, previous)
        sys.exit(code)
    from moos_missions.missions.game import run_community
    stop = threading.Event()
    try:
        run_community(rendered.command[-1], stop)
    except KeyboardInterrupt:
        stop.set()


_COMMON = [
    click.option("--warp", type=float, default=1.0, show_default=True, help="Time warp (only with --sim)."),
    click.option("--sim", is_flag=True, help="Simulated boat (uSimMarineV22 instead of iM300); every address "
                                              "defaults to this host (localhost), so one machine hosts a game."),
    click.option("--field", "field_name", default="charles-2025", show_default=True,
                 help="Field preset (charles-2025, wp-2025, popolopen, jervis-2023, sim)."),
    click.option("--outdir", type=click.Path(file_okay=False), default=".", show_default=True,
                 help="Where targ_* files go."),
    click.option("--logpath", default="./logs", show_default=True, help="pLogger's Path."),
    click.option("--engine", type=click.Choice(["pantler", "python"]), default=None,
                 help="pantler (MOOS-IvP) or python; default: pantler when pAntler is on PATH or under REAL_MOOS."),
    click.option("--dry-run", is_flag=True, help="Render and print what would start, start nothing."),
]


def _common(func):
    for option in reversed(_COMMON):
        func = option(func)
    return func


@launch.command("vehicle")
@click.option("--boat", required=True, help="Boat name (abe, ben, ... pip): sets the IPs.")
@click.option("--role", required=True, help="Role (red_one ... blue_three): community, port, team, start pose.")
@click.option("--shore", default=None, help="The shoreside's IP (required on a boat; --sim: localhost).")
@click.option("--ip", "ip", default=None, help="This boat's own IP (default 192.168.N.100; --sim: localhost).")
@click.option("--policy", required=True, help="Policy spec or runtime file for pSplashAgent (heuristic:hard, "
                                              "bc:policy.npz, policy.npz, ...).")
@click.option("--players", default="blue_one,blue_two,red_one,red_two", show_default=True, help="Roles in the game.")
@click.option("--start", default=None, help="uSimMarineV22 start_pos x=..,y=..,heading=.. (default: the "
                                            "simulator's start of the role on the field).")
@click.option("--safe-action", default="DEFEND_E", show_default=True,
              help="ACTION pDeadManPost posts when the policy's heartbeat stops (a mode of the .bhv: "
                   "DEFEND_E, STATION or CONTROL).")
@click.option("--policy-timeout", type=click.FloatRange(min=0.5), default=3.0, show_default=True,
              help="MOOS s without POLICY_HEARTBEAT before the safe action.")
@click.option("--behavior-dirs", default=None, help="Folder(s) with libBHV_RLAgent.so (default: IVP_BEHAVIOR_DIRS, "
                                                    "REAL_MOOS/behaviors).")
@_common
def launch_vehicle(boat, role, shore, ip, policy, players, start, safe_action, policy_timeout, behavior_dirs,
                   warp, sim, field_name, outdir, logpath, engine, dry_run) -> None:
    """Render targ_<ROLE>.moos/.bhv for BOAT and start it (field.md A.3.2)."""
    from moos_missions.launch.launch import LaunchError, check_warp, engine_for, render_python, render_vehicle
    from moos_missions.missions.field import team_index, team_of
    names = [p for p in players.split(",") if p]
    try:
        agent = team_index(role, names)
        team_size = sum(team_of(n) == team_of(role) for n in names)
    except ValueError:
        agent, team_size = 0, 2       # a role outside --players: render_vehicle names the problem
    _check_policy(policy, agent=agent, team_size=team_size)
    try:
        check_warp(warp, sim)
        eng = engine_for(engine)
        if eng == "python" and not sim:
            raise LaunchError("--engine python simulates the boat: add --sim (no iM300 in Python), or install MOOS-IvP")
        rendered = render_vehicle(outdir, boat, role, shore, policy, sim=sim, warp=warp, field_name=field_name,
                                  logpath=logpath, players=players, start=start, safe_action=safe_action,
                                  policy_timeout=policy_timeout, ip=ip, behavior_dirs=behavior_dirs)
    except LaunchError as exc:
        raise click.UsageError(str(exc))
    _start(rendered, eng, dry_run, lambda: render_python(outdir, role.lower(), rendered.macros, players, policy))


@launch.command("shoreside")
@click.option("--ip", "ip", default=None, help="The shoreside's own IP, where pShare listens (--sim: localhost).")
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
                           wait=wait, warp=float(mission.value("MOOSTimeWarp") or 1.0))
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


@mission.command("package")
@click.option("--boat", required=True, help="Boat name (abe, ben, ... pip): sets the IPs.")
@click.option("--role", required=True, help="Role (red_one ... blue_three) the boat plays.")
@click.option("--shore", required=True, help="The shoreside's IP.")
@click.option("--policy", "policy_file", required=True, type=click.Path(dir_okay=False),
              help="Policy runtime file (checked: hash, layout, kind) that pSplashAgent will run.")
@click.option("--reward", "reward_file", type=click.Path(dir_okay=False), help="Reward runtime file to carry along.")
@click.option("--out", required=True, type=click.Path(file_okay=False), help="Bundle folder to write (and OUT.tar.gz).")
@click.option("--python", "pythons", default="3.9,3.10,3.11,3.12", show_default=True,
              help="The boat's Python versions (comma-separated): core wheels for each.")
@click.option("--platform", "platform_name", default="aarch64", show_default=True,
              help="The boat's platform: aarch64 (64-bit Raspberry Pi OS).")
@click.option("--host", is_flag=True, help="Also this machine's wheels (rehearse the install here).")
@click.option("--field", "field_name", default="charles-2025", show_default=True, help="Field preset.")
@click.option("--players", default="blue_one,blue_two,red_one,red_two", show_default=True, help="Roles in the game.")
@click.option("--wheel", type=click.Path(exists=True, dir_okay=False),
              help="Our wheel to bundle (default: built from this checkout).")
@click.option("--cache", type=click.Path(file_okay=False),
              help="Wheel cache (default: $SPLASH_WHEEL_CACHE or ~/.cache/splash-moos/wheels).")
@click.option("--refresh", is_flag=True, help="Ask the registry again instead of reusing cached wheels.")
@click.option("--behavior-dirs", help="The boat's folder(s) holding libBHV_RLAgent.so, for the helm's "
              "ivp_behavior_dirs (default: this machine's MOOS-IvP stack's if found, else IVP_BEHAVIOR_DIRS "
              "on the boat).")
@click.option("--force", is_flag=True, help="Replace an existing OUT.")
@click.option("--json", "as_json", is_flag=True, help="Print the manifest as JSON.")
def package_cmd(boat, role, shore, policy_file, reward_file, out, pythons, platform_name, host, field_name, players,
                wheel, cache, refresh, behavior_dirs, force, as_json) -> None:
    """Make an offline bundle for one boat: copy OUT to the boat, run OUT/install.sh there.

    The bundle holds our wheel and the core requirements' wheels for the boat's platform and
    Pythons (fetched from the package registries, so run this with internet), the policy (and
    reward) runtime files, targ_ROLE.moos/.bhv rendered for BOAT and ROLE, and a manifest with the
    SHA-256 of every file. install.sh installs with no network, verifies, and runs the preflight.
    """
    from moos_missions.bundle.package import package
    from moos_missions.bundle.wheels import BundleError

    def say(msg: str) -> None:
        if not as_json:
            click.echo(msg, err=True)

    try:
        doc = package(out, boat, role, shore, policy_file, reward_file,
                      [p.strip() for p in pythons.split(",") if p.strip()], platform_name, host, field_name,
                      players, wheel, cache, refresh, force, behavior_dirs, progress=say)
    except BundleError as exc:
        raise click.ClickException(str(exc))
    if as_json:
        click.echo(json.dumps(doc, indent=1, sort_keys=True))
        return
    total = sum(f["size"] for f in doc["files"].values())
    click.echo("%s: %d files, %.1f MB, for %s; %s.tar.gz" % (
        out, len(doc["files"]), total / 1e6,
        ", ".join("Python %s on %s" % (t["python"], t["machine"]) for t in doc["targets"]), out))
    if doc.get("behavior_dirs") and not behavior_dirs:
        click.echo("note: the helm's ivp_behavior_dirs = %s is this machine's; give --behavior-dirs if the boat's "
                   "differs" % doc["behavior_dirs"])
    click.echo("on the boat: %s/install.sh" % os.path.basename(os.path.abspath(out)))


@mission.command("verify")
@click.argument("bundle", type=click.Path(exists=True, file_okay=False))
@click.option("--venv", type=click.Path(file_okay=False),
              help="Installed venv to check too (default: BUNDLE/venv when there).")
@click.option("--json", "as_json", is_flag=True, help="One JSON object: ok and what differs.")
def verify_cmd(bundle, venv, as_json) -> None:
    """Check a bundle (or an installed boat) against its manifest and print what differs.

    Every bundled file must have its manifest SHA-256; with an installed venv, every bundled wheel's
    package must be installed at that version with the files pip recorded. Exit status 1 if not.
    """
    from moos_missions.bundle.installed import installed_differences
    from moos_missions.bundle.manifest import ManifestError, differences, read_manifest

    try:
        doc = read_manifest(bundle)
    except ManifestError as exc:
        diff, doc = [str(exc)], None
    else:
        diff = differences(bundle, doc)
        venv = venv or (os.path.join(bundle, "venv") if os.path.isdir(os.path.join(bundle, "venv")) else None)
        if venv:
            diff += installed_differences(venv, doc)
    if as_json:
        click.echo(json.dumps({"ok": not diff, "bundle": bundle, "venv": venv if doc else None,
                               "differences": diff}, indent=1))
    else:
        for line in diff:
            click.echo("DIFFERS  %s" % line)
        if not diff:
            click.echo("%s: all %d files match the manifest%s" % (
                bundle, len(doc["files"]), "; %s holds the bundled packages as installed" % venv if venv else ""))
    sys.exit(1 if diff else 0)
