"""The bundle manifest: the SHA-256 and size of every file of a boat bundle, and checking a folder against it.

Standard library only and free of package imports on purpose: the bundle carries this very file as
``verify.py`` so that ``install.sh`` can check the bundle with the boat's bare ``python3`` before
anything is installed (``python3 verify.py DIR``), and ``splash mission verify`` runs the same code
afterwards. ``manifest.json`` hashes itself too (``manifest_sha256`` over its other fields), so a
damaged manifest is named as such rather than blamed on the files it lists.
"""
import hashlib
import json
import os
import platform
import sys
from typing import Dict, List, Optional

MANIFEST = "manifest.json"
FORMAT = "splash-boat-bundle"
VERSION = 1
# made on the boat by install.sh, never listed: the venv, its env file, pip's and Python's leftovers
UNLISTED = ("venv", "env.sh", "__pycache__")
REFUSED = 3  # verify.py's exit status for a bundle that differs from its manifest


class ManifestError(ValueError):
    """A manifest that cannot be read; the message names the file."""


def file_sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _self_digest(doc: Dict[str, object]) -> str:
    body = {k: v for k, v in doc.items() if k != "manifest_sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode("utf-8")).hexdigest()


def bundle_files(root: str) -> List[str]:
    """Every file under ``root`` (relative, '/'-separated, sorted) but the manifest and UNLISTED."""
    out = []
    for dirpath, dirnames, filenames in os.walk(root):
        rel_dir = os.path.relpath(dirpath, root)
        dirnames[:] = sorted(d for d in dirnames if not (rel_dir == "." and d in UNLISTED) and d != "__pycache__")
        for name in filenames:
            rel = os.path.normpath(os.path.join(rel_dir, name)).replace(os.sep, "/")
            if rel != MANIFEST and not (rel_dir == "." and name in UNLISTED):
                out.append(rel)
    return sorted(out)


def write_manifest(root: str, info: Dict[str, object]) -> Dict[str, object]:
    """Hash every file of ``root`` into ``root/manifest.json`` with ``info`` (boat, role, targets...)."""
    files = {rel: {"sha256": file_sha256(os.path.join(root, rel)), "size": os.path.getsize(os.path.join(root, rel))}
             for rel in bundle_files(root)}
    doc = dict(info, format=FORMAT, version=VERSION, files=files)
    doc["manifest_sha256"] = _self_digest(doc)
    with open(os.path.join(root, MANIFEST), "w") as f:
        json.dump(doc, f, indent=1, sort_keys=True)
        f.write("\n")
    return doc


def read_manifest(root: str) -> Dict[str, object]:
    path = os.path.join(root, MANIFEST)
    try:
        with open(path, "rb") as f:
            doc = json.loads(f.read().decode("utf-8"))
    except FileNotFoundError:
        raise ManifestError("%s: no manifest (not a boat bundle, or not made by `splash mission package`)" % path)
    except (UnicodeDecodeError, ValueError) as exc:
        raise ManifestError("%s: damaged (not JSON: %s)" % (path, exc))
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or not isinstance(doc.get("files"), dict):
        raise ManifestError("%s: damaged or not a %s manifest (format, files)" % (path, FORMAT))
    if doc.get("version") != VERSION:
        raise ManifestError("%s: manifest version %r, this verifier reads %d" % (path, doc.get("version"), VERSION))
    if doc.get("manifest_sha256") != _self_digest(doc):
        raise ManifestError("%s: damaged or edited (its own SHA-256 does not match its contents)" % path)
    return doc


def differences(root: str, doc: Optional[Dict[str, object]] = None) -> List[str]:
    """What differs between ``root`` and its manifest, one line per file (empty: all as packaged)."""
    doc = read_manifest(root) if doc is None else doc
    listed = doc["files"]
    out = []
    for rel in sorted(listed):
        path = os.path.join(root, *rel.split("/"))
        want = listed[rel]
        if not os.path.isfile(path):
            out.append("%s: missing" % rel)
        elif os.path.getsize(path) != want["size"]:
            out.append("%s: size %d, manifest says %d" % (rel, os.path.getsize(path), want["size"]))
        elif file_sha256(path) != want["sha256"]:
            out.append("%s: SHA-256 differs from the manifest (damaged or edited)" % rel)
    for rel in bundle_files(root):
        if rel not in listed:
            out.append("%s: not in the manifest (added after packaging)" % rel)
    return out


def python_mismatch(doc: Dict[str, object], machine: Optional[str] = None,
                    version: Optional[str] = None) -> Optional[str]:
    """Why this interpreter cannot install the bundle (no wheels for its platform and version), or None."""
    machine = (machine or platform.machine()).lower()
    version = version or "%d.%d" % sys.version_info[:2]
    targets = doc.get("targets") or []
    if any(t.get("machine") == machine and t.get("python") == version for t in targets):
        return None
    have = ", ".join("Python %s on %s" % (t.get("python"), t.get("machine")) for t in targets)
    return ("this bundle has wheels for %s, not for Python %s on %s: package it again with "
            "`splash mission package --python %s`" % (have or "nothing", version, machine, version))


def main(argv: Optional[List[str]] = None) -> int:
    """``python3 verify.py DIR [--python-check]``: exit 0 when DIR is as packaged, else REFUSED (3),
    naming the files; install.sh reads any other status as a verify.py that cannot run (damaged)."""
    args = list(sys.argv[1:] if argv is None else argv)
    check_python = "--python-check" in args
    args = [a for a in args if a != "--python-check"]
    root = args[0] if args else os.path.dirname(os.path.abspath(__file__))
    try:
        doc = read_manifest(root)
    except ManifestError as exc:
        print("REFUSED: %s" % exc, file=sys.stderr)
        return REFUSED
    diff = differences(root, doc)
    for line in diff:
        print("REFUSED: %s" % line, file=sys.stderr)
    if diff:
        print("%s: %d of %d files differ from the manifest" % (root, len(diff), len(doc["files"])), file=sys.stderr)
        return REFUSED
    problem = python_mismatch(doc) if check_python else None
    if problem:
        print("REFUSED: %s" % problem, file=sys.stderr)
        return REFUSED
    print("%s: all %d files match the manifest" % (root, len(doc["files"])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
