"""One community under the real pAntler, as a session of processes we can always take down.

pAntler stops its children on SIGINT; a MOOSDB or app that inherited SIGINT as ignored (started from
a non-interactive shell) does not, and pHelmIvP can hang on the way out. pAntler also puts every
child in a process group of its own (its "gentle kill"), so a process group is not the unit: each
pAntler starts in a *session* of its own, with SIGINT/SIGTERM back at their defaults, and
:meth:`Antler.stop` escalates over every process of that session: SIGINT to pAntler (its clean
stop), then SIGTERM, then SIGKILL to all of them. Nothing it started outlives it.
"""
import os
import signal
import subprocess
import time
from typing import IO, Dict, List, Optional


SESSIONS_VAR = "SPLASH_ANTLER_SESSIONS"   # a file: every Antler started appends its session id to it


def kill_registered(registry: str) -> None:
    """SIGKILL what is left of every pAntler session listed in ``registry`` (then remove it): the
    last word of a parent whose child - a --netns game, a test driver - died before stopping them."""
    try:
        with open(registry) as f:
            sessions = [int(line) for line in f if line.strip().isdigit()]
        os.unlink(registry)
    except OSError:
        return
    for sid in sessions:
        for pid in session_members(sid):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def _own_session() -> None:  # runs in the child between fork and exec
    os.setsid()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_DFL)


def session_members(sid: int) -> List[int]:
    """Live PIDs of session ``sid`` (from /proc; empty where /proc is absent)."""
    members = []
    try:
        names = os.listdir("/proc")
    except OSError:
        return members
    for name in names:
        if not name.isdigit():
            continue
        try:
            with open("/proc/%s/stat" % name) as f:
                fields = f.read().rsplit(")", 1)[1].split()
            if int(fields[3]) == sid and fields[0] != "Z":
                members.append(int(name))
        except (OSError, IndexError, ValueError):
            continue
    return members


class Antler:
    """``pAntler MISSION`` in its own session; ``stop`` is idempotent and always leaves no process."""

    def __init__(self, mission: str, env: Optional[Dict[str, str]] = None, cwd: Optional[str] = None,
                 log: Optional[str] = None) -> None:
        self.mission = os.path.abspath(mission)
        self.env = env
        self.cwd = cwd or os.path.dirname(self.mission)
        self.log = log
        self.proc: Optional[subprocess.Popen] = None
        self._log_file: Optional[IO] = None

    def start(self) -> "Antler":
        out = None
        if self.log:
            self._log_file = open(self.log, "ab")
            out = self._log_file
        self.proc = subprocess.Popen(["pAntler", self.mission], cwd=self.cwd, env=self.env, stdin=subprocess.DEVNULL,
                                     stdout=out, stderr=subprocess.STDOUT if out else None,
                                     preexec_fn=_own_session)
        registry = os.environ.get(SESSIONS_VAR)
        if registry:
            with open(registry, "a") as f:
                f.write("%d\n" % self.proc.pid)
        return self

    @property
    def pid(self) -> Optional[int]:
        return self.proc.pid if self.proc else None

    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def wait(self, timeout: Optional[float] = None) -> int:
        assert self.proc is not None
        return self.proc.wait(timeout)

    def members(self) -> List[int]:
        return session_members(self.proc.pid) if self.proc else []

    def find(self, program: str) -> Optional[int]:
        """PID of the child running ``program`` (its argv[0] basename), or None."""
        for pid in self.members():
            try:
                with open("/proc/%d/cmdline" % pid, "rb") as f:
                    argv = f.read().split(b"\0")
            except OSError:
                continue
            names = [os.path.basename(a.decode(errors="replace")) for a in argv[:2]]
            if program in names and pid != self.proc.pid:
                return pid
        return None

    def stop(self, grace: float = 5.0) -> None:
        """SIGINT to pAntler, then SIGTERM, then SIGKILL to every process of its session, until none is left."""
        stop_all([self], grace)

    def _finish(self) -> None:
        try:
            self.proc.wait(1.0)
        except subprocess.TimeoutExpired:
            pass
        if self._log_file is not None:
            self._log_file.close()
            self._log_file = None


def stop_all(antlers: List[Antler], grace: float = 5.0) -> None:
    """Stop several communities at once (one escalation for all, not one after another):
    SIGINT to each pAntler, ``grace`` s; SIGTERM to every process left in their sessions, 3 s;
    SIGKILL, 3 s. At most about ``grace`` + 6 s, however many communities."""
    live = [a for a in antlers if a.proc is not None]
    for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
        pending = [a for a in live if a.proc.poll() is None or session_members(a.proc.pid)]
        if not pending:
            break
        for a in pending:
            for pid in ([a.proc.pid] if sig == signal.SIGINT else session_members(a.proc.pid)):
                try:
                    os.kill(pid, sig)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline:
            if all(a.proc.poll() is not None and not session_members(a.proc.pid) for a in pending):
                break
            time.sleep(0.05)
    for a in live:
        a._finish()
