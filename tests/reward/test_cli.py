import json

import numpy as np
import pytest
from click.testing import CliRunner

from splash.cli import main


def _run(*args):
    return CliRunner().invoke(main, ["reward", *args], catch_exceptions=False)


def test_dry_run_prints_the_paper_plan():
    r = _run("experiment", "--preset", "paper", "--dry-run", "--json")
    assert r.exit_code == 0, r.output
    plan = json.loads(r.output)
    assert plan["pairs_before_pruning"] == 256_000
    assert [b["name"] for b in plan["bins"]] == ["0.50", "0.67", "0.83", "1.00", "noop", "0.00", "0.10", "0.25"]
    assert {b["rollouts"] for b in plan["bins"]} == {100}
    assert plan["split"] == {"train": 0.8, "validation": 0.2} and plan["max_time"] == 750.0


def test_help_explains_every_stage():
    r = _run("--help")
    for cmd in ("experiment", "rollouts", "pairs", "train", "evaluate", "score"):
        assert cmd in r.output


@pytest.mark.slow
def test_stages_end_to_end_on_tiny_rollouts(tmp_path):
    ro = tmp_path / "ro"
    r = _run("rollouts", "--policy", "option:attack", "--games", "3", "--max-time", "12", "--out", str(ro),
             "--workers", "1", "--no-progress", "--json", "--seed", "2")
    assert r.exit_code == 0, r.output
    assert [s["name"] for s in json.loads(r.output)][:5] == ["0.50", "0.67", "0.83", "1.00", "noop"]
    r = _run("pairs", str(ro), "--json", "--train-frac", "0.67")
    assert r.exit_code == 0, r.output
    counts = json.loads(r.output)
    assert counts["before_pruning"] == 10 * 4 * 4          # C(5,2) bin pairs x (2 games x 2 agents)^2
    model = tmp_path / "splash.npz"
    r = _run("train", str(ro), "--out", str(model), "--epochs", "2", "--no-progress", "--json")
    assert r.exit_code == 0, r.output
    drex = tmp_path / "drex.npz"
    r = _run("train", str(ro), "--method", "drex", "--out", str(drex), "--epochs", "1", "--no-progress", "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["pairs"] == counts["before_pruning"]
    out = tmp_path / "ev"
    r = _run("evaluate", "--rollouts", str(ro), "--model", f"splash={model}", "--model", f"drex={drex}",
             "--out", str(out), "--json")
    assert r.exit_code == 0, r.output
    m = json.loads(r.output)
    assert set(m) == {"splash", "drex", "score_reference"} and {"validation", "unseen"} <= set(m["splash"])
    assert m["score_reference"]["event_sign_accuracy"] in (1.0, None) or np.isnan(m["score_reference"]["event_sign_accuracy"])
    assert (out / "fig3_extrapolation.png").stat().st_size > 0 and (out / "fig4_reward_over_game.png").exists()
    r = _run("score", str(model), str(ro / "0.00.npz"), "--json")
    assert r.exit_code == 0, r.output
    rows = json.loads(r.output)
    assert len(rows) == 3 and len(rows[0]["reward"]) == rows[0]["states"]
    # the experiment's side-by-side trainings (spawned workers reading the files) = the in-process ones
    from splash.reward import experiment as ex

    trajs, roles = ex.load_rollouts(str(ro))
    bank = ex.role_bank(trajs, roles, "train")
    train_mask, pruned, full = ex.load_pairs(str(ro / "pairs.npz"), bank)
    cfg = next(iter(trajs.values()))[0].config()
    here = ex.train_methods(bank, ex.fine_bank(str(ro), trajs, roles), train_mask, pruned, full, cfg,
                            str(tmp_path / "seq"), 0, 1.0, methods=["splash", "drex"], progress=False)
    there = ex.train_methods_parallel(str(ro), str(ro / "pairs.npz"), cfg, str(tmp_path / "par"), 0, 1.0,
                                      methods=["splash", "drex"], workers=2, progress=False)
    assert list(there) == ["splash", "drex"]
    assert {m: h["sha256"] for m, h in here.items()} == {m: h["sha256"] for m, h in there.items()}
    # a reward file is not a policy; a policy file is not a reward
    r = _run("rollouts", "--policy", f"bc:{model}", "--games", "1", "--max-time", "1", "--out", str(tmp_path / "x"),
             "--no-progress")
    assert r.exit_code != 0 and "kind" in r.output and "Traceback" not in r.output


def _demo(profile, team_size=2):
    from splash.ctf.config import CTFConfig
    from splash.trajectory import Trajectory

    cfg = CTFConfig(profile=profile, team_size=team_size)
    T, A = 3, team_size
    return Trajectory.build(cfg, np.zeros((T, A, cfg.obs_dim)), np.zeros((T, A), int), np.zeros((T, A), int),
                            np.arange(T) * 0.1, seed=0, team=0, agents=list(range(A)), initial_state={},
                            captures={"blue": 0, "red": 0}, psi=0, eta=0, source="demo")


def test_demonstrations_of_mixed_settings_are_refused_by_name(tmp_path):
    from splash.trajectory import save_trajectories

    save_trajectories(str(tmp_path / "a.npz"), [_demo("splash2024"), _demo("heron")])
    r = _run("experiment", "--demos", str(tmp_path), "--out", str(tmp_path / "out"), "--no-progress")
    assert r.exit_code != 0 and "demonstration 1 is profile heron" in r.output and "Traceback" not in r.output
    r = _run("experiment", "--demos", str(tmp_path / "a.npz"))
    assert r.exit_code == 2 and "--out" in r.output


def test_stage_commands_name_what_is_missing(tmp_path):
    r = _run("pairs", str(tmp_path))
    assert r.exit_code != 0 and "rollouts.json" in r.output
