"""The wheels of a boat bundle: our own, built from the checkout, and the core requirements' for each
target (platform x Python), fetched with pip's platform options and kept in a cache.

The core requirements are read from our wheel's metadata (the Requires-Dist lines without an extra),
so setup.cfg's ``install_requires`` is the only list. A target's download is cached under
``<cache>/<machine>-py<version>/`` with a ``resolved.json`` naming the wheels and their SHA-256; a
later bundle with the same requirements reuses them without asking the registry (``refresh`` asks again).
Our wheel goes to the boat without the shore-only packages (``SHORE_ONLY``).
"""
import base64
import email.parser
import glob
import hashlib
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from typing import Callable, Dict, List, NamedTuple, Optional, Sequence

from .manifest import file_sha256

# 64-bit Raspberry Pi OS (bullseye glibc 2.31, bookworm 2.36): wheels for glibc up to 2.28 install there
AARCH64_PLATFORMS = ("manylinux2014_aarch64", "manylinux_2_17_aarch64", "manylinux_2_28_aarch64")
PIP_REQUIREMENT = "pip"  # bundled too: install.sh bootstraps the venv's pip offline (Debian may lack ensurepip)
# our top-level packages no boat runs (`splash demo`, the whole mission on a laptop): the bundled wheel
# leaves out their files and their entry points
SHORE_ONLY = ("splash_demo",)


class BundleError(ValueError):
    """A bundle that cannot be made; the message names the option, file or requirement."""


class Target(NamedTuple):
    machine: str                   # platform.machine() of the boats it serves: aarch64, x86_64
    python: str                    # "3.9"
    platforms: Sequence[str] = ()  # pip --platform tags; () = this machine's

    @property
    def key(self) -> str:
        return "%s-py%s" % (self.machine, self.python)


def host_machine() -> str:
    return platform.machine().lower()


def host_python() -> str:
    return "%d.%d" % sys.version_info[:2]


def source_root() -> str:
    """The checkout our packages come from (where setup.cfg sits next to ``moos_missions``)."""
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    if not os.path.isfile(os.path.join(root, "setup.cfg")):
        raise BundleError("splash-moos is not installed from a source checkout (%s has no setup.cfg): "
                          "pass our wheel with --wheel FILE" % root)
    return root


def _pip(args: List[str], what: str) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, "-m", "pip", *args], capture_output=True, text=True)
    if proc.returncode != 0 and "No module named pip" in proc.stderr:
        raise BundleError("%s needs pip in this Python (%s)" % (what, sys.executable))
    return proc


def build_own_wheel(outdir: str) -> str:
    """Build splash-moos' wheel from the checkout into ``outdir``; its path."""
    root = source_root()
    isolation = ["--no-build-isolation"] if _has_setuptools() else []  # no registry needed to build
    tmp = os.path.join(outdir, ".build")
    proc = _pip(["wheel", "--no-deps", *isolation, "-q", "-w", tmp, root], "building our wheel")
    found = glob.glob(os.path.join(tmp, "splash_moos-*.whl"))
    if proc.returncode != 0 or len(found) != 1:
        raise BundleError("building the splash-moos wheel from %s failed:\n%s" % (root, proc.stderr[-2000:]))
    dest = os.path.join(outdir, os.path.basename(found[0]))
    shutil.move(found[0], dest)
    shutil.rmtree(tmp, ignore_errors=True)
    return dest


def strip_packages(wheel: str, packages: Sequence[str] = SHORE_ONLY) -> List[str]:
    """Rewrite ``wheel`` in place without the top-level ``packages``: their files, their entry points and
    their lines in top_level.txt and RECORD (the edited files' hashes recomputed); the files left out."""
    try:
        with zipfile.ZipFile(wheel) as zf:
            entries = [(info, zf.read(info)) for info in zf.infolist()]
    except (OSError, zipfile.BadZipFile) as exc:
        raise BundleError("%s: not a wheel (%s)" % (wheel, exc))
    dropped = {info.filename for info, _ in entries if info.filename.split("/")[0] in packages}
    if not dropped:
        return []
    owned = re.compile(r"[^=]+=\s*(%s)[.:\s]" % "|".join(map(re.escape, packages)))
    kept = []
    for info, data in entries:
        if info.filename in dropped:
            continue
        if re.match(r"[^/]+\.dist-info/entry_points\.txt$", info.filename):
            data = _without_lines(data, lambda line: owned.match(line) is not None)
        elif re.match(r"[^/]+\.dist-info/top_level\.txt$", info.filename):
            data = _without_lines(data, lambda line: line.strip() in packages)
        kept.append((info, data))
    contents = {info.filename: data for info, data in kept}
    record = next((name for name in contents if re.match(r"[^/]+\.dist-info/RECORD$", name)), None)
    if record is None:
        raise BundleError("%s: not a wheel (no RECORD)" % wheel)
    rows = []
    for row in contents[record].decode("utf-8").splitlines():
        name, digest, size = row.rsplit(",", 2)
        if name in dropped:
            continue
        if digest:   # every listed file but RECORD itself: its hash as it is now
            data = contents[name]
            digest = "sha256=" + base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode("ascii")
            size = str(len(data))
        rows.append(",".join((name, digest, size)))
    contents[record] = ("\n".join(rows) + "\n").encode("utf-8")
    tmp = wheel + ".partial"
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for info, _ in kept:
            zf.writestr(info, contents[info.filename])
    os.replace(tmp, wheel)
    return sorted(dropped)


def _without_lines(data: bytes, drop: Callable[[str], bool]) -> bytes:
    return "".join(line for line in data.decode("utf-8").splitlines(True) if not drop(line)).encode("utf-8")


def _has_setuptools() -> bool:
    try:
        import setuptools  # noqa: F401  (the build backend, for a build without network)
        return True
    except ImportError:
        return False


def wheel_metadata(wheel: str) -> Dict[str, object]:
    """Name, version and core requirements (Requires-Dist without an extra) of a wheel file."""
    try:
        with zipfile.ZipFile(wheel) as zf:
            meta_name = next(n for n in zf.namelist() if re.match(r"[^/]+\.dist-info/METADATA$", n))
            text = zf.read(meta_name).decode("utf-8")
    except (OSError, zipfile.BadZipFile, StopIteration) as exc:
        raise BundleError("%s: not a wheel (%s)" % (wheel, exc or "no METADATA"))
    msg = email.parser.Parser().parsestr(text)
    requires = [r.strip() for r in msg.get_all("Requires-Dist") or [] if "extra ==" not in r and "extra==" not in r]
    return {"name": msg["Name"], "version": msg["Version"], "requires": requires}


def _cached(dirpath: str, requirements: List[str]) -> Optional[List[str]]:
    try:
        with open(os.path.join(dirpath, "resolved.json")) as f:
            doc = json.load(f)
    except (OSError, ValueError):
        return None
    if doc.get("requirements") != requirements:
        return None
    paths = [os.path.join(dirpath, name) for name in doc.get("wheels", {})]
    if not paths or any(not os.path.isfile(p) or file_sha256(p) != doc["wheels"][os.path.basename(p)] for p in paths):
        return None
    return paths


def fetch_target(target: Target, requirements: List[str], cache: str, refresh: bool = False) -> List[str]:
    """The wheels of ``requirements`` (plus pip) for ``target``, from the cache or the registry."""
    reqs = sorted(set(requirements) | {PIP_REQUIREMENT})
    dirpath = os.path.join(cache, target.key)
    if not refresh:
        hit = _cached(dirpath, reqs)
        if hit is not None:
            return hit
    os.makedirs(dirpath, exist_ok=True)
    args = ["download", "--only-binary=:all:", "--python-version", target.python, "-d", dirpath,
            "--progress-bar", "off"]
    for tag in target.platforms:
        args += ["--platform", tag]
    proc = _pip(args + reqs, "fetching wheels")
    if proc.returncode != 0:
        raise BundleError(_download_error(target, proc.stdout + proc.stderr))
    names = re.findall(r"(?:Saved|File was already downloaded) (\S+\.whl)", proc.stdout)
    paths = sorted({os.path.join(dirpath, os.path.basename(n)) for n in names})
    if not paths:
        raise BundleError("pip fetched no wheels for %s:\n%s" % (describe(target), proc.stdout[-1500:]))
    with open(os.path.join(dirpath, "resolved.json"), "w") as f:
        json.dump({"requirements": reqs, "wheels": {os.path.basename(p): file_sha256(p) for p in paths}}, f, indent=1)
    return paths


def describe(target: Target) -> str:
    if target.platforms:
        return "Python %s on %s (%s)" % (target.python, target.machine, ", ".join(target.platforms))
    return "Python %s on this machine (%s)" % (target.python, sysconfig.get_platform())


def _download_error(target: Target, output: str) -> str:
    missing = re.search(r"No matching distribution found for (\S+)", output)
    if missing:
        return ("no wheel of %s for %s on the package registries (pick another --python or --platform)"
                % (missing.group(1), describe(target)))
    if re.search(r"NewConnectionError|Failed to establish|Temporary failure in name resolution|"
                 r"Network is unreachable|ConnectTimeout", output):
        return ("cannot reach the package registry to fetch the wheels for %s (package on a machine with "
                "internet, or fill the cache there first)" % describe(target))
    return "pip could not fetch the wheels for %s:\n%s" % (describe(target), output.strip()[-1500:])
