"""`splash demo` end to end at the tiny scale: every step's output exists and agrees with the step
before it (demos -> BC provenance -> rollouts of that policy -> the game played by it -> the logs'
score and the reward curve of step 3's model in the report), and a second run reuses everything."""
import glob
import json
import os
import re
import signal
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from splash_demo.settings import STEPS
from splash.runtime.model_file import files_sha256


def _splash_demo(out, *extra):
    """`splash demo` in its own process group, as a user runs it (one BLAS thread: numpy not yet
    imported); on a timeout the whole group (rollout workers, game communities) is killed."""
    cmd = [sys.executable, "-m", "splash.cli", "demo", "--out", out, "--preset", "tiny", "--no-progress", *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        stdout, stderr = proc.communicate(timeout=1200)
    except BaseException:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise
    return subprocess.CompletedProcess(cmd, proc.returncode, stdout, stderr)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("demo"))
    proc = _splash_demo(out, "--json")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out, json.loads(proc.stdout)


def _step(out, step):
    with open(os.path.join(out, step, "step.json")) as fh:
        return json.load(fh)


def test_splash_demo_is_the_demo_command_of_the_program():
    from importlib.metadata import entry_points

    from click.testing import CliRunner

    from splash.cli import main

    assert {e.name: e.value for e in entry_points(group="splash.commands")}["demo"] == "splash_demo.cli:demo"
    res = CliRunner().invoke(main, ["demo", "--help"])
    assert res.exit_code == 0 and "--preset [paper|small|tiny]" in res.output and "OUT/6_field" in res.output


@pytest.mark.slow
def test_every_step_wrote_its_outputs(run):
    out, summary = run
    for step in STEPS:
        manifest = _step(out, step)
        assert manifest["outputs"], step
        for path in manifest["outputs"].values():
            assert os.path.exists(path), (step, path)
    page = os.path.join(out, "report", "index.html")
    text = open(page, encoding="utf-8").read()
    assert text.count("<img") >= 3 and "data:image/png;base64," in text   # figures embedded: one file
    assert "Events" in text and "Table I" in text
    assert all(summary["checks"].values()), summary["checks"]


@pytest.mark.slow
def test_each_step_agrees_with_the_one_before(run):
    from moos_missions.moos.alog import iter_records
    from splash.runtime import load_model

    out, summary = run
    demos = _step(out, "1_demos")["result"]
    assert len(demos["files"]) == demos["games"] == 3
    # 2: the BC files were trained on exactly these demonstration files
    options = load_model(_step(out, "2_bc")["outputs"]["options_bc"], kind="options_policy")
    assert options.meta["provenance"]["demos_sha256"] == files_sha256(demos["files"])
    # 3: the rollouts are of that options-BC file
    with open(os.path.join(out, "3_reward", "rollouts", "rollouts.json")) as fh:
        assert json.load(fh)["policy"] == "bc:" + _step(out, "2_bc")["outputs"]["options_bc"]
    # 4: RL paid by step 3's SPLASH file, started from that options-BC; the better of the two vs hard flies
    rl = _step(out, "4_rl")
    policy = load_model(rl["outputs"]["policy"], kind="options_policy")
    splash = load_model(os.path.join(out, "3_reward", "models", "splash.npz"), kind="reward")
    assert policy.meta["provenance"]["reward"]["sha256"] == splash.sha256
    assert policy.meta["provenance"]["init_sha256"] == options.sha256
    wins = {k: e["wins"] for k, e in rl["result"]["evaluations"].items()}
    assert rl["result"]["flies"] == ("rl" if wins["rl"] > wins["options_bc"] else "options_bc")
    flown = load_model(rl["outputs"]["flies"], kind="options_policy")
    assert flown.sha256 == (policy if rl["result"]["flies"] == "rl" else options).sha256
    assert summary["flew"] == rl["result"]["flies"] and summary["why"] in open(
        os.path.join(out, "report", "index.html"), encoding="utf-8").read().replace("&#x27;", "'")
    # 5: the blue players loaded the file that flies (POLICY_MODEL in their logs), red the heuristic
    blue_logs = glob.glob(os.path.join(out, "5_game", "logs", "LOG_*_BLUE_*", "*.alog"))
    assert len(blue_logs) == 2
    for alog in blue_logs:
        models = [r.value for r in iter_records(alog) if r.var == "POLICY_MODEL"]
        assert models and flown.sha256 in models[0], (alog, models)
    assert len(_step(out, "5_game")["result"]["logdirs"]) == 5   # shoreside + 4 players


@pytest.mark.slow
def test_report_score_and_reward_come_from_the_logs_and_step3(run):
    from field_tools.cli import load_game
    from field_tools.game import grid
    from field_tools.scores import load_reward, score
    from splash.runtime import load_model

    out, summary = run
    game = load_game([os.path.join(out, "5_game", "logs")], quiet=True)
    logged = game.summary()["captures"]
    printed = {t: _step(out, "5_game")["result"][t]["captures"] for t in ("blue", "red")}
    assert logged == printed == summary["log_score"] == summary["game_score"]
    page = open(os.path.join(out, "report", "index.html"), encoding="utf-8").read()
    table_one = re.search(r"<h2>Table I</h2>(.*?)</table>", page, flags=re.S).group(1)
    for team in ("blue", "red"):
        row = re.search(rf"<tr><td>{team}</td><td>[^<]*</td><td>(\d+)</td>", table_one)
        assert int(row.group(1)) == logged[team], team
    # the reward curve: step 3's SPLASH model, by hash and by value
    model_path = os.path.join(out, "3_reward", "models", "splash.npz")
    sha = load_model(model_path, kind="reward").sha256
    assert summary["reward_sha256"] == sha and f"sha256 {sha}" in page
    scores = score(game, grid(game, 10.0), load_reward(model_path), model_path)
    written = pd.read_csv(os.path.join(out, "6_field", "scores.csv"))
    # float32 forward passes: batch blocking (BLAS threads) moves the last digits, another model all of them
    assert np.allclose(written[scores.names].to_numpy(), scores.reward, rtol=1e-4, atol=1e-5, equal_nan=True)


@pytest.mark.slow
def test_second_run_reuses_every_step(run):
    out, summary = run
    before = {s: _step(out, s)["finished"] for s in STEPS}
    proc = _splash_demo(out)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.count("reused") == len(STEPS)
    assert {s: _step(out, s)["finished"] for s in STEPS} == before
