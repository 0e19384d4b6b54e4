"""`splash mission package`: one offline bundle per boat - software, policy, mission, manifest, installer.

Layout of a bundle folder (and of the ``.tar.gz`` next to it)::

    install.sh        offline installer (no index: ./wheels only), verifies, runs the preflight
    verify.py         the manifest checker (`moos_missions.bundle.manifest`), for the boat's bare python3
    manifest.json     SHA-256 and size of every file, boat/role/shore, policy, targets, versions
    wheels/           splash-moos' wheel (without the shore-only splash_demo), the core requirements'
                      and pip's for each target
    runtime/          the policy (and reward) runtime files
    mission/          targ_<role>.moos/.bhv rendered by the launcher; pSplashAgent reads ../runtime/

Everything is checked before the slow part (boat, role, shore through the launcher's own render,
the policy and reward through the runtime's loaders) and written into a hidden sibling folder that
only becomes DIR once complete, so a failure leaves no half-written bundle.
"""
import datetime
import os
import shutil
import stat
import tarfile
import tempfile
from typing import Callable, Dict, List, Optional, Sequence

from moos_missions.launch.launch import LaunchError, render_vehicle
from moos_missions.missions.field import team_index

from . import manifest
from .wheels import (AARCH64_PLATFORMS, BundleError, Target, build_own_wheel, describe, fetch_target,
                     host_machine, host_python, strip_packages, wheel_metadata)

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_PYTHONS = ("3.9", "3.10", "3.11", "3.12")
PLATFORMS = {"aarch64": AARCH64_PLATFORMS}   # --platform NAME -> pip platform tags


def default_cache() -> str:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.environ.get("SPLASH_WHEEL_CACHE") or os.path.join(base, "splash-moos", "wheels")


def targets_for(pythons: Sequence[str], platform_name: str = "aarch64", host: bool = False) -> List[Target]:
    """The (machine, Python) pairs a bundle holds wheels for: the boats', and with ``host`` this machine's
    for the same Pythons and its own (to rehearse the install here)."""
    if platform_name not in PLATFORMS:
        raise BundleError("--platform %s: no such boat platform; known: %s" % (platform_name, ", ".join(PLATFORMS)))
    for v in pythons:
        parts = v.split(".")
        if len(parts) != 2 or not all(p.isdigit() for p in parts) or (int(parts[0]), int(parts[1])) < (3, 9):
            raise BundleError("--python %s: give Python versions as 3.N with N >= 9 (the boat code needs 3.9+)" % v)
    out = [Target(platform_name, v, PLATFORMS[platform_name]) for v in pythons]
    if host:
        out += [Target(host_machine(), v) for v in sorted(set(pythons) | {host_python()},
                                                                 key=lambda s: tuple(map(int, s.split("."))))]
    return out


def check_runtime_file(path: str, kind: str, team_size: int) -> Dict[str, object]:
    """Load a policy or reward runtime file as the boat would (hash, layout, kind); its summary."""
    from splash.ctf.config import CTFConfig
    from splash.runtime.model_file import RuntimeFileError, load_model
    from splash.runtime.policy import load_policy_model

    if not os.path.isfile(path):
        raise BundleError("--%s %s: no such file" % (kind, path))
    try:
        if kind == "policy":
            model = load_policy_model(path, CTFConfig(team_size=team_size))
        else:
            model = load_model(path, kind="reward")
    except (RuntimeFileError, ValueError, OSError) as exc:
        raise BundleError("--%s %s" % (kind, exc)) from None
    return {"file": "runtime/" + os.path.basename(path), "kind": model.kind, "sha256": model.sha256,
            "file_sha256": manifest.file_sha256(path), "team_agent": model.meta.get("team_agent")}


def package(out: str, boat: str, role: str, shore: str, policy: str, reward: Optional[str] = None,
            pythons: Sequence[str] = DEFAULT_PYTHONS, platform_name: str = "aarch64", host: bool = False,
            field_name: str = "charles-2025", players: str = "blue_one,blue_two,red_one,red_two",
            wheel: Optional[str] = None, cache: Optional[str] = None, refresh: bool = False,
            force: bool = False, behavior_dirs: Optional[str] = None,
            progress: Callable[[str], None] = lambda msg: None) -> Dict[str, object]:
    """Write the bundle folder ``out`` and ``out.tar.gz``; the manifest written."""
    out = os.path.abspath(out)
    targets = targets_for(pythons, platform_name, host)
    if os.path.exists(out) and not force:
        raise BundleError("--out %s exists (use --force to replace it)" % out)
    team_size = len(players.split(",")) // 2 or 1
    runtime = {"policy": check_runtime_file(policy, "policy", team_size)}
    own = runtime["policy"].pop("team_agent")
    if own is not None:       # one file of a per-agent RL team: only its own boat number flies it
        try:
            index = team_index(role, players.split(","))
        except ValueError as exc:
            raise BundleError("--role %s" % exc) from None
        if own != index:
            raise BundleError("--policy %s: meta.team_agent is %s, the policy of agent %s of a team; %s is agent %d "
                              "of its team" % (policy, own, own, role, index))
    if reward:
        runtime["reward"] = check_runtime_file(reward, "reward", team_size)
    if runtime.get("reward") and os.path.basename(reward) == os.path.basename(policy):
        raise BundleError("--policy and --reward have the same file name %s" % os.path.basename(policy))
    parent = os.path.dirname(out)
    os.makedirs(parent, exist_ok=True)
    work = tempfile.mkdtemp(prefix=".%s.partial-" % os.path.basename(out), dir=parent)
    try:
        progress("rendering the mission of %s as %s" % (boat, role))
        spec = "bc:../" + runtime["policy"]["file"]   # pAntler runs in mission/, the policy in runtime/
        try:
            rendered = render_vehicle(os.path.join(work, "mission"), boat, role, shore, spec, field_name=field_name,
                                      players=players, behavior_dirs=behavior_dirs)
        except LaunchError as exc:
            raise BundleError(str(exc)) from None
        if rendered.macros["POLICY"] != spec:   # the launcher resolved it against this directory
            raise BundleError("%s exists here, so the launcher made the mission's policy path absolute; run "
                              "`splash mission package` from another directory" % spec[3:])
        os.makedirs(os.path.join(work, "runtime"))
        for src in (policy, reward):
            if src:
                shutil.copyfile(src, os.path.join(work, "runtime", os.path.basename(src)))
        wheels_dir = os.path.join(work, "wheels")
        os.makedirs(wheels_dir)
        if wheel:
            ours = os.path.join(wheels_dir, os.path.basename(wheel))
            shutil.copyfile(wheel, ours)
        else:
            progress("building the splash-moos wheel")
            ours = build_own_wheel(wheels_dir)
        meta = wheel_metadata(ours)
        if meta["name"] != "splash-moos":
            raise BundleError("--wheel %s is %s, not splash-moos" % (wheel, meta["name"]))
        strip_packages(ours)   # the shore-only packages stay on the laptop
        cache = cache or default_cache()
        target_docs = []
        for target in targets:
            progress("wheels for %s" % describe(target))
            paths = fetch_target(target, meta["requires"], cache, refresh)
            for p in paths:
                shutil.copyfile(p, os.path.join(wheels_dir, os.path.basename(p)))
            target_docs.append({"machine": target.machine, "python": target.python,
                                "platforms": list(target.platforms) or ["host"],
                                "wheels": sorted(os.path.basename(p) for p in paths)})
        shutil.copyfile(os.path.join(HERE, "install.sh"), os.path.join(work, "install.sh"))
        os.chmod(os.path.join(work, "install.sh"), 0o755)
        shutil.copyfile(manifest.__file__, os.path.join(work, "verify.py"))
        info = {"boat": boat.lower(), "role": role.lower(), "shore": shore, "field": field_name, "players": players,
                "package": {"name": meta["name"], "version": meta["version"], "wheel": os.path.basename(ours),
                            "requires": meta["requires"]},
                "mission": sorted(os.path.relpath(p, work).replace(os.sep, "/") for p in rendered.files),
                "behavior_dirs": rendered.macros.get("BEHAVIOR_DIRS"),
                "targets": target_docs,
                "created": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"), **runtime}
        doc = manifest.write_manifest(work, info)
        progress("writing %s.tar.gz" % out)
        _tar(work, out + ".tar.gz", os.path.basename(out))
        if os.path.exists(out):
            shutil.rmtree(out)
        os.replace(work, out)
        os.chmod(out, stat.S_IRWXU | stat.S_IRGRP | stat.S_IXGRP | stat.S_IROTH | stat.S_IXOTH)
        return doc
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise


def _tar(src: str, dest: str, arcname: str) -> None:
    tmp = dest + ".partial"
    try:
        with tarfile.open(tmp, "w:gz") as tf:
            tf.add(src, arcname=arcname)
        os.replace(tmp, dest)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
