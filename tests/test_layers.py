"""The three packages import downward only (and none imports `splash_demo`, which sits above them all and
may import each), and what runs on a boat stays Python 3.9 compatible."""
import ast
import pathlib
import shutil
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]

# package -> packages it must never import
FORBIDDEN = {
    "splash": {"moos_missions", "field_tools", "splash_demo"},
    "moos_missions": {"field_tools", "splash_demo"},
    "field_tools": {"splash_demo"},
}

# what runs on a Heron backseat: Python 3.9, numpy as the only heavy dependency
BOAT_PATHS = ["splash/ctf", "moos_missions"]
BOAT_PATHS += ["splash/options"]   # h7a: the intra-option policies run on the backseat
BOAT_PATHS += ["splash/runtime"]   # h7b: the numpy runtime of trained networks runs on the backseat
BOAT_HEAVY_DEPS = {"torch", "pandas", "scipy", "gymnasium", "pettingzoo", "sklearn", "stable_baselines3"}
# modules inside boat paths that never run on a boat (plots, the RL env wrapper) and may import more
BOAT_EXEMPT = {"splash/ctf/render.py", "splash/ctf/env.py"}


def _imports(path: pathlib.Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.lineno, node.module.split(".")[0]


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_packages_import_downward_only(package):
    bad = []
    for path in (ROOT / package).rglob("*.py"):
        for lineno, mod in _imports(path):
            if mod in FORBIDDEN[package]:
                bad.append(f"{path.relative_to(ROOT)}:{lineno} imports {mod}")
    assert not bad, "\n".join(bad)


def _boat_files():
    for rel in BOAT_PATHS:
        for path in (ROOT / rel).rglob("*.py"):
            if str(path.relative_to(ROOT)) not in BOAT_EXEMPT:
                yield path


def test_boat_code_uses_numpy_only():
    bad = []
    for path in _boat_files():
        for lineno, mod in _imports(path):
            if mod in BOAT_HEAVY_DEPS:
                bad.append(f"{path.relative_to(ROOT)}:{lineno} imports {mod}")
    assert not bad, "\n".join(bad)


def test_boat_code_is_python39_compatible():
    vermin = shutil.which("vermin") or str(pathlib.Path(sys.executable).with_name("vermin"))
    if not pathlib.Path(vermin).exists():
        pytest.fail("vermin is part of the test extra and must be installed")
    files = [str(p) for p in _boat_files()]
    proc = subprocess.run(
        [vermin, "--no-tips", "--violations", "-t=3.9-", "--eval-annotations",
         "--backport", "dataclasses", "--backport", "typing", *files],
        capture_output=True, text=True,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
