"""The view's commands: what they say before serving (no browser, no server started)."""
import click
import pytest
from click.testing import CliRunner

from field_tools.view.cli import _geometry, _loud_bind


def _said(bind: str, control: bool) -> str:
    @click.command()
    def cmd() -> None:
        _loud_bind(bind, 8080, control)
    return CliRunner().invoke(cmd, []).stderr


def test_bind_beyond_loopback_is_said_loudly():
    assert _said("127.0.0.1", True) == "" and _said("::1", True) == "" and _said("localhost", False) == ""
    text = _said("0.0.0.0", False)
    assert "WARNING: --bind 0.0.0.0" in text and "anyone there sees the game" in text and "DEPLOY" not in text
    assert "ANYONE THERE CAN PRESS DEPLOY, RETURN AND STOP" in _said("192.168.14.199", True)


def test_field_from_mission_preset_or_default(tmp_path):
    geometry, warnings = _geometry(None, "charles-2025")
    assert geometry.field.name == "charles-2025" and warnings == []
    geometry, warnings = _geometry(None, None)
    assert geometry.field.name == "popolopen" and "assuming the 160 x 80 Popolopen field" in warnings[0]
    with pytest.raises(click.BadParameter, match="nowhere is not one of"):
        _geometry(None, "nowhere")
    with pytest.raises(click.BadParameter, match="missing.moos"):
        _geometry(str(tmp_path / "missing.moos"), None)


def test_watch_refuses_a_bad_shore():
    from moos_missions.cli import mission
    result = CliRunner().invoke(mission, ["watch", "--shore", "host:notaport"])
    assert result.exit_code == 2 and "--shore" in result.output and "HOST[:PORT]" in result.output


@pytest.mark.slow
def test_the_page_is_in_the_wheel(tmp_path):
    """The static page is a folder, not a package: the install must still carry it (package_data)."""
    import shutil
    import subprocess
    import sys
    import zipfile

    from tests.test_layers import ROOT
    source = tmp_path / "src"   # a copy: setuptools leaves build/ where it builds
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(".git", ".venv", "logs", "out", "build", "*.egg-info",
                                                                "__pycache__", ".hypothesis", "mutants"))
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", str(source),
                    "-w", str(tmp_path)], check=True, capture_output=True, timeout=300)
    wheel = next(tmp_path.glob("splash_moos-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"field_tools/view/static/index.html", "field_tools/view/static/view.js",
            "field_tools/view/static/view.css"} <= names
