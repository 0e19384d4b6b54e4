"""`splash field analyze`: the report opens offline in a real browser and shows figures and tables;
the export, grid, trajectories and scores are what they say."""
import os
import shutil
import signal
import subprocess

import numpy as np
import pandas as pd
import pytest

from field_tools.cli import field
from splash.trajectory import load_trajectories
from tests.field.conftest import has_flag_reward
from tests.moos.test_alogscan import _runner

pytestmark = pytest.mark.slow
CHROMIUM = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome") if shutil.which(n)), None)


@pytest.fixture(scope="module")
def analysis(small_game, tmp_path_factory):
    out = tmp_path_factory.mktemp("analysis")
    reward = has_flag_reward(str(out / "reward.npz"))
    result = _runner().invoke(field, ["analyze", str(small_game), "--reward", reward, "--out", str(out / "report")])
    assert result.exit_code == 0, result.output
    return out / "report"


def test_files_and_scores(analysis):
    export = pd.read_parquet(analysis / "export.parquet")
    assert list(export.columns)[:5] == ["time", "community", "variable", "source", "value"]
    assert set(export["community"]) == {"shoreside", "red_one", "red_two", "blue_one", "blue_two"}
    goal = export[export["variable"] == "CTF_GOAL"]
    assert goal["time"].round(2).tolist() == [477.80, 579.46]
    assert len(pd.read_csv(analysis / "export.csv")) == len(export)
    grid = pd.read_parquet(analysis / "grid.parquet")
    steps = grid["time"].nunique()
    assert np.allclose(np.diff(np.sort(grid["time"].unique())), 0.1)
    blue, red = load_trajectories(str(analysis / "trajectories.npz"))
    assert (blue.psi, blue.eta, red.psi, red.eta) == (1, 2, -1, -2)
    assert blue.raw_obs.shape == (steps, 2, 41) and blue.meta["source"] == "field"
    scores = pd.read_csv(analysis / "scores.csv")
    # blue_two carried the red flag from 100.03 to 104.63 (shoreside_events.txt): 46 grid steps at +1
    assert scores["blue_two"].sum() == pytest.approx(-steps + 2 * 46, abs=2)
    assert scores["red_one"].sum() == -steps                       # never had a flag


def test_report_is_self_contained(analysis):
    page = (analysis / "report.html").read_text()
    assert "http://" not in page and "https://" not in page
    assert page.count("<img ") >= 5 and page.count("src='data:image/png;base64,") == page.count("<img ")
    for title in ("Table I", "Per-agent scores", "Events", "Tracks on lat/lon", "Learned reward"):
        assert title in page


def _screenshot(page, png, profile):
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", f"--user-data-dir={profile}",
           "--window-size=1200,2400", f"--screenshot={png}", page.as_uri()]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return proc.returncode


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium here (the Makefile installs Debian's where it can)")
def test_report_renders_in_headless_chromium(analysis, tmp_path):
    import matplotlib.image
    png = tmp_path / "shot.png"
    assert _screenshot(analysis / "report.html", png, tmp_path / "profile") == 0
    img = (matplotlib.image.imread(str(png))[..., :3] * 255).round().astype(int)
    assert img.shape[:2] == (2400, 1200)
    white = (img >= 250).all(-1)
    assert 0.05 < 1.0 - white.mean() < 0.9                          # neither blank nor broken

    def share(rgb, tol=12):
        return (np.abs(img - np.array(rgb)).max(-1) <= tol).mean()
    assert share((31, 119, 180)) > 1e-4 and share((214, 39, 40)) > 1e-4   # the tracks figure's team colours
    assert share((238, 238, 238), tol=1) > 1e-4                           # table header cells
