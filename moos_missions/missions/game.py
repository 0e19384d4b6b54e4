"""A whole simulated MOOS capture-the-flag game on one machine (``splash mission game``).

One shoreside and one community per player, each a MOOSDB of ours with its apps as threads, one
process per community (so the game is not bound to one core by the GIL), talking TCP on 127.0.0.1: the vehicles' pShare/uFldNodeBroker and the shore's
uFldShoreBroker make the real handshake and routes, the game managers judge, pLogger logs every
community into its own ``LOG_<BOAT>_<ROLE>_...`` / ``LOG_SHORESIDE_...`` directory, and the
shore's uTimerScript stand-in presses DEPLOY after a few seconds and PAUSE when the game time is
up. Start poses are the simulator's (``CTFGame.reset`` for the seed) mapped onto the field, so the
same seed starts both engines alike. Everything started is stopped in ``finally`` (and a community
whose parent is gone stops itself): a Ctrl-C leaves no thread, socket or process behind.
"""
import contextlib
import os
import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple

from moos_missions.apps.game_managers import FlagManager, TagManager
from moos_missions.apps.psplashagent import SplashAgent
from moos_missions.apps.share import GameClock, MissionHash, NodeBroker, NodeComms, Share, ShoreBroker
from moos_missions.apps.vehicle import HelmSplash, NodeReporter, NodeReportParse, RangeEvent, SimHeron
from moos_missions.moos.db import MOOSDB
from moos_missions.moos.logger import Logger
from moos_missions.moos import moostime
from moos_missions.moos.mission import MissionFile
from moos_missions.moos.nsplug import render

from splash.ctf.match import side_specs

from .field import FIELDS, Field, team_index, team_of
from .field import start_poses as field_start_poses
from .gamevars import format_pts

TEMPLATES = os.path.join(os.path.dirname(__file__), "templates")
ROLES = ("blue_one", "blue_two", "blue_three", "red_one", "red_two", "red_three")
BOATS = ("abe", "ben", "cal", "deb", "eve", "fin")
DEPLOY_AT = 5.0  # MOOS s after start: DEPLOY (every community up and the handshakes done)
HOST = "127.0.0.1"
HANDSHAKE_LIMIT = 120.0  # wall s allowed on top of the game for start-up and the broker handshake (a loaded CI machine needs more than 30)


def free_ports(n: int) -> List[int]:
    """``n`` distinct free TCP ports on 127.0.0.1 (bound and released)."""
    socks, ports = [], []
    try:
        for _ in range(n):
            s = socket.socket()
            s.bind((HOST, 0))
            socks.append(s)
            ports.append(s.getsockname()[1])
    finally:
        for s in socks:
            s.close()
    return ports


@dataclass
class Community:
    """One MOOSDB and its apps (threads); ``start``/``stop`` are idempotent."""

    name: str
    port: int
    mission: MissionFile
    app_classes: Sequence[type]
    apps: List[Any] = field(default_factory=list)
    threads: List[threading.Thread] = field(default_factory=list)
    _db_cm: Any = None

    def start_db(self) -> None:
        host = self.mission.value("ServerHost") or HOST
        self._db_cm = MOOSDB(port=self.port, community=self.name, host=host).running_in_thread()
        self._db_cm.__enter__()

    def start_apps(self) -> None:
        for cls in self.app_classes:
            app = cls(self.mission, moos_name=cls.app_name)
            thread = threading.Thread(target=app.run, name="%s/%s" % (self.name, cls.app_name), daemon=True)
            self.apps.append(app)
            self.threads.append(thread)
            thread.start()

    def app(self, cls: type) -> Any:
        return next(a for a in self.apps if isinstance(a, cls))

    def stop_apps(self, timeout: float = 5.0) -> None:
        for app in self.apps:
            app.stop()
        for thread in self.threads:
            thread.join(timeout)

    def stop_db(self) -> None:
        if self._db_cm is not None:
            self._db_cm.__exit__(None, None, None)
            self._db_cm = None


def _macros(fld: Field) -> Dict[str, str]:
    red = [tuple(p) for p in fld.red_zone]
    blue = [tuple(p) for p in fld.blue_zone]
    return {"RED_ZONE": format_pts(red), "BLUE_ZONE": format_pts(blue),
            "RED_FLAG": "x=%g,y=%g" % fld.red_flag, "BLUE_FLAG": "x=%g,y=%g" % fld.blue_flag,
            "REGION": format_pts(fld.region())}


def start_poses(fld: Field, team_size: int, seed: int) -> Dict[str, Tuple[float, float, float]]:
    """The simulator's varied start for ``seed`` (x, y, compass heading) in MOOS coordinates, by role."""
    return field_start_poses(fld, game_roles(team_size), seed, varied=True)


def game_roles(team_size: int) -> List[str]:
    """The roles of a game of ``team_size`` a side, in ROLES order."""
    return [r for r in ROLES if r.split("_")[1] in ("one", "two", "three")[:team_size]]


def role_policies(blue: str, red: str, roles: Sequence[str]) -> Dict[str, str]:
    """Each role's policy spec: its team's, or its own entry where the team gives one per agent
    (comma-separated in role-number order, as `splash sim play` takes them: an RL run's per-agent files)."""
    specs = {team: side_specs(spec, sum(team_of(r) == team for r in roles), team)
             for team, spec in (("blue", blue), ("red", red))}
    return {r: specs[team_of(r)][team_index(r, roles)] for r in roles}


def render_missions(logdir: str, blue: str, red: str, warp: float, duration: float, seed: int,
                    team_size: int = 2, field_name: str = "popolopen", tag_interval: float = 30.0,
                    player: str = "pSplashAgent", operator_deploy: bool = False, reward: Optional[str] = None,
                    ) -> Tuple[Dict[str, Tuple[str, int]], Dict[str, str]]:
    """Render targ_shoreside.moos and targ_<role>.moos into ``logdir``; with ``operator_deploy``
    the shore never presses DEPLOY itself (an operator's DEPLOY_ALL starts the game); with
    ``reward`` (a reward runtime file) every player posts SPLASH_REWARD.

    Returns ({community: (mission path, port)}, {role: boat}).
    """
    fld = FIELDS[field_name]()
    roles = game_roles(team_size)
    ports = free_ports(len(roles) + 1)
    macros = dict(_macros(fld), HOST=HOST, WARP="%g" % warp, LOGDIR=os.path.abspath(logdir),
                  SHORE_IP=HOST, SHORE_PORT=str(ports[0]), TAG_INTERVAL="%g" % tag_interval,
                  DEPLOY_AT="%g" % (-1 if operator_deploy else DEPLOY_AT), GAME_TIME="%g" % duration,
                  NODES=str(len(roles)), SEED=str(seed),
                  FIELD=field_name, PLAYERS=",".join(roles), PLAYER=player)
    if reward:
        macros["REWARD"] = os.path.abspath(reward)
    out = {"shoreside": (os.path.join(logdir, "targ_shoreside.moos"), ports[0])}
    with open(out["shoreside"][0], "w") as f:
        f.write(render(os.path.join(TEMPLATES, "sim_shoreside.moos"), macros, strict=True).text)
    poses = start_poses(fld, team_size, seed)
    policies = role_policies(blue, red, roles)
    boats = {}
    for role, port, boat in zip(roles, ports[1:], BOATS):
        team = role.split("_")[0]
        own, enemy = (fld.blue_flag, fld.red_flag) if team == "blue" else (fld.red_flag, fld.blue_flag)
        x, y, h = poses[role]
        vm = dict(macros, VNAME=boat, RNAME=role, VPORT=str(port), VTEAM=team,
                  START_POS="x=%.2f,y=%.2f,heading=%.1f" % (x, y, h), POLICY=policies[role],
                  CFT="x=%g,y=%g" % own, CFXT="x=%g,y=%g" % enemy)
        path = os.path.join(logdir, "targ_%s.moos" % role)
        with open(path, "w") as f:
            f.write(render(os.path.join(TEMPLATES, "sim_vehicle.moos"), vm, strict=True).text)
        out[role] = (path, port)
        boats[role] = boat
    return out, boats


SHORE_APPS = (Logger, Share, ShoreBroker, NodeComms, TagManager, FlagManager, MissionHash, GameClock)
VEHICLE_APPS = (Logger, SimHeron, NodeReporter, HelmSplash, RangeEvent, NodeReportParse, Share, NodeBroker)


@contextlib.contextmanager
def communities(missions: Dict[str, Tuple[str, int]], player: type) -> Iterator[Dict[str, Community]]:
    """Start every community (DBs first, then apps), yield them, stop them all on the way out."""
    built: Dict[str, Community] = {}
    try:
        for name, (path, port) in missions.items():
            mission = MissionFile.read(path)
            # the process-wide warp before any DB clock is read: a DB started at warp 1 answers the
            # first clients' skew handshakes in unwarped time, and every stamp is off by (W-1) x unix time
            moostime.set_time_warp(float(mission.value("MOOSTimeWarp") or 1.0))
            apps = SHORE_APPS if name == "shoreside" else VEHICLE_APPS + (player,)
            built[name] = Community(name, port, mission, apps)
            built[name].start_db()
        for community in built.values():
            community.start_apps()
        yield built
    finally:
        for community in built.values():  # players and vehicles stop before the shore
            if community.name != "shoreside":
                community.stop_apps()
        if "shoreside" in built:
            built["shoreside"].stop_apps()
        for community in built.values():
            community.stop_db()


def _community_process(name: str, path: str, port: int, status: Any, stop: Any, parent: int) -> None:
    """One community in its own process (``spawn``): run until ``stop`` or until the parent is gone.

    The shoreside reports the game clock (deployed, paused, brokered vehicles) and, at the end, the
    managers' counts; every community reports its log directory. SIGINT and SIGTERM are the
    parent's to handle: a Ctrl-C (or `timeout`'s SIGTERM) reaches the whole process group, and the
    parent stops the children in order. A child killed by the signal while it waits on ``stop``
    would leave the Event's count of sleepers behind, and the parent's ``stop.set()`` would wait
    for it forever.
    """
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    os.chdir(os.path.dirname(path))  # pLogger's .LastOpenedMOOSLogDirectory lands in the log dir
    try:
        with communities({name: (path, port)}, SplashAgent) as built:
            community = built[name]
            clock = community.app(GameClock) if name == "shoreside" else None
            while not stop.wait(0.2):
                if os.getppid() != parent:  # orphaned: nothing may outlive the game
                    return
                if clock is not None:
                    status.put((name, "clock", {"deployed": getattr(clock, "deployed", False),
                                                "paused": getattr(clock, "paused", False),
                                                "nodes": int(getattr(clock, "nodes", 0)),
                                                "played": (clock.moos_time() - clock.deploy_time)
                                                if getattr(clock, "deployed", False) else 0.0}))
            report: Dict[str, Any] = {"logdir": community.app(Logger).directory}
            if name == "shoreside":
                tag, flag = community.app(TagManager).rules, community.app(FlagManager).rules
                report["score"] = {team: {"captures": flag.scores.get(team, 0), "grabs": flag.grabs.get(team, 0),
                                          "tags": tag.tags.get(team, 0)} for team in ("blue", "red")}
        report["cpu_s"] = time.process_time()
        status.put((name, "done", report))
    except Exception as exc:  # noqa: BLE001 - said to the parent, which raises it as a game error
        status.put((name, "error", "%s: %s" % (type(exc).__name__, exc)))


def _terminate_as_interrupt() -> Any:
    """SIGTERM stops a game as Ctrl-C does (cleanly, children first); returns the old handler."""
    import signal
    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt("SIGTERM")

    return signal.signal(signal.SIGTERM, handler)


STACKS = ("python", "real")


def run_game(blue: str, red: str, warp: float = 10.0, duration: float = 600.0, logdir: str = "logs",
             seed: int = 0, team_size: int = 2, progress: Optional[Any] = None, stack: str = "python",
             netns: bool = False, field_name: str = "popolopen", operator_deploy: bool = False,
             reward: Optional[str] = None) -> Dict[str, Any]:
    """Play one game; returns what ``splash mission game --json`` prints.

    ``stack="python"``: our MOOSDB and apps, one process per community; ``"real"``: the real
    MOOS-IvP apps under pAntler (:mod:`.real_game`). ``netns``: in a private network namespace of
    its own, loopback only (:mod:`moos_missions.launch.netns`). ``operator_deploy`` (the game waits,
    as long as it takes, for an operator's DEPLOY_ALL) and ``reward`` (every player posts
    SPLASH_REWARD) are the Python stack's, outside a namespace.
    """
    if stack not in STACKS:
        raise ValueError("stack %r is not one of %s" % (stack, ", ".join(STACKS)))
    from moos_missions.launch import netns as ns
    if not (netns and not ns.inside()) and stack == "python":
        return _run_python_game(blue, red, warp, duration, logdir, seed, team_size, progress, field_name,
                                operator_deploy, reward)
    if operator_deploy or reward:
        raise ValueError("operator_deploy and reward are for the python stack outside a network namespace")
    previous = _terminate_as_interrupt()
    try:
        if netns and not ns.inside():
            from .netns_child import run_in_netns
            return run_in_netns(dict(blue=blue, red=red, warp=warp, duration=duration,
                                     logdir=os.path.abspath(logdir), seed=seed, team_size=team_size, stack=stack,
                                     field_name=field_name), progress)
        from .real_game import run_real_game
        return run_real_game(blue, red, warp=warp, duration=duration, logdir=logdir, seed=seed,
                             team_size=team_size, progress=progress, field_name=field_name)
    finally:
        if previous is not None:
            import signal
            signal.signal(signal.SIGTERM, previous)


def _run_python_game(blue: str, red: str, warp: float, duration: float, logdir: str, seed: int, team_size: int,
                     progress: Optional[Any], field_name: str, operator_deploy: bool = False,
                     reward: Optional[str] = None) -> Dict[str, Any]:
    """The Python stack: one process per community."""
    import multiprocessing
    import queue as queue_mod

    os.makedirs(logdir, exist_ok=True)
    cls = SplashAgent
    missions, boats = render_missions(os.path.abspath(logdir), blue, red, warp, duration, seed, team_size,
                                      field_name=field_name, player=cls.app_name, operator_deploy=operator_deploy,
                                      reward=reward)
    ctx = multiprocessing.get_context("spawn")
    status, stop = ctx.Queue(), ctx.Event()
    started = time.monotonic()
    procs = {name: ctx.Process(target=_community_process, name="community-" + name,
                               args=(name, path, port, status, stop, os.getpid()), daemon=True)
             for name, (path, port) in missions.items()}
    reports: Dict[str, Dict[str, Any]] = {}
    previous = _terminate_as_interrupt()
    try:
        shore = procs.pop("shoreside")
        shore.start()  # the shore's DB first: the vehicles' brokers ping it
        for proc in procs.values():
            proc.start()
        procs["shoreside"] = shore
        limit = started + (DEPLOY_AT + duration) / warp + HANDSHAKE_LIMIT
        clock: Dict[str, Any] = {}
        while not clock.get("paused"):
            if operator_deploy and not clock.get("deployed"):   # the game's time starts at the operator's DEPLOY
                limit = time.monotonic() + duration / warp + HANDSHAKE_LIMIT
            if time.monotonic() > limit:
                raise RuntimeError("the game did not finish in %.0f s wall: deployed=%s, %d of %d vehicles "
                                   "brokered" % (limit - started, clock.get("deployed", False),
                                                 clock.get("nodes", 0), len(boats)))
            try:
                name, kind, body = status.get(timeout=0.5)
            except queue_mod.Empty:
                dead = [n for n, p in procs.items() if not p.is_alive()]
                if dead:
                    raise RuntimeError("community %s ended before the game did" % ", ".join(dead))
                continue
            if kind == "error":
                raise RuntimeError("community %s failed: %s" % (name, body))
            if kind == "clock":
                clock = body
                if progress is not None and clock["deployed"]:
                    progress(clock["played"])
        time.sleep(1.0 / warp + 0.3)  # the pause reaches every vehicle's log
        stop.set()
        deadline = time.monotonic() + 20.0
        while len(reports) < len(procs) and time.monotonic() < deadline:
            try:
                name, kind, body = status.get(timeout=0.5)
            except queue_mod.Empty:
                continue
            if kind == "done":
                reports[name] = body
            elif kind == "error":
                raise RuntimeError("community %s failed: %s" % (name, body))
    finally:
        stop.set()
        grace = time.monotonic() + 10.0   # one 10 s grace for all communities, not 10 s each in turn
        for proc in procs.values():
            if proc.pid is not None:
                proc.join(max(0.0, grace - time.monotonic()))
        if previous is not None:
            import signal
            signal.signal(signal.SIGTERM, previous)
        late = [proc for proc in procs.values() if proc.is_alive()]
        for proc in late:
            proc.kill()   # they ignore SIGTERM (above)
        for proc in late:
            proc.join(5.0)
    if "shoreside" not in reports:
        raise RuntimeError("the shoreside did not report its score")
    result = dict(reports["shoreside"]["score"])
    result.update(duration=duration, warp=warp, seed=seed, blue_policy=blue, red_policy=red,
                  player=cls.app_name, boats=boats, stack="python",
                  logdirs={name: reports[name]["logdir"] for name in missions if name in reports},
                  wall_s=round(time.monotonic() - started, 2),
                  cpu_s=round(sum(r.get("cpu_s", 0.0) for r in reports.values()), 2))
    return result


def run_community(path: str, stop: threading.Event) -> None:
    """Run one community of a rendered python-engine mission until ``stop`` is set (launch)."""
    mission = MissionFile.read(path, strict=True)
    name = mission.value("Community") or "shoreside"
    port = int(mission.value("ServerPort") or 9000)
    with communities({name: (path, port)}, SplashAgent):
        stop.wait()
