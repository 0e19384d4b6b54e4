"""An installed boat against its bundle: each bundled wheel's distribution is in the venv at that version,
and every file pip installed still has the SHA-256 pip recorded for it (the dist-info RECORD).

This is what says, on the dock, that the code that will run is the code that was packaged.
"""
import base64
import csv
import glob
import hashlib
import os
import re
from typing import Dict, List


def _site_packages(venv: str) -> List[str]:
    return sorted(glob.glob(os.path.join(venv, "lib", "python3.*", "site-packages")))


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "_", name).lower()


def _record_digest(path: str) -> str:
    with open(path, "rb") as f:
        return "sha256=" + base64.urlsafe_b64encode(hashlib.sha256(f.read()).digest()).rstrip(b"=").decode("ascii")


def installed_differences(venv: str, doc: Dict[str, object]) -> List[str]:
    """What differs between the venv and the wheels the manifest's targets list for it (empty: none);
    pip may be absent (install.sh runs it from its wheel)."""
    sites = _site_packages(venv)
    if not sites:
        return ["%s: not a venv (no lib/python3.*/site-packages)" % venv]
    site = sites[0]
    version = os.path.basename(os.path.dirname(site))[len("python"):]
    wheels = sorted({w for t in doc.get("targets", []) if t.get("python") == version for w in t.get("wheels", [])}
                    | {doc["package"]["wheel"]})
    dists = {}
    for info in glob.glob(os.path.join(site, "*.dist-info")):
        name, _, ver = os.path.basename(info)[:-len(".dist-info")].partition("-")
        dists[_norm(name)] = (ver, info)
    out = []
    for wheel in wheels:
        name, ver = os.path.basename(wheel).split("-")[:2]
        have = dists.get(_norm(name))
        if have is None and _norm(name) == "pip":
            continue  # install.sh installs pip only with --keep-pip
        if have is None:
            out.append("%s: %s is not installed in %s" % (wheel, name, venv))
        elif have[0] != ver:
            out.append("%s: %s %s is installed in %s instead" % (wheel, name, have[0], venv))
        else:
            out += _record_differences(site, have[1])
    return out


def _record_differences(site: str, info: str) -> List[str]:
    out = []
    with open(os.path.join(info, "RECORD"), newline="") as f:
        rows = {tuple(row[:2]) for row in csv.reader(f) if len(row) >= 2}
    for name, digest in sorted(rows):
        # RECORD itself carries no hash; byte code is rewritten by every compile (pip's, Python's)
        if not digest or name.endswith(".pyc"):
            continue
        path = os.path.normpath(os.path.join(site, name))
        if not os.path.isfile(path):
            out.append("%s: installed file missing (%s)" % (path, os.path.basename(info)))
        elif _record_digest(path) != digest:
            out.append("%s: installed file differs from what pip installed (%s)" % (path, os.path.basename(info)))
    return out
