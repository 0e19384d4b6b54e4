"""Boat bundle figures (issue 25): bundle size per platform, offline install time, the boat venv's size,
and pSplashAgent's start-up to its first command on the lean install.

    python benchmarks/boat_bundle.py [--runs 3] [--before] [--json]

Phase 1 (the registry once, the wheel cache after): packages one bundle for aarch64 x Python
3.9-3.12 plus this machine's wheels (``--host``), and with ``--before`` measures the venv the old
requirements made (numpy, pandas, matplotlib, scipy, pyarrow, click, tqdm). Phase 2 runs this script
again inside ``unshare -n`` (no network at all): installs the bundle into a fresh Python 3.9 venv RUNS
times (install.sh, preflight included), measures the venv, and RUNS times starts the installed
``pSplashAgent`` (a bc: runtime policy) against our MOOSDB fed a 2v2 game at 10 Hz, timing spawn ->
first RLA_SPEED at a watcher. The boat's own (aarch64) venv is laid out here by Python 3.9 with the
bundled pip's ``--target --platform`` from the bundle's aarch64 wheels, byte code included, and
measured; as a cross-check, this venv with the x86_64 wheels' unpacked size swapped for aarch64's.
"""
import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import zipfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))
sys.path.insert(0, HERE)

from moos_missions.bundle.package import DEFAULT_PYTHONS, default_cache, package  # noqa: E402
from moos_missions.bundle.wheels import AARCH64_PLATFORMS  # noqa: E402
from moos_missions.launch import netns  # noqa: E402
from moos_missions.missions.field import FIELDS  # noqa: E402
from moos_missions.moos import pymoos  # noqa: E402
from moos_missions.moos.db import MOOSDB  # noqa: E402
from splash import runtime  # noqa: E402
from splash.ctf.config import CTFConfig  # noqa: E402

PY39 = os.environ.get("SPLASH_PY39", "/root/.pyenv/versions/3.9.18/bin/python3.9")
OLD_REQUIREMENTS = ["numpy>=1.21", "pandas>=1.3", "matplotlib>=3.5", "click>=8.0", "tqdm>=4.60", "scipy>=1.7",
                    "pyarrow>=10"]
GOAL_VENV_MB = 60.0


def du(path: str) -> int:
    total = 0
    for dirpath, _, names in os.walk(path):
        for n in names:
            p = os.path.join(dirpath, n)
            if not os.path.islink(p):
                total += os.path.getsize(p)
    return total


def unpacked(wheel: str) -> int:
    with zipfile.ZipFile(wheel) as zf:
        return sum(i.file_size for i in zf.infolist())


def clean_env() -> dict:
    return {k: v for k, v in os.environ.items() if not k.startswith("PIP_") and k != "PYTHONPATH"}


def policy_file(folder: str) -> str:
    cfg = CTFConfig(profile="heron")
    rng = np.random.default_rng(1)
    sizes = [cfg.obs_dim, 64, 64, 7]
    layers = [(rng.normal(0, 0.2, (a, b)).astype(np.float32), np.zeros(b, np.float32))
              for a, b in zip(sizes[:-1], sizes[1:])]
    path = os.path.join(folder, "options_bc.npz")
    runtime.save_model(path, "options_policy", layers, ["tanh", "tanh"], runtime.obs_layout(cfg), {"bench": True})
    return path


def phase_online(work: str, before: bool) -> dict:
    t0 = time.monotonic()
    doc = package(os.path.join(work, "abe-blue_one"), "abe", "blue_one", "192.168.14.199", policy_file(work),
                  pythons=list(DEFAULT_PYTHONS), host=True, cache=default_cache())
    out = {"package_s": time.monotonic() - t0}
    wheels_dir = os.path.join(work, "abe-blue_one", "wheels")
    common = sum(f["size"] for rel, f in doc["files"].items() if not rel.startswith("wheels/")) + \
        doc["files"]["wheels/" + doc["package"]["wheel"]]["size"]
    per_target, per_machine = {}, {}
    for t in doc["targets"]:
        size = sum(doc["files"]["wheels/" + w]["size"] for w in t["wheels"])
        per_target["%s py%s" % (t["machine"], t["python"])] = {
            "bundle_bytes": common + size,
            "unpacked_bytes": sum(unpacked(os.path.join(wheels_dir, w)) for w in t["wheels"])}
        per_machine.setdefault(t["machine"], set()).update(t["wheels"])
    out["per_target"] = per_target
    out["per_platform_bytes"] = {m: common + sum(doc["files"]["wheels/" + w]["size"] for w in ws)
                                 for m, ws in per_machine.items()}
    out["bundle_bytes"] = sum(f["size"] for f in doc["files"].values())
    out["tar_gz_bytes"] = os.path.getsize(os.path.join(work, "abe-blue_one.tar.gz"))
    out["wheels"] = sorted(os.listdir(wheels_dir))
    out["aarch64_venv_bytes"] = aarch64_venv(work, wheels_dir, doc["package"]["wheel"])
    if before:
        venv = os.path.join(work, "before-venv")
        subprocess.run([PY39, "-m", "venv", venv], check=True)
        subprocess.run([os.path.join(venv, "bin", "pip"), "install", "-q", *OLD_REQUIREMENTS], check=True)
        subprocess.run([os.path.join(venv, "bin", "pip"), "install", "-q", "--no-deps",
                        os.path.join(wheels_dir, doc["package"]["wheel"])], check=True)
        out["before_venv_bytes"] = du(venv)
        shutil.rmtree(venv)
    return out


def aarch64_venv(work: str, wheels_dir: str, ours: str) -> int:
    """Bytes of the boat's venv as Python 3.9 lays it out: a bare venv plus site-packages installed from the
    bundle's aarch64 wheels by the bundled pip (``--target --platform``; byte code compiled by 3.9 too)."""
    venv, site = os.path.join(work, "aarch64-venv"), os.path.join(work, "aarch64-site")
    subprocess.run([PY39, "-m", "venv", "--without-pip", venv], check=True)
    pip = next(os.path.join(wheels_dir, w) for w in os.listdir(wheels_dir) if w.startswith("pip-"))
    tags = [a for tag in AARCH64_PLATFORMS for a in ("--platform", tag)]
    subprocess.run([PY39, os.path.join(pip, "pip"), "install", "-q", "--root-user-action=ignore", "--no-index",
                    "--find-links", wheels_dir, "--target", site, "--only-binary=:all:", "--python-version", "3.9",
                    *tags,
                    os.path.join(wheels_dir, ours)], check=True, env=clean_env())
    size = du(venv) + du(site)
    shutil.rmtree(venv)
    shutil.rmtree(site)
    return size


def first_command(agent: str, policy: str, port_holder: dict) -> float:
    """Seconds from spawning ``agent`` to its first RLA_SPEED at a watcher, with the game fed at 10 Hz."""
    from psplashagent_latency import feed, recorded_game  # the latency benchmark's 2v2 feed

    field = FIELDS["charles-2025"]()
    track = port_holder.setdefault("track", recorded_game(field, 200))
    db = MOOSDB(port=0, community="blue_one")
    with db.running_in_thread() as port, tempfile.TemporaryDirectory() as tmp:
        seen = threading.Event()
        watcher = pymoos.comms()
        watcher.set_on_connect_callback(lambda: watcher.register("RLA_SPEED", 0) or True)
        watcher.set_on_mail_callback(lambda: (any(m.key() == "RLA_SPEED" for m in watcher.fetch())
                                              and seen.set()) or True)
        watcher.run("127.0.0.1", port, "watcher")
        feeder = pymoos.comms()
        feeder.run("127.0.0.1", port, "feeder")
        watcher.wait_until_connected(3000)
        feeder.wait_until_connected(3000)
        stop = threading.Event()
        thread = threading.Thread(target=feed, args=(feeder, field, track, stop, []), daemon=True)
        thread.start()
        mission = os.path.join(tmp, "agent.moos")
        with open(mission, "w") as f:
            f.write("ServerHost = 127.0.0.1\nServerPort = %d\nCommunity = blue_one\nMOOSTimeWarp = 1\n\n"
                    "ProcessConfig = pSplashAgent\n{\n  AppTick = 10\n  field = charles-2025\n  profile = heron\n"
                    "  policy = bc:%s\n}\n" % (port, policy))
        t0 = time.monotonic()
        proc = subprocess.Popen([agent, mission], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                env=clean_env())
        try:
            if not seen.wait(60):
                raise RuntimeError("no RLA_SPEED within 60 s: %s" % proc.stderr.read1(4000).decode())
            return time.monotonic() - t0
        finally:
            proc.terminate()
            proc.wait(10)
            stop.set()
            thread.join(2)
            feeder.close(True)
            watcher.close(True)


def phase_offline(work: str, runs: int) -> dict:
    src = os.path.join(work, "abe-blue_one")
    times, out = [], {}
    boat = os.path.join(work, "boat")
    for _ in range(runs):
        shutil.rmtree(boat, ignore_errors=True)
        shutil.copytree(src, boat)
        t0 = time.monotonic()
        proc = subprocess.run([os.path.join(boat, "install.sh"), "--python", PY39], capture_output=True, text=True,
                              env=clean_env())
        times.append(time.monotonic() - t0)
        if proc.returncode != 0:
            raise RuntimeError(proc.stdout + proc.stderr)
    out["install_s"] = times
    venv = os.path.join(boat, "venv")
    out["venv_bytes"] = du(venv)
    out["site_packages"] = {d: du(os.path.join(site, d)) for site in [next(
        os.path.join(venv, "lib", p, "site-packages") for p in os.listdir(os.path.join(venv, "lib")))]
        for d in os.listdir(site) if os.path.isdir(os.path.join(site, d)) and not d.endswith(".dist-info")}
    t0 = time.monotonic()
    subprocess.run([os.path.join(venv, "bin", "python"), "-c", "import moos_missions.apps.psplashagent"], check=True,
                   env=clean_env())
    out["import_s"] = time.monotonic() - t0
    holder = {}
    policy = os.path.join(boat, "runtime", "options_bc.npz")
    out["first_command_s"] = [first_command(os.path.join(venv, "bin", "pSplashAgent"), policy, holder)
                              for _ in range(runs)]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--before", action="store_true", help="Also measure the venv of the old requirements.")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--offline-phase", metavar="WORK", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.offline_phase:
        netns.loopback_up()
        print(json.dumps(phase_offline(args.offline_phase, args.runs)))
        return
    work = tempfile.mkdtemp(prefix="boat_bundle_")
    try:
        online = phase_online(work, args.before)
        proc = subprocess.run(netns.wrap([sys.executable, os.path.abspath(__file__), "--offline-phase", work,
                                          "--runs", str(args.runs)]), capture_output=True, text=True)
        if proc.returncode != 0:
            raise SystemExit(proc.stderr[-3000:])
        offline = json.loads(proc.stdout.strip().splitlines()[-1])
    finally:
        shutil.rmtree(work, ignore_errors=True)
    res = dict(online, **offline)
    # the Pi's venv: this venv with the x86_64 py3.9 wheels' unpacked size swapped for aarch64's
    res["boat_venv_estimate_bytes"] = (res["venv_bytes"] - res["per_target"]["x86_64 py3.9"]["unpacked_bytes"]
                                       + res["per_target"]["aarch64 py3.9"]["unpacked_bytes"])
    res["load"] = os.getloadavg()
    if args.json:
        print(json.dumps(res, indent=1))
        return
    mb = 1e6
    print("bundle (aarch64 x %s + this machine): %.1f MB in %d files, tar.gz %.1f MB, packaged in %.1f s"
          % ("/".join(DEFAULT_PYTHONS), res["bundle_bytes"] / mb, len(res["wheels"]) + 5, res["tar_gz_bytes"] / mb,
             res["package_s"]))
    for name, size in res["per_platform_bytes"].items():
        print("  %-8s all its Pythons: %6.1f MB" % (name, size / mb))
    for name, t in res["per_target"].items():
        print("  %-16s alone: %5.1f MB (wheels unpack to %.1f MB)" % (name, t["bundle_bytes"] / mb,
                                                                       t["unpacked_bytes"] / mb))
    print("offline install (Python 3.9, unshare -n, install.sh incl. verify + preflight): median %.1f s of %s"
          % (statistics.median(res["install_s"]), ", ".join("%.1f" % t for t in res["install_s"])))
    print("boat venv: %.1f MB here (x86_64); aarch64: %.1f MB laid out by Python 3.9 from the bundle's wheels, "
          "%.1f MB by swapping wheel sizes (goal < %.0f MB)%s"
          % (res["venv_bytes"] / mb, res["aarch64_venv_bytes"] / mb, res["boat_venv_estimate_bytes"] / mb, GOAL_VENV_MB,
             "; before: %.1f MB" % (res["before_venv_bytes"] / mb) if "before_venv_bytes" in res else ""))
    print("  largest: " + ", ".join("%s %.1f MB" % (k, v / mb) for k, v in
                                    sorted(res["site_packages"].items(), key=lambda kv: -kv[1])[:5]))
    print("pSplashAgent on the lean install: import %.2f s; spawn -> first RLA_SPEED median %.2f s of %s"
          % (res["import_s"], statistics.median(res["first_command_s"]),
             ", ".join("%.2f" % t for t in res["first_command_s"])))
    print("load average %.1f %.1f %.1f (2 cores shared)" % tuple(res["load"]))


if __name__ == "__main__":
    main()
