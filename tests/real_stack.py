"""The real C++ MOOS-IvP stack for tests that run against it (never a dependency): what is missing,
the real pymoos of its venv, and running a test driver inside a private network namespace.

The stack is the launcher's (:func:`moos_missions.launch.realmoos.locate`: ``REAL_MOOS=DIR`` or
PATH; ``make test`` sets REAL_MOOS to a ``real_moos`` build beside the checkout when there is one).
Every real MOOS process joins UDP multicast and the games use fixed ports, so drivers run in a
namespace of their own (:mod:`moos_missions.launch.netns`), loopback only.
"""
import os
import pathlib
import signal
import subprocess
import sys
import sysconfig
from typing import List, Optional, Sequence

from moos_missions.launch import netns
from moos_missions.launch.antler import session_members
from moos_missions.launch.realmoos import RLAGENT_LIBRARY, locate

ROOT = pathlib.Path(__file__).resolve().parents[1]
PYTHON = sys.executable


def missing(*apps: str) -> str:
    """'' when the real stack has every app (BHV_RLAgent is not asked for here), else why not."""
    real = locate()
    gone = [a for a in real.missing(apps) if a != RLAGENT_LIBRARY]
    if gone:
        return "the real MOOS-IvP stack lacks %s (%s; set REAL_MOOS=DIR or put it on PATH)" % (
            ", ".join(gone), real.origin)
    return ""


def real_pymoos_site() -> Optional[pathlib.Path]:
    """The site-packages of ``$REAL_MOOS/venv`` holding a pymoos built for this Python, or None."""
    root = os.environ.get("REAL_MOOS", "").strip()
    if not root:
        return None
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    for site in sorted(pathlib.Path(root).glob("venv/lib/python*/site-packages")):
        if list(site.glob("pymoos*" + suffix)):
            return site
    return None


def netns_missing() -> str:
    """'' when a private network namespace can be made here, else why not."""
    try:
        subprocess.run(netns.wrap(["true"]), check=True, capture_output=True, timeout=20)
    except (netns.NetnsError, subprocess.SubprocessError, OSError) as exc:
        return "no private network namespace here (unshare -n): %s" % exc
    return ""


def run_in_netns(argv: Sequence[str], timeout: float) -> subprocess.CompletedProcess:
    """Run ``argv`` (a test driver that calls netns.loopback_up()) in a namespace of its own, with the
    real stack's environment; on timeout its whole session is killed, so nothing outlives the test."""
    env = locate().environment(netns.environment())
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    proc = subprocess.Popen(netns.wrap(list(argv)), cwd=str(ROOT), env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        for pid in [proc.pid] + session_members(proc.pid):  # the driver, every pAntler and app
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        out, err = proc.communicate()
        raise AssertionError("%s did not finish in %g s: %s" % (" ".join(argv), timeout, err[-2000:]))
    return subprocess.CompletedProcess(list(argv), proc.returncode, out, err)


def last_json(proc: subprocess.CompletedProcess) -> dict:
    import json
    lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
    assert proc.returncode == 0 and lines, "exit %s: %s" % (proc.returncode, proc.stderr[-3000:])
    return json.loads(lines[-1])


def driver(module: str, *args: str) -> List[str]:
    return [PYTHON, "-m", module] + list(args)
