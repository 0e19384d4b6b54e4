"""`splash bc train` / `splash bc eval` (= `splash policy eval`) end to end on small recorded options-level games."""
import json

import numpy as np
import pytest
from click.testing import CliRunner

from splash.runtime.model_file import files_sha256
from splash.cli import main
from splash.ctf import CTFConfig, CTFGame
from splash.ctf.policy import make_policy
from splash.options import OPTION_INDEX, option_actions
from splash.runtime import load_model
from splash.trajectory import Trajectory, save_trajectories

CFG = CTFConfig(max_time=30.0, max_score=2, varied_start=True)


def _record(n_games=3, seed=0):
    """Blue plays attack (agent 0) and guard (agent 1) against heuristic:easy; one trajectory per game."""
    game = CTFGame(CFG, n_games=n_games, seed=seed)
    game.reset()
    blue = [OPTION_INDEX["attack"], OPTION_INDEX["guard"]]
    red = [make_policy("heuristic:easy", CFG, a, n_games, seed) for a in (2, 3)]
    raws, options, actions = [], [], []
    while not game.done.all():
        raw = game.observe(normalized=False)
        opt = np.tile(blue, (n_games, 1))
        act = np.stack([option_actions(CFG, opt[:, i], raw[:, i]) for i in range(2)], 1)
        raws.append(raw[:, :2]), options.append(opt), actions.append(act)
        game.step(np.concatenate([act, np.stack([p.act(raw[:, a]) for a, p in zip((2, 3), red)], 1)], 1))
    raws.append(game.observe(normalized=False)[:, :2])
    options.append(np.full((n_games, 2), -1)), actions.append(np.full((n_games, 2), -1))
    raw, opt, act = np.stack(raws, 1), np.stack(options, 1), np.stack(actions, 1)
    time = np.arange(raw.shape[1]) * CFG.step_dt
    return [Trajectory.build(CFG, raw[g], opt[g], act[g], time, seed=seed, team=0, agents=[0, 1],
                             initial_state=None, captures={"blue": 0, "red": 0}, psi=0, eta=0, source="demo")
            for g in range(n_games)]


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    folder = tmp_path_factory.mktemp("demos")
    for k, traj in enumerate(_record()):
        save_trajectories(str(folder / f"demo_{k:03d}.npz"), [traj])
    return folder


def _run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def _train(demos, out, kind="options", seed=0):
    res = _run("bc", "train", demos, "--kind", kind, "--seed", seed, "--out", out, "--epochs", 2, "--json",
               "--no-progress")
    assert res.exit_code == 0, res.output
    return json.loads(res.output)


def test_train_writes_a_reproducible_runtime_file_with_provenance(demos, tmp_path):
    a = _train(demos, tmp_path / "a.npz")
    b = _train(demos, tmp_path / "b.npz")
    c = _train(demos, tmp_path / "c.npz", seed=1)
    assert a["sha256"] == b["sha256"] != c["sha256"]
    model = load_model(tmp_path / "a.npz", kind="options_policy")
    prov = model.meta["provenance"]
    files = sorted(str(p) for p in demos.glob("*.npz"))
    assert prov["demos_sha256"] == files_sha256(files) and prov["seed"] == 0 and prov["trajectories"] == 3
    assert prov["rows"] == a["rows"] == 3 * 2 * CFG.max_steps       # final rows carry no label
    assert model.meta["options"][0] == "attack" and model.obs_layout["high"][18] == 2.0
    assert a["final_accuracy"] > 0.9   # attack vs guard is told apart by where the agent is


def test_options_policy_follows_its_argmax(demos, tmp_path):
    _train(demos, tmp_path / "p.npz")
    model = load_model(tmp_path / "p.npz")
    game = CTFGame(CFG, n_games=16, seed=5)
    game.reset()
    raw = game.observe(normalized=False)[:, 1]
    policy = make_policy(f"bc:{tmp_path / 'p.npz'}", CFG, 1, 16, seed=0)
    commands = policy.act(raw)
    assert commands.shape == (16, 2) and commands.dtype.kind == "f"
    assert np.array_equal(policy.last_option, model.forward(model.normalize(raw)).argmax(1))
    sampled = make_policy(f"bc-sample:{tmp_path / 'p.npz'}", CFG, 1, 16, seed=0)
    sampled.act(raw)
    assert ((sampled.last_option >= 0) & (sampled.last_option < 7)).all()


def test_vanilla_train_and_eval_json(demos, tmp_path):
    _train(demos, tmp_path / "v.npz", kind="vanilla")
    assert load_model(tmp_path / "v.npz").meta["actions"] == [16, 4, 1, 7]
    res = _run("bc", "eval", tmp_path / "v.npz", "--games", 3, "--max-time", 15, "--json", "--no-progress")
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["games"] == 3 and out["wins"] + out["losses"] + out["draws"] == 3
    assert out["kind"] == "vanilla_policy" and out["varied_start"] and out["choice"] == "greedy"
    same = _run("policy", "eval", tmp_path / "v.npz", "--games", 3, "--max-time", 15, "--json", "--no-progress")
    assert same.exit_code == 0 and json.loads(same.output) == out     # the new name, the same command
    table = _run("bc", "eval", tmp_path / "v.npz", "--games", 2, "--max-time", 5, "--sample", "--no-progress")
    assert "wins" in table.output and "sample" in table.output and "varied start" in table.output


def test_bad_inputs_are_named_without_tracebacks(demos, tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    res = CliRunner().invoke(main, ["bc", "train", str(bad), "--kind", "options", "--out", str(tmp_path / "x.npz")])
    assert res.exit_code == 1 and "bad.npz: not a trajectory file" in res.output
    assert not (tmp_path / "x.npz").exists()
    res = CliRunner().invoke(main, ["bc", "eval", str(bad), "--games", "1"])
    assert res.exit_code == 2 and "bad.npz: not a runtime file (not an .npz archive" in res.output
    _train(demos, tmp_path / "p.npz")
    res = CliRunner().invoke(main, ["bc", "eval", str(tmp_path / "p.npz"), "--opponent", "heuristic:nope"])
    assert res.exit_code == 2 and "unknown policy spec 'heuristic:nope'" in res.output
