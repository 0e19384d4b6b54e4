"""Where the real C++ MOOS-IvP stack is, for the tests that run against it (never a dependency).

Found, in this order: ``REAL_MOOS=DIR`` (a build_real_moos.sh output: ``DIR/bin``, ``DIR/behaviors``,
``DIR/venv``), MOOSDB on PATH (its folder's parent), or a ``real_moos`` folder beside the checkout
(or beside the folder holding it, for a worktree). Tests skip with the reason when it is absent.
Every real MOOS process joins UDP multicast, so tests run them in a private network namespace
(:func:`netns_prefix`), loopback only.
"""
import os
import pathlib
import shutil
import subprocess
import sys
import sysconfig
from typing import List, Optional

ROOT = pathlib.Path(__file__).resolve().parents[1]


def real_moos_dir() -> Optional[pathlib.Path]:
    """The real stack's folder (with ``bin/MOOSDB``), or None."""
    env = os.environ.get("REAL_MOOS")
    candidates = [pathlib.Path(env)] if env else []
    on_path = shutil.which("MOOSDB")
    if on_path:
        candidates.append(pathlib.Path(on_path).resolve().parent.parent)
    candidates += [ROOT.parent / "real_moos", ROOT.parent.parent / "real_moos"]
    for folder in candidates:
        if (folder / "bin" / "MOOSDB").is_file():
            return folder
    return None


def binary(name: str) -> Optional[str]:
    folder = real_moos_dir()
    path = folder / "bin" / name if folder else None
    return str(path) if path is not None and path.is_file() else None


def real_pymoos_site() -> Optional[pathlib.Path]:
    """The site-packages of the build's venv holding a pymoos for this Python, or None."""
    folder = real_moos_dir()
    if folder is None:
        return None
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    for site in sorted((folder / "venv").glob("lib/python*/site-packages")):
        if list(site.glob("pymoos*" + suffix)):
            return site
    return None


def missing(*names: str) -> str:
    """'' when every binary is there, else the skip reason naming what is missing."""
    folder = real_moos_dir()
    if folder is None:
        return ("no real MOOS-IvP build (set REAL_MOOS=DIR, put MOOSDB on PATH, or build ../real_moos "
                "with build_real_moos.sh)")
    absent = [n for n in names if binary(n) is None]
    return "%s lacks %s" % (folder / "bin", ", ".join(absent)) if absent else ""


def netns_ok() -> bool:
    """Whether this process may make a private network namespace (root, or user namespaces)."""
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return False
    probe = subprocess.run(["unshare", "-n", "ip", "link", "set", "lo", "up"], capture_output=True)
    return probe.returncode == 0


def netns_prefix() -> List[str]:
    """The argv prefix that runs a shell script in a fresh network namespace with loopback up."""
    return ["unshare", "-n", "bash", "-c"]


def env() -> dict:
    """This process's environment with the real stack's bin on PATH and its behaviours for the helm."""
    folder = real_moos_dir()
    out = dict(os.environ)
    if folder is not None:
        out["PATH"] = "%s%s%s" % (folder / "bin", os.pathsep, out.get("PATH", ""))
        out["IVP_BEHAVIOR_DIRS"] = str(folder / "behaviors")
    out["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in out.get("PYTHONPATH", "").split(os.pathsep) if p])
    return out


PYTHON = sys.executable
