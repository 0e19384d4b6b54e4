"""``splash mission game --stack real``: the one-command game on the real MOOS-IvP field stack.

Every community runs under the real pAntler with the real apps, rendered by the launcher from the
same templates a boat and the shoreside use (``meta_vehicle.moos``/``.bhv``, ``meta_shoreside.moos``
with ``--sim``): MOOSDB, pShare, uFldShoreBroker/uFldNodeBroker, uFldNodeComms, the Aquaticus
managers, pHelmIvP with BHV_RLAgent, uSimMarineV22 + pMarinePIDV22, pNodeReporter, pRangeEvent,
pNodeReportParse, pContactMgrV20, pHostInfo, pLogger, and pSplashAgent as every player. Communities
use the conventional ports (shore 9000/9300, red_one 9011/9311 ... blue_three 9017/9317): run it in
a private network namespace (``--netns``; :mod:`moos_missions.launch.netns`).

The game's own client, ``uSplashGame`` in the shoreside's MOOSDB, plays the operator: it waits until
the shore broker knows every vehicle, presses DEPLOY as the viewer does (the table of
``launch/control.py``, as `splash mission deploy` posts it), PAUSE after the game time, and counts the
managers' posts as they happen: a tag is a ``TAG_RESULT_<V>`` with ``tagged=<name>``, a grab a
``HAS_FLAG_<V>`` turning true, a capture a ``CTF_GOAL``. The result and the log layout are those of
the Python stack (:func:`moos_missions.missions.game.run_game`).
"""
import glob
import os
import socket
import time
from typing import Any, Callable, Dict, List, Optional, Tuple

from moos_missions.launch.antler import Antler, session_members, stop_all
from moos_missions.launch.control import shore_posts
from moos_missions.launch.launch import ROLES, SHORE_MOOS_PORT, render_shoreside, render_vehicle
from moos_missions.launch.realmoos import ALL_APPS, RealMOOS, locate, require
from moos_missions.moos import pymoos

from .field import FIELDS, team_of
from .field import start_poses as field_start_poses

WATCHER = "uSplashGame"
DEPLOY_AT = 5.0            # MOOS s after every vehicle is brokered
HANDSHAKE_LIMIT = 120.0    # wall s for start-up and the broker handshake on a loaded machine
ORIGINS = {"popolopen": (41.3548, -74.0540)}   # LatOrigin/LongOrigin of a game on that field
# the viewer's buttons (one table: launch/control.py), as the Python stack's uTimerScript presses them
DEPLOY_POSTS = tuple(shore_posts("deploy")) + (("AQUATICUS_GAME_ALL", "play"),)
PAUSE_POSTS = tuple(shore_posts("stop")) + (("AQUATICUS_GAME_ALL", "pause"),)


def _kv(value: str) -> Dict[str, str]:
    return {k.strip().lower(): v.strip() for k, _, v in (p.partition("=") for p in value.split(",")) if k.strip()}


class ShoreWatcher:
    """The game's client in the shoreside MOOSDB: node count, the managers' posts, DEPLOY/PAUSE."""

    def __init__(self, roles: List[str], warp: float) -> None:
        self.roles = roles
        self.warp = warp
        self.nodes = 0
        self.score = {team: {"captures": 0, "grabs": 0, "tags": 0} for team in ("blue", "red")}
        self.events: List[Tuple[float, str, str]] = []
        self._has_flag = {r: False for r in roles}
        self.unread: List[str] = []     # posts the count could not read, reported with the result
        self.counting = True
        self.comms = pymoos.comms()
        self.comms.set_on_connect_callback(self._on_connect)
        self.comms.set_on_mail_callback(self._on_mail)

    def _names(self) -> List[str]:
        names = ["UFSB_NODE_COUNT", "CTF_GOAL"]
        for role in self.roles:
            names += ["TAG_RESULT_" + role.upper(), "HAS_FLAG_" + role.upper()]
        return names

    def _on_connect(self) -> bool:
        for name in self._names():
            self.comms.register(name, 0)
        return True

    def _on_mail(self) -> bool:
        for msg in self.comms.fetch():
            value = msg.double() if msg.is_double() else msg.string()
            try:
                self.handle(msg.key(), value, msg.time())
            except Exception as exc:  # noqa: BLE001 - one odd post must not stop the count; it is reported
                self.unread.append("%s=%r: %s" % (msg.key(), value, exc))
        return True

    def handle(self, key: str, value: Any, when: float) -> None:
        if key == "UFSB_NODE_COUNT":
            self.nodes = int(value)
            return
        if not self.counting:
            return
        if key.startswith("TAG_RESULT_"):
            fields = _kv(str(value))
            target = fields.get("tagged", "none")
            if target and target != "none":
                team = fields.get("team") or team_of(fields.get("src", key[len("TAG_RESULT_"):]))
                self.score[team]["tags"] += 1
                self.events.append((when, "tag", "%s tagged %s" % (fields.get("src", "?"), target)))
        elif key.startswith("HAS_FLAG_"):
            role = key[len("HAS_FLAG_"):].lower()
            now = str(value).strip().lower() == "true"
            if now and not self._has_flag.get(role, False):
                self.score[team_of(role)]["grabs"] += 1
                self.events.append((when, "grab", role))
            self._has_flag[role] = now
        elif key == "CTF_GOAL":
            fields = _kv(str(value))
            team = fields.get("vteam") or team_of(fields.get("vname", ""))
            self.score[team]["captures"] += 1
            self.events.append((when, "capture", fields.get("vname", "?").lower()))

    def connect(self, port: int, limit: float) -> None:
        pymoos.set_moos_timewarp(self.warp)
        self.comms.run("localhost", port, WATCHER)
        if not self.comms.wait_until_connected(int(limit * 1000)):
            raise RuntimeError("the shoreside MOOSDB on port %d did not answer in %.0f s" % (port, limit))

    def post(self, pairs) -> None:
        for name, value in pairs:
            self.comms.notify(name, value)

    def close(self) -> None:
        self.comms.close(True)


class CpuMeter:
    """CPU seconds of every process of the game, sampled from /proc while it runs (a process that
    ends between samples loses at most one interval), plus this process's own."""

    def __init__(self) -> None:
        self.seen: Dict[Tuple[int, int], float] = {}
        self.tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
        self.own_start = time.process_time()

    def sample(self, sessions: List[int]) -> None:
        for sid in sessions:
            for pid in session_members(sid):
                try:
                    with open("/proc/%d/stat" % pid) as f:
                        fields = f.read().rsplit(")", 1)[1].split()
                except OSError:
                    continue
                start, used = int(fields[19]), (int(fields[11]) + int(fields[12])) / self.tick
                self.seen[(pid, start)] = max(used, self.seen.get((pid, start), 0.0))

    def total(self) -> float:
        return sum(self.seen.values()) + time.process_time() - self.own_start


def port_free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
            return True
        except OSError:
            return False


def render_real_missions(logdir: str, blue: str, red: str, warp: float, seed: int, team_size: int = 2,
                         field_name: str = "popolopen", tag_interval: float = 30.0,
                         real: Optional[RealMOOS] = None, players: bool = True,
                         start: Optional[Dict[str, str]] = None) -> Tuple[Dict[str, Tuple[str, int]], Dict[str, str]]:
    """targ_shoreside.moos and targ_<role>.moos/.bhv in ``logdir`` from the boats' templates (--sim,
    localhost). Start poses are the simulator's varied start for ``seed`` (as the Python stack),
    unless ``start`` gives some role's. Returns ({community: (mission, port)}, {role: boat})."""
    from .game import BOATS, game_roles, role_policies
    fld = FIELDS[field_name]()
    real = real or locate()
    roles = game_roles(team_size)
    lat, lon = ORIGINS.get(field_name, (42.358436, -71.087448))
    logdir = os.path.abspath(logdir)
    shore = render_shoreside(logdir, "localhost", warp=warp, sim=True, field_name=field_name, logpath=logdir,
                             lat_origin=lat, long_origin=lon, tag_interval=tag_interval)
    out = {"shoreside": (list(shore.files)[0], SHORE_MOOS_PORT)}
    poses = field_start_poses(fld, roles, seed, varied=True)
    policies = role_policies(blue, red, roles)
    boats = {}
    for role, boat in zip(roles, BOATS):
        x, y, h = poses[role]
        pose = (start or {}).get(role) or "x=%.2f,y=%.2f,heading=%.1f" % (x, y, h)
        rendered = render_vehicle(logdir, boat, role, "localhost", policies[role],
                                  sim=True, warp=warp, field_name=field_name, lat_origin=lat, long_origin=lon,
                                  logpath=logdir, start=pose, players=",".join(roles), profile="heron", seed=seed,
                                  behavior_dirs=":".join(real.behavior_dirs) or None, player=players)
        out[role] = (rendered.command[-1], ROLES[role])
        boats[role] = boat
    return out, boats


class RealStack:
    """Every community of a rendered game under pAntler (shore first), and the shore watcher.

    A context manager: whatever happens inside, every pAntler session is stopped on the way out,
    vehicles before the shore.
    """

    def __init__(self, missions: Dict[str, Tuple[str, int]], roles: List[str], warp: float,
                 real: Optional[RealMOOS] = None) -> None:
        self.missions = missions
        self.roles = roles
        self.warp = warp
        self.real = real or locate()
        self.antlers: Dict[str, Antler] = {}
        self.watcher = ShoreWatcher(roles, warp)
        self.cpu = CpuMeter()

    def __enter__(self) -> "RealStack":
        try:
            self.start()
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    def start(self) -> None:
        require(self.real, ALL_APPS)
        busy = [str(port) for _, port in self.missions.values() if not port_free(port)]
        if busy:
            raise RuntimeError("ports %s are taken on this host: another MOOS game is running (use --netns)"
                               % ", ".join(busy))
        env = self.real.environment()
        path, port = self.missions["shoreside"]
        self._launch("shoreside", path, env)
        self.watcher.connect(port, 30.0)
        for name, (path, _) in self.missions.items():
            if name != "shoreside":
                self._launch(name, path, env)

    def _launch(self, name: str, path: str, env: Dict[str, str]) -> None:
        log = os.path.join(os.path.dirname(path), "antler_%s.log" % name)
        self.antlers[name] = Antler(path, env=env, log=log).start()

    def check(self) -> None:
        """Raise if a community's pAntler has ended; sample CPU."""
        dead = [n for n, a in self.antlers.items() if not a.running()]
        if dead:
            raise RuntimeError("community %s ended before the game did (see antler_%s.log)"
                               % (", ".join(dead), dead[0]))
        self.cpu.sample([a.pid for a in self.antlers.values() if a.pid])

    def wait_nodes(self, limit: float) -> None:
        deadline = time.monotonic() + limit
        while self.watcher.nodes < len(self.roles):
            if time.monotonic() > deadline:
                raise RuntimeError("the game did not start in %.0f s wall: %d of %d vehicles brokered"
                                   % (limit, self.watcher.nodes, len(self.roles)))
            self.check()
            time.sleep(0.2)

    def moos_time(self) -> float:
        return pymoos.time()

    def sleep_moos(self, seconds: float, progress: Optional[Callable[[float], None]] = None) -> None:
        """Sleep ``seconds`` of MOOS time, checking the communities (and reporting progress)."""
        start = self.moos_time()
        while True:
            elapsed = self.moos_time() - start
            if progress is not None:
                progress(min(elapsed, seconds))
            if elapsed >= seconds:
                return
            self.check()
            time.sleep(min(0.5, max(0.02, (seconds - elapsed) / self.warp)))

    def stop(self) -> None:
        groups = [a.pid for a in self.antlers.values() if a.pid]
        self.cpu.sample(groups)
        try:
            self.watcher.close()
        except Exception:  # noqa: BLE001 - stopping must go on
            pass
        try:
            stop_all([a for name, a in self.antlers.items() if name != "shoreside"])
        finally:
            stop_all([a for name, a in self.antlers.items() if name == "shoreside"])


def log_dirs(logdir: str, boats: Dict[str, str], since: float) -> Dict[str, str]:
    """The LOG_* directory each community's pLogger made in ``logdir`` after ``since`` (unix s)."""
    found = {}
    for name in ["shoreside"] + list(boats):
        stem = "LOG_SHORESIDE" if name == "shoreside" else "LOG_%s_%s" % (boats[name].upper(), name.upper())
        dirs = [d for d in glob.glob(os.path.join(logdir, stem + "_*")) if os.path.isdir(d)
                and os.path.getmtime(d) >= since - 2.0]
        if dirs:
            found[name] = max(dirs, key=os.path.getmtime)
    return found


def run_real_game(blue: str, red: str, warp: float = 10.0, duration: float = 600.0, logdir: str = "logs",
                  seed: int = 0, team_size: int = 2, progress: Optional[Callable[[float], None]] = None,
                  field_name: str = "popolopen") -> Dict[str, Any]:
    """Play one game on the real stack; returns what ``splash mission game --json`` prints."""
    os.makedirs(logdir, exist_ok=True)
    logdir = os.path.abspath(logdir)
    real = locate()
    require(real, ALL_APPS)
    missions, boats = render_real_missions(logdir, blue, red, warp, seed, team_size, field_name, real=real)
    started, started_unix = time.monotonic(), time.time()
    with RealStack(missions, list(boats), warp, real) as stack:
        stack.wait_nodes(HANDSHAKE_LIMIT)
        stack.sleep_moos(DEPLOY_AT)
        stack.watcher.post(DEPLOY_POSTS)
        stack.sleep_moos(duration, progress)
        stack.watcher.post(PAUSE_POSTS)
        stack.watcher.counting = False
        time.sleep(1.0 / warp + 0.3)   # the pause reaches every vehicle's log
        score = {team: dict(counts) for team, counts in stack.watcher.score.items()}
    result: Dict[str, Any] = dict(score)
    result.update(duration=duration, warp=warp, seed=seed, blue_policy=blue, red_policy=red,
                  player="pSplashAgent", boats=boats, logdirs=log_dirs(logdir, boats, started_unix),
                  wall_s=round(time.monotonic() - started, 2), cpu_s=round(stack.cpu.total(), 2),
                  stack="real")
    if stack.watcher.unread:
        result["unread_posts"] = stack.watcher.unread
    return result
