"""The boat's install is lean: every boat module imports with only the core requirements.

A child interpreter refuses to import any top-level package that is neither the standard library,
our own, nor a core requirement of setup.cfg (or one of their dependencies), then imports every boat
module; a module that reaches for pandas, torch, ... fails the test with the import chain. The
same child shows that a CLI group whose extra is missing names the extra instead of a traceback.
The slow test of the offline bundle (tests/missions/test_bundle.py) repeats the import in a real
Python 3.9 venv that holds only the core wheels.
"""
import configparser
import json
import re
import subprocess
import sys
import textwrap
from importlib import metadata

import pytest

from tests.test_layers import BOAT_EXEMPT, BOAT_PATHS, ROOT

# boat modules outside BOAT_PATHS: the program and its two boat-side command groups
BOAT_EXTRA_MODULES = ["splash", "splash.cli", "splash.trajectory"]


def core_requirements() -> list:
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / "setup.cfg")
    lines = cfg["options"]["install_requires"].strip().splitlines()
    return [re.match(r"[A-Za-z0-9._-]+", line.strip()).group(0) for line in lines if line.strip()]


def _dist_closure(names: list) -> set:
    """The distributions ``names`` need, with their own (unconditional) requirements."""
    seen, todo = set(), list(names)
    while todo:
        name = todo.pop().lower()
        if name in seen:
            continue
        seen.add(name)
        for req in metadata.requires(name) or []:
            if "extra ==" not in req and (";" not in req or _marker_holds(req.split(";", 1)[1])):
                todo.append(re.match(r"[A-Za-z0-9._-]+", req).group(0))
    return seen


def _marker_holds(marker: str) -> bool:
    from packaging.markers import Marker
    return Marker(marker).evaluate()


def allowed_top_level() -> set:
    dists = _dist_closure(core_requirements())
    tops = {top for top, owners in metadata.packages_distributions().items()
            if any(o.lower() in dists for o in owners)}
    return tops | set(sys.stdlib_module_names) | {"splash", "moos_missions", "field_tools", "splash_demo", "tests"}


def boat_modules() -> list:
    mods = list(BOAT_EXTRA_MODULES)
    for rel in BOAT_PATHS:
        for path in sorted((ROOT / rel).rglob("*.py")):
            if str(path.relative_to(ROOT)) in BOAT_EXEMPT:
                continue
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods.append(".".join(parts))
    return mods


_GUARD = textwrap.dedent("""
    import importlib.abc, json, sys, traceback
    ALLOWED = set(json.loads(sys.argv[1]))

    class Refuse(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            top = name.split(".")[0]
            if top not in ALLOWED:
                raise ModuleNotFoundError("No module named %r (not a core requirement)" % top, name=top)
            return None

    sys.meta_path.insert(0, Refuse())
""")


def _run_guarded(body: str, *args: str) -> subprocess.CompletedProcess:
    code = _GUARD + textwrap.dedent(body)
    return subprocess.run([sys.executable, "-c", code, json.dumps(sorted(allowed_top_level())), *args],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)


def test_core_requirements_are_what_the_boat_needs():
    assert core_requirements() == ["numpy", "click", "tqdm"]


def test_every_boat_module_imports_with_only_the_core_requirements():
    mods = boat_modules()
    assert "moos_missions.apps.psplashagent" in mods and "splash.runtime.policy" in mods
    proc = _run_guarded("""
        import importlib
        bad = []
        for mod in sys.argv[2:]:
            try:
                importlib.import_module(mod)
            except ImportError:
                bad.append(mod + ":\\n" + traceback.format_exc(limit=-3))
        print("\\n".join(bad))
        sys.exit(1 if bad else 0)
    """, *mods)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_the_boat_side_commands_load_and_an_analysis_group_names_its_extra():
    proc = _run_guarded("""
        from click.testing import CliRunner
        from splash.cli import main
        r = CliRunner()
        out = {}
        for args in (["mission", "--help"], ["moos", "--help"], ["--help"], ["field", "--help"]):
            res = r.invoke(main, args)
            out[" ".join(args)] = [res.exit_code, res.output, repr(res.exception)]
        print(json.dumps(out))
    """)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["mission --help"][0] == 0 and "preflight" in out["mission --help"][1]
    assert out["moos --help"][0] == 0
    assert out["--help"][0] == 0 and "unavailable: needs splash-moos[field]" in out["--help"][1]
    code, text, exc = out["field --help"]
    assert code == 1 and "Traceback" not in text, exc
    assert "install splash-moos[field]" in text and "pandas is not installed" in text


@pytest.mark.parametrize("module, extra", [("pandas", "field"), ("torch", "train"), ("pygame", "demos"),
                                           ("gymnasium", "env"), ("pytest", "test"), ("nope_pkg", None)])
def test_a_missing_package_is_traced_to_its_extra(module, extra):
    from splash.cli import extra_for
    assert extra_for(module) == extra
