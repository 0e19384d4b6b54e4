"""A whole game in a private network namespace: the parent re-runs it here under ``unshare -n``.

The child brings loopback up, plays the game with ``netns`` off, and speaks one JSON object a line
on stdout: ``{"progress": t}`` while it plays, then ``{"result": {...}}`` or ``{"error": "..."}``.
It runs in a session of its own, so a Ctrl-C reaches only the parent, which passes one SIGINT on
and waits for the child to stop every community (then kills what is left of its group, and of every
pAntler session the child registered in the file ``SPLASH_ANTLER_SESSIONS`` names). A child whose
parent is gone stops its game.
"""
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from typing import Any, Callable, Dict, List, Optional

from moos_missions.launch import netns
from moos_missions.launch.antler import SESSIONS_VAR, kill_registered

STOP_GRACE = 60.0   # wall s the child gets to stop every community after a Ctrl-C


def run_in_netns(kwargs: Dict[str, Any], progress: Optional[Callable[[float], None]] = None) -> Dict[str, Any]:
    argv = netns.wrap([sys.executable, "-m", "moos_missions.missions.netns_child", json.dumps(kwargs)])
    registry = tempfile.NamedTemporaryFile("w", prefix="splash_sessions_", suffix=".txt", delete=False)
    registry.close()
    env = dict(netns.environment(), **{SESSIONS_VAR: registry.name})
    try:
        return _run_child(argv, env, progress)
    finally:
        kill_registered(registry.name)


def _run_child(argv: List[str], env: Dict[str, str], progress: Optional[Callable[[float], None]]) -> Dict[str, Any]:
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                            start_new_session=True, text=True)
    errors = []
    drain = threading.Thread(target=lambda: errors.extend(proc.stderr), daemon=True)
    drain.start()
    result: Optional[Dict[str, Any]] = None
    failure = ""
    try:
        for line in proc.stdout:
            try:
                msg = json.loads(line)
            except ValueError:
                continue
            if "progress" in msg and progress is not None:
                progress(float(msg["progress"]))
            elif "result" in msg:
                result = msg["result"]
            elif "error" in msg:
                failure = msg["error"]
        proc.wait()
    except BaseException:
        _stop(proc)
        raise
    drain.join(2.0)
    if result is not None:
        return result
    if failure:
        raise RuntimeError(failure)
    tail = "".join(errors[-8:]).strip()
    raise RuntimeError("--netns: the game in a private network namespace failed (exit %s)%s"
                       % (proc.returncode, ": " + tail if tail else ""))


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGINT)
            proc.wait(STOP_GRACE)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


def _say(**msg: Any) -> None:
    sys.stdout.write(json.dumps(msg) + "\n")
    sys.stdout.flush()


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(1.0)
        if os.getppid() != parent:
            os.kill(os.getpid(), signal.SIGINT)
            return


def main(argv: Any = None) -> int:
    args = json.loads((argv or sys.argv[1:])[0])
    netns.loopback_up()
    threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True).start()
    # the parent's SIGINT is how it stops us, even where we were started with SIGINT ignored
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    from moos_missions.missions.game import run_game
    last = [0.0]

    def progress(t: float) -> None:
        if t - last[0] >= 1.0 or t == 0.0:
            last[0] = t
            _say(progress=t)

    try:
        _say(result=run_game(progress=progress, netns=False, **args))
        return 0
    except KeyboardInterrupt:
        _say(error="interrupted")
        return 130
    except Exception as exc:  # noqa: BLE001 - said to the parent, which raises it
        _say(error="%s" % exc)
        return 1


if __name__ == "__main__":
    sys.exit(main())
