"""`splash rl experiment --preset tiny` end to end, and killed mid-run then resumed (slow)."""
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from splash.demos.generate import demo_config, generate_demos
from splash.rl.experiment import EVAL_OPPONENTS, RUNS
from splash.runtime import load_model
from splash.trajectory import save_trajectories


def _cmd(demos, out):
    return [sys.executable, "-m", "splash.cli", "rl", "experiment", "--preset", "tiny", "--demos", demos, "--out", out,
            "--workers", "2", "--no-progress", "--json"]


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    folder = tmp_path_factory.mktemp("demos")
    for k, traj in enumerate(generate_demos(3, seed=0, cfg=demo_config(max_time=30.0))):
        save_trajectories(str(folder / f"demo_{k:03d}.npz"), [traj])
    return str(folder)


def _run(cmd, timeout=900):
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except BaseException:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise
    return proc.returncode, out, err


@pytest.mark.slow
def test_experiment_end_to_end_then_killed_and_resumed(demos, tmp_path):
    out = str(tmp_path / "exp")
    # first run: killed (the whole process group, its workers too) once an RL run has checkpointed
    proc = subprocess.Popen(_cmd(demos, out), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    ckpts = [os.path.join(out, "rl", n, "policy.npz.ckpt.pt") for n in RUNS]
    try:
        deadline = time.time() + 600
        while time.time() < deadline and proc.poll() is None and not any(os.path.exists(c) for c in ckpts):
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert any(os.path.exists(c) for c in ckpts), "no RL run checkpointed before the deadline"
    assert not os.path.exists(os.path.join(out, "results.json"))
    code, stdout, err = _run(_cmd(demos, out))
    assert code == 0, err
    results = json.loads(stdout)
    assert set(results["runs"]) == set(RUNS)
    for name in RUNS:
        run = results["runs"][name]
        assert run["agent_steps"] >= 6000
        model = load_model(run["policy"], kind="options_policy")
        assert model.meta["decision_steps"] == 10
        reward = model.meta["provenance"]["reward"]
        if name == "score":
            assert reward["reward"] == "score"
        else:
            assert reward["sha256"] == load_model(results["rewards"][name], kind="reward").sha256
        assert model.meta["provenance"]["init_sha256"] == load_model(results["options_bc"]).sha256
    resumed = [json.load(open(os.path.join(out, "rl", n, "done.json")))["resumed_at"] for n in RUNS]
    assert any(r > 0 for r in resumed), resumed        # the killed run went on from its checkpoint
    held = load_model(os.path.join(out, "options_bc_held.npz"), kind="options_policy")
    bc = load_model(results["options_bc"])
    assert held.meta["decision_steps"] == 10 and held.meta["held_from"]["sha256"] == bc.sha256
    assert all((w == w0).all() for (w, _), (w0, _) in zip(held.layers, bc.layers))     # the same network
    for policy in ["options_bc", "options_bc_held"] + [f"rl_{n}" for n in RUNS]:
        for opp in EVAL_OPPONENTS:
            cell = results["cells"][f"{policy}|{opp}"]
            assert cell["games"] == 2 and cell["wins"] + cell["losses"] + cell["draws"] == 2
    md = open(os.path.join(out, "results.md")).read()
    assert "rl_splash" in md and "heuristic:hard" in md
    assert os.path.getsize(os.path.join(out, "curves.png")) > 1000
    # a third run finds everything done and changes nothing
    before = os.path.getmtime(os.path.join(out, "rl", "splash", "policy.npz"))
    code, stdout, err = _run(_cmd(demos, out))
    assert code == 0, err
    assert json.loads(stdout)["cells"] == results["cells"]
    assert os.path.getmtime(os.path.join(out, "rl", "splash", "policy.npz")) == before
    # the same folder asked for other RL runs: refused by name, nothing changed
    code, stdout, err = _run(_cmd(demos, out) + ["--roles", "agent"])
    assert code == 2 and "holds an RL run with roles shared" in err, err
    assert os.path.getmtime(os.path.join(out, "rl", "splash", "policy.npz")) == before
    # the same folder asked for another hold: refused by name
    code, stdout, err = _run(_cmd(demos, out) + ["--decision-steps", "20"])
    assert code == 2 and "decision steps 10; this experiment asks" in err, err
    # per-agent roles from scratch, holding an option 2 s, on the first run's options-BC and rewards:
    # one file per agent
    other = str(tmp_path / "roles")
    code, stdout, err = _run(_cmd(demos, other) + ["--roles", "agent", "--init", "scratch", "--decision-steps", "20",
                                                   "--bc", results["options_bc"], "--rewards",
                                                   os.path.join(out, "reward")])
    assert code == 0, err
    roles = json.loads(stdout)
    assert (roles["roles"], roles["init"]) == ("agent", "scratch")
    for name in RUNS:
        files = roles["runs"][name]["policy"].split(",")
        assert [os.path.basename(f) for f in files] == ["policy.agent0.npz", "policy.agent1.npz"]
        for k, f in enumerate(files):
            model = load_model(f, kind="options_policy")
            assert model.meta["team_agent"] == k and model.meta["provenance"]["init"] is None
            assert model.meta["decision_steps"] == 20
            assert model.meta["provenance"]["settings"]["gamma"] == pytest.approx(0.99 ** 2)    # 0.99 a second
    assert load_model(os.path.join(other, "options_bc_held.npz")).meta["decision_steps"] == 20
    assert all(roles["cells"][f"rl_{n}|{o}"]["games"] == 2 for n in RUNS for o in EVAL_OPPONENTS)
    md = open(os.path.join(other, "results.md")).read()
    assert "roles agent, RL from scratch, an option held 20 engine steps" in md, md
    # a larger budget: the finished runs go on from their checkpoints, their cells are played again,
    # options-BC's are kept
    cell = lambda n: os.path.join(other, "eval", f"{n}_vs_heuristic_hard.json")   # noqa: E731
    kept, replayed = os.path.getmtime(cell("options_bc")), os.path.getmtime(cell("rl_splash"))
    longer = _cmd(demos, other) + ["--roles", "agent", "--init", "scratch", "--decision-steps", "20", "--bc",
                                   results["options_bc"], "--rewards", os.path.join(out, "reward")]
    code, stdout, err = _run(longer + ["--steps", "0"])
    assert code == 2 and "steps: 0 must be > 0" in err, err
    code, stdout, err = _run(longer + ["--steps", "12000"])
    assert code == 0, err
    more = json.loads(stdout)
    for name in RUNS:
        assert more["runs"][name]["agent_steps"] >= 12000 > roles["runs"][name]["agent_steps"]
        assert json.load(open(os.path.join(other, "rl", name, "done.json")))["resumed_at"] > 0
    assert os.path.getmtime(cell("options_bc")) == kept and os.path.getmtime(cell("rl_splash")) > replayed
    assert json.load(open(cell("rl_splash")))["sha256"] == more["runs"]["splash"]["sha256"]


def test_a_longer_hold_keeps_the_horizon_and_the_rollout_s_game_time():
    from splash.rl.experiment import PRESETS, rl_settings, with_hold

    paper = PRESETS["paper"]
    assert with_hold(paper, 10) is paper
    ten = with_hold(paper, 100)                  # 10 s: 8 decisions a slot (not 3), four minibatches
    assert (ten.decision_steps, ten.n_steps, ten.batch_size) == (100, 8, 512)
    assert ten.eval_every == 32                  # 2.5x the agent-steps an update: a curve point as often
    s = rl_settings(ten, "splash2024", 2, "agent")
    assert (s.decision_steps, s.n_steps, s.batch_size, s.roles) == (100, 8, 512, "agent")
    assert s.gamma == pytest.approx(0.99 ** 10, abs=1e-6)
    assert rl_settings(paper, "splash2024", 2).gamma == 0.99      # the 1 s default unchanged (checkpoints keep)
