"""The offline boat bundle (issue 25): made here, installed into a fresh Python 3.9 venv inside a network
namespace with no network at all, where pSplashAgent runs and its scripted-feed tests pass; a flipped
byte in any bundled file makes install.sh and `splash mission verify` refuse it, naming the file.

The wheels come from the registry once and then from the wheel cache ($SPLASH_WHEEL_CACHE, default
~/.cache/splash-moos/wheels), so repeated runs fetch nothing.
"""
import base64
import hashlib
import json
import os
import shutil
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from click.testing import CliRunner

from moos_missions.bundle.manifest import read_manifest
from moos_missions.bundle.package import default_cache, package
from moos_missions.bundle.wheels import BundleError, host_machine, strip_packages
from moos_missions.cli import mission
from moos_missions.launch import netns
from splash import runtime
from splash.ctf.config import CTFConfig
from tests.test_boat_install import boat_modules
from tests.test_layers import ROOT



def _python39() -> str:
    """A working Python 3.9 ($SPLASH_PY39, pyenv's, or on PATH; a pyenv shim may not run), or ''."""
    check = "import sys, venv; assert sys.version_info[:2] == (3, 9)"
    pyenv = "/root/.pyenv/versions/3.9.18/bin/python3.9"
    for cand in (os.environ.get("SPLASH_PY39"), pyenv, shutil.which("python3.9")):
        if cand and os.path.exists(cand) and subprocess.run([cand, "-c", check], capture_output=True).returncode == 0:
            return cand
    return ""


PY39 = _python39()


def _unshare_works() -> bool:
    try:
        return subprocess.run(netns.wrap(["true"]), capture_output=True).returncode == 0
    except netns.NetnsError:
        return False


needs_py39 = pytest.mark.skipif(not PY39, reason="no working Python 3.9 (set SPLASH_PY39)")
needs_unshare = pytest.mark.skipif(not _unshare_works(), reason="unshare -n is unavailable (needs root or userns)")


def _runtime_files(folder):
    cfg = CTFConfig()
    rng = np.random.default_rng(0)
    d = cfg.obs_dim
    policy, reward = str(folder / "guard_bc.npz"), str(folder / "splash_reward.npz")
    runtime.save_model(policy, "options_policy", [(rng.normal(0, .3, (d, 16)), np.zeros(16)),
                                                  (rng.normal(0, .3, (16, 7)), np.zeros(7))],
                       ["tanh"], runtime.obs_layout(cfg), {"options": ["attack", "flank", "avoid", "retreat",
                                                                        "guard", "tag", "noop"]})
    runtime.save_model(reward, "reward", [(rng.normal(0, .3, (d, 8)), np.zeros(8)),
                                          (rng.normal(0, .3, (8, 1)), np.zeros(1))],
                       ["relu"], runtime.obs_layout(cfg), {})
    return policy, reward


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    return _runtime_files(tmp_path_factory.mktemp("runtime"))


@pytest.fixture(scope="module")
def bundle(tmp_path_factory, files):
    out = tmp_path_factory.mktemp("bundles") / "abe-blue_one"
    doc = package(str(out), "abe", "blue_one", "192.168.1.10", *files, pythons=["3.9"], host=True,
                  cache=default_cache())
    return out, doc


def _in_netns(cmd: str, cwd=None, env=None, lo: bool = True) -> subprocess.CompletedProcess:
    """``cmd`` (bash) inside a new network namespace: no interface but loopback (brought up first)."""
    lo_up = "%s -c 'from moos_missions.launch.netns import loopback_up; loopback_up()' && " % sys.executable
    return subprocess.run(netns.wrap(["bash", "-c", (lo_up if lo else "") + cmd]), capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=600)


def _pytest_wheels_for(python: str) -> str:
    """A folder of pytest's wheels for ``python`` (fetched by that Python's own pip, so its markers hold)."""
    folder = os.path.join(default_cache(), "pytest-py%d.%d" % tuple(
        int(x) for x in subprocess.run([python, "-c", "import sys; print(*sys.version_info[:2])"],
                                       capture_output=True, text=True).stdout.split()))
    if not os.path.exists(os.path.join(folder, "complete")):
        proc = subprocess.run([python, "-m", "pip", "download", "-q", "--only-binary=:all:", "-d", folder, "pytest"],
                              capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        open(os.path.join(folder, "complete"), "w").close()
    return folder


def _env() -> dict:
    """No PIP_* (this machine's find-links) and no PYTHONPATH into the checkout."""
    return {k: v for k, v in os.environ.items() if not k.startswith("PIP_") and k != "PYTHONPATH"}


@pytest.mark.slow
def test_bundle_layout_and_manifest(bundle, files):
    out, doc = bundle
    assert (out.parent / "abe-blue_one.tar.gz").is_file()
    assert doc["boat"] == "abe" and doc["role"] == "blue_one" and doc["shore"] == "192.168.1.10"
    listed = set(doc["files"])
    assert {"install.sh", "verify.py", "mission/targ_blue_one.moos", "mission/targ_blue_one.bhv",
            "runtime/guard_bc.npz", "runtime/splash_reward.npz", "wheels/" + doc["package"]["wheel"]} <= listed
    assert doc["policy"]["sha256"] == runtime.load_model(files[0]).sha256
    machines = {(t["machine"], t["python"]) for t in doc["targets"]}
    assert ("aarch64", "3.9") in machines and (host_machine(), "3.9") in machines
    aarch = next(t for t in doc["targets"] if t["machine"] == "aarch64")
    assert any(w.startswith("numpy-") and "aarch64" in w and "cp39" in w for w in aarch["wheels"])
    assert {w.split("-")[0] for w in aarch["wheels"]} == {"numpy", "click", "tqdm", "pip"}
    moos = (out / "mission" / "targ_blue_one.moos").read_text()
    assert "policy = bc:../runtime/guard_bc.npz" in moos and "192.168.14.100" in moos
    assert os.access(out / "install.sh", os.X_OK)
    assert CliRunner().invoke(mission, ["verify", str(out)]).exit_code == 0
    # the shore-only `splash demo` is not shipped: no file, no entry point, no top-level name
    with zipfile.ZipFile(out / "wheels" / doc["package"]["wheel"]) as zf:
        names = zf.namelist()
        dist = next(n.split("/")[0] for n in names if n.endswith(".dist-info/RECORD"))
        assert {"splash/cli.py", "moos_missions/apps/psplashagent.py"} <= set(names)
        assert not [n for n in names if n.startswith("splash_demo/")]
        assert "splash_demo" not in zf.read(dist + "/entry_points.txt").decode()
        assert "splash_demo" not in zf.read(dist + "/top_level.txt").decode().split()


@pytest.mark.slow
@needs_py39
@needs_unshare
def test_installs_offline_in_py39_and_runs_pSplashAgent_and_its_tests(bundle, tmp_path):
    src, doc = bundle
    boat = tmp_path / "boat"
    shutil.copytree(src, boat, symlinks=True)
    proc = _in_netns("./install.sh --python %s" % PY39, cwd=boat, env=_env())
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "all %d files match the manifest" % len(doc["files"]) in proc.stdout
    assert "holds the bundled packages as installed" in proc.stdout
    assert "== splash mission preflight targ_blue_one.moos" in proc.stdout and "vehicle MOOSDB" in proc.stdout
    py = boat / "venv" / "bin" / "python"
    dists = _in_netns("cd / && %s -c 'import importlib.metadata as m; print(sorted(d.metadata[\"Name\"].lower() "
                      "for d in m.distributions()))'" % py, env=_env())
    assert dists.stdout.strip() == "['click', 'numpy', 'splash-moos', 'tqdm']", dists.stdout + dists.stderr
    example = _in_netns("%s --example" % (boat / "venv" / "bin" / "pSplashAgent"), env=_env())
    assert example.returncode == 0 and "ProcessConfig = pSplashAgent" in example.stdout, example.stderr
    # every boat module imports with only the core wheels installed
    mods = " ".join(boat_modules())
    imports = _in_netns("cd / && %s -c 'import importlib, sys; [importlib.import_module(m) for m in sys.argv[1:]]"
                        "; import moos_missions; print(moos_missions.__file__)' %s" % (py, mods), env=_env())
    assert imports.returncode == 0, imports.stderr
    assert str(boat / "venv") in imports.stdout
    # the scripted-feed tests of pSplashAgent against the installed package (pytest added from the cache)
    pytest_wheels = _pytest_wheels_for(PY39)
    copy = tmp_path / "feed"
    for rel in ("tests/__init__.py", "tests/apps/__init__.py", "tests/apps/agent_helpers.py",
                "tests/apps/test_psplashagent.py", "tests/apps/test_psplashagent_moosdb.py",
                "tests/moos/__init__.py", "tests/moos/db_helpers.py"):
        (copy / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(ROOT / rel, copy / rel)
    pip = next((boat / "wheels").glob("pip-*.whl"))   # the venv has no pip: run the bundled one from its wheel
    run = _in_netns("%s %s/pip install -q --no-index --find-links %s pytest && %s -m pytest -q -p no:cacheprovider "
                    "-m 'not slow' tests/apps/test_psplashagent.py tests/apps/test_psplashagent_moosdb.py"
                    % (py, pip, pytest_wheels, py), cwd=copy, env=_env())
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    assert " passed" in run.stdout and "failed" not in run.stdout
    # an installed file edited after the install is named by verify
    agent = next((boat / "venv" / "lib").glob("python3.9/site-packages/moos_missions/apps/psplashagent.py"))
    agent.write_text(agent.read_text() + "\n# edited on the boat\n")
    res = _in_netns("%s mission verify %s" % (boat / "venv" / "bin" / "splash", boat), env=_env())
    assert res.returncode == 1 and "psplashagent.py: installed file differs" in res.stdout


@pytest.mark.slow
@needs_unshare
def test_a_flipped_byte_in_any_file_is_refused_by_install_and_verify(bundle, tmp_path):
    src, doc = bundle
    boat = tmp_path / "boat"
    shutil.copytree(src, boat, symlinks=True)
    for rel in sorted(doc["files"]) + ["manifest.json"]:
        path = boat / rel
        data = bytearray(path.read_bytes())
        data[len(data) // 2] ^= 0xFF
        path.write_bytes(bytes(data))
        try:
            proc = _in_netns("./install.sh --python %s" % sys.executable, cwd=boat, env=_env(), lo=False)
            assert proc.returncode == 1, (rel, proc.stdout, proc.stderr)
            assert rel in proc.stderr and "REFUSED" in proc.stderr, (rel, proc.stderr)
            assert not (boat / "venv").exists()
            res = CliRunner().invoke(mission, ["verify", str(boat)])
            assert res.exit_code == 1 and rel in res.output, (rel, res.output)
        finally:
            data[len(data) // 2] ^= 0xFF
            path.write_bytes(bytes(data))
    assert CliRunner().invoke(mission, ["verify", str(boat)]).exit_code == 0


@pytest.mark.slow
def test_a_python_without_wheels_is_named_and_leaves_nothing(bundle, files, tmp_path):
    _, doc = bundle
    wheel = str(next((bundle[0] / "wheels").glob("splash_moos-*.whl")))
    out = tmp_path / "b"
    with pytest.raises(BundleError, match=r"no wheel of numpy\S* for Python 3\.99 on aarch64 \(manylinux2014_aarch64"):
        package(str(out), "abe", "blue_one", "10.0.0.1", files[0], pythons=["3.99"], wheel=wheel,
                cache=str(tmp_path / "cache"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache"]


@pytest.mark.parametrize("change, message", [
    (dict(boat="zed"), "--boat zed is not one of abe"),
    (dict(role="green_one"), "--role green_one is not one of"),
    (dict(shore="10.0.0"), "--shore '10.0.0' is not an IPv4 address"),
    (dict(pythons=["3.8"]), "--python 3.8: give Python versions as 3.N with N >= 9"),
    (dict(platform_name="mips"), "--platform mips: no such boat platform"),
])
def test_bad_requests_are_named_and_leave_nothing(files, tmp_path, change, message):
    args = dict(boat="abe", role="blue_one", shore="10.0.0.1", policy=files[0], pythons=["3.9"])
    args.update(change)
    with pytest.raises(BundleError, match=message):
        package(str(tmp_path / "out"), cache=str(tmp_path / "cache"), **args)
    assert not list(tmp_path.iterdir())


def test_a_damaged_or_wrong_kind_policy_is_refused_by_name(files, tmp_path):
    damaged = tmp_path / "policy.npz"
    data = bytearray(open(files[0], "rb").read())
    data[len(data) // 2] ^= 0xFF
    damaged.write_bytes(bytes(data))
    res = CliRunner().invoke(mission, ["package", "--boat", "abe", "--role", "blue_one", "--shore", "10.0.0.1",
                                       "--policy", str(damaged), "--out", str(tmp_path / "out")])
    assert res.exit_code == 1 and "--policy %s" % damaged in res.output, res.output
    with pytest.raises(BundleError, match="--policy .*splash_reward.npz: kind is 'reward'"):
        package(str(tmp_path / "out"), "abe", "blue_one", "10.0.0.1", files[1])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["policy.npz"]


def test_another_agents_per_agent_policy_is_refused_by_name(tmp_path):
    """An RL team of per-agent files (meta.team_agent): blue_one's bundle refuses agent 1's file."""
    from tests.rl.helpers import random_options_policy

    policy = random_options_policy(tmp_path / "policy.agent1.npz", cfg=CTFConfig(), meta={"team_agent": 1})
    with pytest.raises(BundleError, match="meta.team_agent is 1, the policy of agent 1 of a team; blue_one is agent 0"):
        package(str(tmp_path / "out"), "abe", "blue_one", "10.0.0.1", policy, cache=str(tmp_path / "cache"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["policy.agent1.npz"]


def test_an_existing_out_is_kept_without_force(files, tmp_path):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "keep").write_text("x")
    with pytest.raises(BundleError, match="exists \\(use --force"):
        package(str(tmp_path / "out"), "abe", "blue_one", "10.0.0.1", files[0])
    assert (tmp_path / "out" / "keep").read_text() == "x"


def _record_line(name: str, data: bytes) -> str:
    return "%s,sha256=%s,%d" % (name, base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode(),
                                len(data))


def test_strip_packages_leaves_out_a_package_its_entry_points_and_records(tmp_path):
    dist = "splash_moos-0.1.0.dist-info"
    files = {"splash/cli.py": b"print(1)\n", "splash_demo/__init__.py": b"", "splash_demo/cli.py": b"x = 1\n",
             "splash_demos_like/keep.py": b"y = 2\n",
             dist + "/entry_points.txt": b"[splash.commands]\ndemo = splash_demo.cli:demo\n"
                                          b"demos = splash.demos.cli:demos\n",
             dist + "/top_level.txt": b"splash\nsplash_demo\nsplash_demos_like\n"}
    record = "".join(_record_line(n, d) + "\n" for n, d in files.items()) + dist + "/RECORD,,\n"
    wheel = tmp_path / "splash_moos-0.1.0-py3-none-any.whl"
    with zipfile.ZipFile(wheel, "w") as zf:
        for name, data in files.items():
            zf.writestr(name, data)
        zf.writestr(dist + "/RECORD", record)
    assert strip_packages(str(wheel), ["splash_demo"]) == ["splash_demo/__init__.py", "splash_demo/cli.py"]
    with zipfile.ZipFile(wheel) as zf:
        got = {n: zf.read(n) for n in zf.namelist()}
    assert sorted(got) == sorted(set(files) - {"splash_demo/__init__.py", "splash_demo/cli.py"} | {dist + "/RECORD"})
    assert got[dist + "/entry_points.txt"] == b"[splash.commands]\ndemos = splash.demos.cli:demos\n"
    assert got[dist + "/top_level.txt"] == b"splash\nsplash_demos_like\n"
    rows = got[dist + "/RECORD"].decode().splitlines()
    assert rows == [_record_line(n, got[n]) for n in files if n in got] + [dist + "/RECORD,,"]
    assert strip_packages(str(wheel), ["splash_demo"]) == []   # nothing left to strip: the file is untouched


def test_verify_names_a_missing_or_added_file_and_a_damaged_manifest(tmp_path):
    from moos_missions.bundle.manifest import write_manifest
    (tmp_path / "a.txt").write_text("a")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "b.txt").write_text("b")
    write_manifest(str(tmp_path), {"targets": []})
    assert read_manifest(str(tmp_path))["files"].keys() == {"a.txt", "sub/b.txt"}
    (tmp_path / "sub" / "b.txt").unlink()
    (tmp_path / "new.txt").write_text("n")
    res = CliRunner().invoke(mission, ["verify", str(tmp_path), "--json"])
    assert res.exit_code == 1
    assert json.loads(res.output)["differences"] == ["sub/b.txt: missing",
                                                     "new.txt: not in the manifest (added after packaging)"]
    text = (tmp_path / "manifest.json").read_text()
    (tmp_path / "manifest.json").write_text(text.replace('"size": 1', '"size": 2', 1))
    res = CliRunner().invoke(mission, ["verify", str(tmp_path)])
    assert res.exit_code == 1 and "manifest.json: damaged or edited" in res.output
