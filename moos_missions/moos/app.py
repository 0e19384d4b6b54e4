"""MOOSApp: the base class of every MOOS app we ship, in the CMOOSApp / AppCastingMOOSApp style.

A subclass declares what it is (``app_name``, ``summary``, ``settings``, ``subscribes``,
``publishes``) and overrides the hooks MOOS programmers know, under Python names:

=====================  ===========================  =========================================
MOOS                   here                         runs
=====================  ===========================  =========================================
OnStartUp              :meth:`on_startup`           once, after connecting (config is read)
OnConnectToServer      :meth:`on_connect`           on every (re)connect: register here
OnNewMail              :meth:`on_new_mail`          every AppTick with the mail, time-sorted
Iterate                :meth:`iterate`              every AppTick while connected
buildReport            :meth:`build_report`         when an appcast is due
(none)                 :meth:`on_shutdown`          once at exit, still connected
=====================  ===========================  =========================================

The base does what every MOOS-IvP app does, so ours look the same in uMAC, pMarineViewer and the
logs: AppTick/CommsTick/ServerHost/ServerPort/MOOSTimeWarp from the mission (command line first),
``<NAME>_STATUS`` every 2 s, ``<NAME>_ITER_GAP``/``_ITER_LEN`` only while a ``LOADCAST_REQ``
(uLoadWatch) is live, appcasts on ``APPCAST_REQ``, config
warnings for block lines the app does not declare, and (opt-in) exit on ktm's multicast request.
:meth:`MOOSApp.command` turns the declarations into a click command with ``--help``,
``--example`` and ``--interface``, so all apps answer them alike.
"""
import logging
import os
import re
import signal
import sys
import threading
import time
from collections import deque
from typing import Any, Deque, Dict, List, NamedTuple, Optional, Sequence, Union

import click

from .appcast import AppCast, AppCastRequests, loadcast_duration
from .ktm import DEFAULT_GROUP, DEFAULT_PHRASE, DEFAULT_PORT, KtmListener
from .mission import MissionFile, PathLike, ProcessConfig
from .moostime import MAX_TIME_WARP

log = logging.getLogger(__name__)

DEFAULT_APP_TICK = 5.0
MAX_APP_TICK = 100.0
DEFAULT_COMMS_TICK = 5
MAX_COMMS_TICK = 200
STATUS_PERIOD = 2.0  # MOOS seconds between <NAME>_STATUS posts
CONNECT_WAIT = 5.0  # real seconds CMOOSApp waits for the DB before OnStartUp
TERM_REPORT_INTERVAL = 0.5  # real seconds between appcasts, as AppCastingMOOSApp
# MOOS seconds a LOADCAST_REQ keeps <NAME>_ITER_GAP/_ITER_LEN coming (its duration=, if given,
# up to the APPCAST_REQ cap); without requests they are not posted, as in AppCastingMOOSApp
LOADCAST_DURATION = 10.0
_PLAIN_NAME = re.compile(r"^[A-Za-z0-9_]+$")


class Var(NamedTuple):
    """A MOOS variable an app subscribes to or publishes, for ``--interface``."""

    name: str
    description: str


class Setting(NamedTuple):
    """A ProcessConfig parameter the app reads, with an example value for ``--example``."""

    name: str
    example: str
    description: str


# block parameters the base itself reads; never "unhandled"
BASE_SETTINGS = (
    Setting("AppTick", "4", "Iterate and mail rate in Hz (MOOS time); <= 0 runs flat out"),
    Setting("CommsTick", "4", "Comms rate in Hz (unused by asynchronous clients)"),
    Setting("ktm", "false", "true: exit when ktm's multicast self-exit request names this app"),
)
_QUIET_SETTINGS = {"MAXAPPTICK", "ITERATEMODE", "TERM_REPORT_INTERVAL", "MAX_APPCAST_EVENTS",
                   "APP_LOGGING", "DEPRECATED_OK", "SORTMAILBYTIME", "CATCHCOMMANDMESSAGES",
                   "USEMOOSCOMMS", "DEBUG"}


_MEMORY_CACHE: List[Any] = [-1e300, {}]  # (monotonic time read, values): one read a second per process
MEMORY_READ_PERIOD = 1.0


def mail_value(msg: Any) -> Union[float, str]:
    """A mail message's value: the double of a DOUBLE, else the string (BINARY included)."""
    return msg.double() if msg.is_double() else msg.string()


def _memory_kb() -> Dict[str, int]:
    """Resident and peak memory from /proc (Linux); empty elsewhere.

    Read at most once a real second per process: every app of a community running as threads in
    one process (``splash mission game``) posts a status every 2 MOOS s, and /proc/self/status of a
    process with many threads is not cheap.
    """
    now = time.monotonic()
    if now - _MEMORY_CACHE[0] < MEMORY_READ_PERIOD:
        return _MEMORY_CACHE[1]
    found = {}
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith(("VmRSS:", "VmHWM:")):
                    found[line[:5]] = int(line.split()[1])
    except (OSError, ValueError, IndexError):
        found = {}
    _MEMORY_CACHE[0], _MEMORY_CACHE[1] = now, found
    return found


class MOOSApp:
    """Base of our MOOS apps; see the module docstring for the hooks and what the base posts.

    Constructor arguments override the mission file, which overrides the class defaults, as the
    command line does for CMOOSApp. ``mission`` is a :class:`MissionFile`, a path, or None (run
    on defaults). ``ktm`` is None (obey the block's ``ktm`` setting), False, True, or a dict of
    :class:`KtmListener` arguments (``interface``, ``group``, ``port``, ``phrase``).
    """

    app_name = "pMOOSApp"
    summary = "A MOOS app."
    settings: Sequence[Setting] = ()
    subscribes: Sequence[Var] = ()
    publishes: Sequence[Var] = ()
    default_app_tick = DEFAULT_APP_TICK
    default_comms_tick = DEFAULT_COMMS_TICK

    def __init__(self, mission: Union[MissionFile, PathLike, None] = None,
                 moos_name: Optional[str] = None, host: Optional[str] = None,
                 port: Optional[int] = None, app_tick: Optional[float] = None,
                 comms_tick: Optional[int] = None, time_warp: Optional[float] = None,
                 ktm: Union[bool, Dict[str, Any], None] = None, pymoos: Any = None,
                 quit_on_iterate_fail: bool = False) -> None:
        if mission is not None and not isinstance(mission, MissionFile):
            mission = MissionFile.read(mission)
        self.mission = mission
        self.moos_name = moos_name or self.app_name
        self.appcast = AppCast(proc=self.moos_name)
        has_block = mission is not None and mission.has_process_config(self.moos_name)
        self.config = mission.process_config(self.moos_name) if has_block \
            else ProcessConfig(self.moos_name, 0)
        if mission is None:
            self.report_config_warning("No mission file: running on defaults")
        elif not has_block:
            self.report_config_warning("No mission config block found for " + self.moos_name)
        for problem in mission.problems if mission is not None else ():
            self.report_config_warning(str(problem))
        self.host = host or self._global("ServerHost") or "localhost"
        raw_port = port if port is not None else self._number("ServerPort", 9000)
        if raw_port != int(raw_port):  # 9000.5 is a typo, not port 9000
            raise ValueError("%s: ServerPort %s is not a whole number" % (self._origin(port), raw_port))
        self.port = int(raw_port)
        if not 0 < self.port <= 65535:  # else the client retries a port it can never reach
            raise ValueError("%s: ServerPort %d outside [1, 65535]" % (self._origin(port), self.port))
        self.time_warp = float(time_warp if time_warp is not None
                               else self._number("MOOSTimeWarp", 1.0))
        if not 0 < self.time_warp <= MAX_TIME_WARP:  # said now, not as a traceback from run()
            raise ValueError("%s: MOOSTimeWarp %g outside (0, %g]"
                             % (self._origin(time_warp), self.time_warp, MAX_TIME_WARP))
        self.sort_mail = self.config.get_bool("SortMailByTime", True)
        if self.config.get("IterateMode", "0").strip() not in ("", "0"):
            self.report_config_warning("IterateMode %s not supported; iterating at AppTick (0)"
                                       % self.config.get("IterateMode"))
        self.app_tick = self._tick(app_tick, "AppTick", self.default_app_tick, MAX_APP_TICK)
        self.comms_tick = int(self._tick(comms_tick, "CommsTick", self.default_comms_tick,
                                         MAX_COMMS_TICK))
        self.community = self._global("Community") or ""
        self.appcast.node = self.community
        self.quit_on_iterate_fail = quit_on_iterate_fail
        if ktm is None:
            ktm = self.config.get_bool("ktm")
        self._ktm_options: Optional[Dict[str, Any]] = (dict(ktm) if isinstance(ktm, dict)
                                                        else {} if ktm else None)
        self._pymoos = pymoos
        self.comms: Any = None
        self.iteration = 0
        self.start_time = 0.0
        self.curr_time = 0.0
        self._inbox: Deque[Any] = deque()
        self._quit = threading.Event()
        self._requests = AppCastRequests(self.community, self.moos_name)
        self._term_report_interval = TERM_REPORT_INTERVAL
        self._new_config_warning = bool(self.appcast.config_warnings)
        self._new_run_warning = False
        self._last_appcast = -1e300
        self._last_status = -1e300
        self._last_iterate: Optional[float] = None
        self._loadcast_until = -1e300  # MOOS time the last LOADCAST_REQ stops being live
        self._cpu_mark = (time.monotonic(), time.process_time())
        self.ktm_listener: Optional[KtmListener] = None
        self._check_settings()

    # -- configuration ------------------------------------------------------------------------

    def _global(self, name: str) -> Optional[str]:
        return self.mission.value(name) if self.mission is not None else None

    def _origin(self, given: Any) -> str:
        """Where a setting came from, for errors: an argument (the command line's) or the mission."""
        return "command line" if given is not None or self.mission is None else self.mission.source

    def _number(self, name: str, default: float) -> float:
        if self.mission is None or not self.mission.value(name):
            return default
        text = self.mission.value(name)
        try:
            return float(text)
        except ValueError:
            raise ValueError("%s: %s = %r is not a number"
                             % (self.mission.source, name, text)) from None

    def _tick(self, given: Optional[float], key: str, default: float, cap: float) -> float:
        try:
            tick = float(given) if given is not None else self.config.get_float(key, default)
        except ValueError as exc:
            self.report_config_warning(str(exc))
            tick = default
        if tick > cap:
            self.report_config_warning("%s %g above the maximum; using %g" % (key, tick, cap))
            tick = cap
        return tick

    def _check_settings(self) -> None:
        known = {s.name.upper() for s in tuple(self.settings) + BASE_SETTINGS} | _QUIET_SETTINGS
        for param in self.config.params:
            if param.key.upper() not in known:
                self.report_config_warning("Unhandled config line: %s = %s"
                                           % (param.key, param.value))

    # -- hooks for subclasses -----------------------------------------------------------------

    def on_startup(self) -> bool:
        """Read ``self.config``; return False to refuse to start."""
        return True

    def on_connect(self) -> None:
        """Register for mail; by default every plain-named variable in ``subscribes``."""
        for var in self.subscribes:
            if _PLAIN_NAME.match(var.name):
                self.register(var.name)

    def on_new_mail(self, mail: List[Any]) -> bool:
        """Handle this tick's mail (pymoos ``moos_msg`` objects, oldest first)."""
        return True

    def iterate(self) -> bool:
        """Do one AppTick's work."""
        return True

    def build_report(self) -> str:
        """The body of the appcast; the base adds warnings and events."""
        return ""

    def on_shutdown(self) -> None:
        """Last words before the comms close (post a safe action here)."""

    # -- services -----------------------------------------------------------------------------

    def moos_time(self) -> float:
        return self._client_module().time()

    @property
    def connected(self) -> bool:
        return self.comms is not None and self.comms.is_connected()

    def notify(self, name: str, value: Union[str, float], when: float = -1,
               aux: Optional[str] = None) -> bool:
        """Publish a string or number (``when`` -1: now); False if not connected, value unsent."""
        if self.comms is None:
            return False
        if isinstance(value, bool):
            value = "true" if value else "false"
        if aux is None:
            return bool(self.comms.notify(name, value, when))
        return bool(self.comms.notify(name, value, aux, when))

    def notify_binary(self, name: str, data: bytes, when: float = -1) -> bool:
        return self.comms is not None and bool(self.comms.notify_binary(name, data, when))

    def register(self, name: str, interval: float = 0.0) -> bool:
        return self.comms is not None and bool(self.comms.register(name, interval))

    def register_wildcard(self, var_pattern: str, app_pattern: str = "*",
                          interval: float = 0.0) -> bool:
        return self.comms is not None and bool(
            self.comms.register(var_pattern, app_pattern, interval))

    def report_event(self, text: str) -> None:
        self.appcast.event(text, self.curr_time - self.start_time if self.start_time else None)

    def report_config_warning(self, text: str) -> None:
        self.appcast.config_warning(text)
        self._new_config_warning = True
        log.warning("%s: %s", self.moos_name, text)

    def report_run_warning(self, text: str) -> None:
        self.appcast.run_warning(text)
        self._new_run_warning = True

    def retract_run_warning(self, text: str) -> None:
        if self.appcast.retract_run_warning(text):
            self._new_run_warning = True

    def stop(self) -> None:
        """Ask the app to finish its current tick and exit (thread- and signal-safe)."""
        self._quit.set()

    # -- the MOOS loop ------------------------------------------------------------------------

    def _client_module(self) -> Any:
        if self._pymoos is None:
            from . import load_pymoos
            self._pymoos = load_pymoos()
        return self._pymoos

    def _on_connect_callback(self) -> bool:
        try:
            self.register("APPCAST_REQ")
            self.register("LOADCAST_REQ")
            self.register("TERM_REPORT_INTERVAL")
            self.on_connect()
        except Exception:  # noqa: BLE001 - a callback must not take the comms thread down
            log.exception("%s: on_connect failed", self.moos_name)
            self.report_run_warning("on_connect raised; see the log")
        return True

    def _on_mail_callback(self) -> bool:
        # taken off the client at once: real pymoos purges an inbox that exceeds 2048 messages
        self._inbox.extend(self.comms.fetch())
        return True

    def _take_mail(self) -> List[Any]:
        mail = []
        while self._inbox:
            mail.append(self._inbox.popleft())
        if self.sort_mail:
            mail.sort(key=lambda m: m.time())
        user_mail = []
        for msg in mail:
            key = msg.key()
            if key == "APPCAST_REQ":
                self._requests.node = self.community
                self._requests.handle(msg.string(), self.curr_time)
            elif key == "LOADCAST_REQ":
                self._loadcast_until = self.curr_time + loadcast_duration(msg.string(), LOADCAST_DURATION)
            elif key == "TERM_REPORT_INTERVAL":
                self._term_report_interval = max(0.4, msg.double())
            else:
                user_mail.append(msg)
        return user_mail

    def status_string(self) -> str:
        """The ``<NAME>_STATUS`` value, formatted as CMOOSApp formats it."""
        now_wall, now_cpu = time.monotonic(), time.process_time()
        wall, cpu = now_wall - self._cpu_mark[0], now_cpu - self._cpu_mark[1]
        self._cpu_mark = (now_wall, now_cpu)
        parts = ["AppErrorFlag=false", "Uptime=%.6g" % (self.moos_time() - self.start_time),
                 "cpuload=%.4g" % (100.0 * cpu / wall if wall > 0 else 0.0)]
        memory = _memory_kb()
        if memory:
            parts.append("memory_kb=%d" % memory.get("VmRSS", 0))
            parts.append("memory_max_kb=%.4g" % memory.get("VmHWM", 0))
        parts.append("MOOSName=" + self.moos_name)
        published = "".join(name + "," for name in sorted(self.comms.get_published()))
        registered = "".join(name + "," for name in sorted(self.comms.get_registered()))
        parts.append('Publishing="%s"' % published)
        parts.append('Subscribing="%s"' % registered)
        return ",".join(parts)

    @property
    def loadcast_live(self) -> bool:
        """True while a LOADCAST_REQ asks for ``<NAME>_ITER_GAP``/``_ITER_LEN``."""
        return self.curr_time < self._loadcast_until

    def _post_status(self) -> None:
        if abs(self.curr_time - self._last_status) > STATUS_PERIOD:
            self._last_status = self.curr_time
            self.notify(self.moos_name.upper() + "_STATUS", self.status_string())

    def _post_report(self, iterate_started: float) -> None:
        name = self.moos_name.upper()
        if self.app_tick > 0 and self.loadcast_live:
            self.notify(name + "_ITER_LEN", (self.moos_time() - iterate_started) * self.app_tick)
        real_elapsed = (self.curr_time - self._last_appcast) / self.time_warp
        if real_elapsed < self._term_report_interval:
            return
        if not (self.iteration < 2 or self._new_config_warning
                or self._requests.wanted(self.curr_time, self._new_run_warning)):
            return
        self.appcast.iteration = self.iteration
        self.appcast.messages = self.build_report()
        self.notify("APPCAST", self.appcast.to_string())
        self._last_appcast = self.curr_time
        self._new_config_warning = self._new_run_warning = False

    def _tick_once(self) -> bool:
        """One pass of CMOOSApp's DoRunWork: mail, status, iterate, report."""
        self.curr_time = self.moos_time()
        mail = self._take_mail()
        if mail:
            self.on_new_mail(mail)
        if not self.connected:
            return True
        self._post_status()
        self.iteration += 1
        if self._last_iterate is not None and self.app_tick > 0 and self.loadcast_live:
            self.notify(self.moos_name.upper() + "_ITER_GAP",
                        (self.curr_time - self._last_iterate) * self.app_tick)
        self._last_iterate = self.curr_time
        started = self.moos_time()
        ok = self.iterate()
        self._post_report(started)
        return bool(ok) or not self.quit_on_iterate_fail

    def run(self) -> int:
        """Connect, start up and iterate until :meth:`stop`, ktm or a failed iterate; 0 if clean."""
        client = self._client_module()
        if self.time_warp != client.get_moos_timewarp() and not client.set_moos_timewarp(
                self.time_warp):
            raise ValueError("MOOSTimeWarp %g outside (0, 400]" % self.time_warp)
        self.comms = client.comms()
        self.comms.set_on_connect_callback(self._on_connect_callback)
        self.comms.set_on_mail_callback(self._on_mail_callback)
        self.comms.run(self.host, self.port, self.moos_name)
        deadline = time.monotonic() + CONNECT_WAIT
        while not self.connected and time.monotonic() < deadline and not self._quit.is_set():
            time.sleep(0.05)
        if not self.community:
            self.community = self.appcast.node = self.comms.get_community_name()
        try:
            if self._ktm_options is not None:
                self.ktm_listener = KtmListener(self.moos_name, self.stop, **self._ktm_options)
                self.ktm_listener.start()
            self.start_time = self.curr_time = self.moos_time()
            if not self.on_startup():
                log.error("%s: on_startup returned false; quitting", self.moos_name)
                return 1
            period = 1.0 / self.app_tick if self.app_tick > 0 else 0.0
            last = time.monotonic() - period
            while not self._quit.is_set():
                pause = period / self.time_warp - (time.monotonic() - last)
                if pause > 0 and self._quit.wait(pause):
                    break
                last = time.monotonic()
                if not self._tick_once():
                    log.error("%s: iterate failed; quitting as asked", self.moos_name)
                    return 1
            return 0
        finally:
            try:
                self.on_shutdown()
            finally:
                if self.ktm_listener is not None:
                    self.ktm_listener.stop()
                self.comms.close(True)

    # -- self-description and the command line ------------------------------------------------

    @classmethod
    def example(cls, moos_name: Optional[str] = None) -> str:
        """A ready ProcessConfig block (``--example``)."""
        lines = ["ProcessConfig = %s" % (moos_name or cls.app_name), "{"]
        base = [s._replace(example=("%g" % cls.default_app_tick) if s.name == "AppTick" else
                           ("%d" % cls.default_comms_tick) if s.name == "CommsTick" else s.example)
                for s in BASE_SETTINGS]
        for setting in base + list(cls.settings):
            lines.append("  // " + setting.description)
            lines.append("  %s = %s" % (setting.name, setting.example))
        lines.append("}")
        return "\n".join(lines)

    @classmethod
    def interface(cls) -> str:
        """What the app subscribes to and publishes (``--interface``)."""
        name = cls.app_name.upper()
        publishes = list(cls.publishes) + [
            Var(name + "_STATUS", "process status every 2 s (uptime, cpu, memory, pubs/subs)"),
            Var("APPCAST", "status report for uMAC/pMarineViewer, when requested"),
            Var(name + "_ITER_GAP", "time between iterations over the nominal period, while a "
                                    "LOADCAST_REQ is live"),
            Var(name + "_ITER_LEN", "time spent in an iteration over the nominal period, while "
                                    "a LOADCAST_REQ is live")]
        subscribes = list(cls.subscribes) + [
            Var("APPCAST_REQ", "appcast requests from uMAC/pMarineViewer"),
            Var("LOADCAST_REQ", "load report requests from uLoadWatch (duration=<s>, default "
                                "%g s)" % LOADCAST_DURATION),
            Var("TERM_REPORT_INTERVAL", "minimum real seconds between appcasts")]
        width = max(len(v.name) for v in publishes + subscribes) + 2
        out = ["%s interface" % cls.app_name, "", "SUBSCRIPTIONS:"]
        out += ["  %s%s" % (v.name.ljust(width), v.description) for v in subscribes]
        out += ["", "PUBLICATIONS:"]
        out += ["  %s%s" % (v.name.ljust(width), v.description) for v in publishes]
        return "\n".join(out)

    @classmethod
    def command(cls) -> click.Command:
        """A click command that runs the app the way pAntler launches MOOS apps."""

        def callback(mission: Optional[str], moos_name_arg: Optional[str], example: bool,
                     interface: bool, moos_name: Optional[str], moos_host: Optional[str],
                     moos_port: Optional[int], moos_app_tick: Optional[float],
                     moos_comms_tick: Optional[int], moos_time_warp: Optional[float],
                     listen_ktm: bool, ktm_interface: str, moos_suicide_phrase: str,
                     moos_suicide_disable: bool, moos_quit_on_iterate_fail: bool) -> None:
            name = moos_name or moos_name_arg
            if example:
                click.echo(cls.example(name))
                return
            if interface:
                click.echo(cls.interface())
                return
            ktm: Union[bool, Dict[str, Any], None] = None
            if moos_suicide_disable:
                ktm = False
            elif listen_ktm:
                ktm = {"interface": ktm_interface, "phrase": moos_suicide_phrase}
            try:
                app = cls(mission, moos_name=name, host=moos_host, port=moos_port,
                          app_tick=moos_app_tick, comms_tick=moos_comms_tick,
                          time_warp=moos_time_warp, ktm=ktm,
                          quit_on_iterate_fail=moos_quit_on_iterate_fail)
            except Exception as exc:  # MissionError, bad numbers: say what, not a traceback
                raise click.ClickException(str(exc))
            sys.exit(cls._run_with_signals(app))

        params = [
            click.Argument(["mission"], required=False, type=click.Path(dir_okay=False)),
            click.Argument(["moos_name_arg"], required=False, metavar="[MOOSNAME]"),
            click.Option(["--example", "-e", "--moos_print_example"], is_flag=True,
                         help="Print a ready ProcessConfig block and exit."),
            click.Option(["--interface", "-i", "--moos_print_interface"], is_flag=True,
                         help="Print what the app subscribes to and publishes, and exit."),
            click.Option(["--moos_name"], help="Name to connect to the MOOSDB with."),
            click.Option(["--moos_host"], help="MOOSDB host (default: ServerHost, localhost)."),
            click.Option(["--moos_port"], type=int, help="MOOSDB port (default: ServerPort, 9000)."),
            click.Option(["--moos_app_tick"], type=float, help="AppTick in Hz."),
            click.Option(["--moos_comms_tick"], type=int, help="CommsTick in Hz."),
            click.Option(["--moos_time_warp"], type=float, help="Time warp (default: MOOSTimeWarp)."),
            click.Option(["--ktm", "listen_ktm"], is_flag=True,
                         help="Exit when ktm's multicast self-exit request names this app."),
            click.Option(["--ktm_interface"], default="0.0.0.0", show_default=True,
                         help="Local address to hear ktm on."),
            click.Option(["--moos_suicide_phrase"], default=DEFAULT_PHRASE,
                         help="ktm pass phrase."),
            click.Option(["--moos_suicide_disable"], is_flag=True,
                         help="Never listen for ktm (what pAntler's NoSuicide passes)."),
            click.Option(["--moos_quit_on_iterate_fail"], is_flag=True,
                         help="Exit when iterate returns false."),
        ]
        help_text = ("%s\n\nRuns as a MOOS app: `%s [MISSION] [MOOSNAME]`, as pAntler launches it; "
                     "command-line values beat the mission file. --example prints a ready "
                     "ProcessConfig block, --interface the variables it reads and writes. Only "
                     "with --ktm (or ktm = true in its block) does it hear ktm, on %s:%d."
                     % (cls.summary, cls.app_name, DEFAULT_GROUP, DEFAULT_PORT))
        return click.Command(cls.app_name, callback=callback, params=params, help=help_text,
                             context_settings={"help_option_names": ["-h", "--help"]})

    @staticmethod
    def _run_with_signals(app: "MOOSApp") -> int:
        def handler(signum: int, frame: Any) -> None:
            app.stop()

        previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
        try:
            return app.run()
        finally:
            for sig, old in previous.items():
                signal.signal(sig, old)

    @classmethod
    def main(cls, argv: Optional[Sequence[str]] = None) -> None:
        """Console-script entry point: ``cls.command()`` on ``sys.argv``."""
        cls.command().main(args=list(argv) if argv is not None else None,
                           prog_name=os.path.basename(sys.argv[0]) or cls.app_name)
