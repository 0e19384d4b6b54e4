"""Demonstrations: the scripted demonstrator's games are recorded, saved, replayed and summarized;
the keyboard tool runs headless on scripted key events; the CLI reports clearly."""
import json
import os

import numpy as np
import pytest
from click.testing import CliRunner

from splash.cli import main
from splash.ctf.policy import make_policy
from splash.demos.demonstrator import REACTION_STEPS, ScriptedDemonstrator, demonstrator_policy
from splash.demos.generate import demo_config, generate_demos, replay, summarize
from splash.options import OPTIONS, OptionLevelPolicy
from splash.trajectory import load_trajectories

SHORT = demo_config(max_time=40.0)


@pytest.fixture(scope="module")
def demos():
    return generate_demos(3, "heuristic:easy", seed=0, cfg=SHORT)


def test_demonstrations_hold_the_whole_record(demos):
    assert len(demos) == 3
    for k, t in enumerate(demos):
        assert len(t) == SHORT.max_steps + 1 and t.raw_obs.shape[1:] == (2, SHORT.obs_dim)
        assert t.meta["source"] == "demo" and t.meta["team"] == 0 and t.meta["game"] == k
        assert "stand-in" in t.meta["demonstrator"] and t.meta["opponent"] == "heuristic:easy"
        assert t.config() == SHORT
        assert (t.option[:-1] >= 0).all() and (t.option[-1] == -1).all()
        assert set(np.unique(t.action[:-1]).tolist()) <= {16, 4, 1, 7}
        np.testing.assert_allclose(t.time[1], SHORT.step_dt)
    # the varied start: three different games
    assert len({tuple(np.round(t.meta["initial_state"]["pos"][0], 6)) for t in demos}) == 3


def test_a_demonstration_replays_row_for_row(demos, tmp_path):
    path = str(tmp_path / "d.npz")
    from splash.trajectory import save_trajectories
    save_trajectories(path, demos[1:2])
    stored = load_trajectories(path)[0]
    again, trace = replay(stored)
    np.testing.assert_array_equal(again.raw_obs, stored.raw_obs)
    np.testing.assert_array_equal(again.option, stored.option)
    np.testing.assert_array_equal(again.action, stored.action)
    assert again.meta["captures"] == stored.meta["captures"] and trace.n_steps == len(stored)


def test_summary_counts_outcomes_and_option_use(demos):
    s = summarize(demos)
    assert s["games"] == 3 and s["wins"] + s["losses"] + s["draws"] == 3
    assert sum(s["eta"].values()) == 3
    assert len(s["option_use"]) == 2
    for usage in s["option_use"]:
        assert list(usage) == list(OPTIONS) and abs(sum(usage.values()) - 1.0) < 1e-3
    team = {o: (s["option_use"][0][o] + s["option_use"][1][o]) / 2 for o in OPTIONS}
    assert team["guard"] + team["tag"] > 0.3 and team["flank"] > 0.15    # one defends, one attacks


def test_the_defender_is_the_agent_nearest_its_own_flag_not_a_slot():
    """Roles from the observation alone (BC sees nothing else): per game exactly one of two agents
    defends - the one nearer the own flag - and a flag carrier never does."""
    from splash.ctf import CTFGame
    from splash.ctf.observation import obs_index
    from splash.demos.demonstrator import defends

    cfg = demo_config()
    game = CTFGame(cfg, n_games=500, seed=3)
    game.reset(varied=True)
    raw = game.observe(normalized=False)
    d = np.stack([defends(cfg, raw[:, a]) for a in range(2)], 1)
    assert (d.sum(1) == 1).all()
    ix = obs_index(2)
    nearer = raw[:, 0, ix["own_home_distance"]] < raw[:, 1, ix["own_home_distance"]]
    np.testing.assert_array_equal(d[:, 0], nearer)
    carrying = raw[:, 0].copy()
    carrying[:, ix["has_flag"]] = 1.0
    assert not defends(cfg, carrying).any()
    mate_carries = raw[:, 0].copy()
    mate_carries[:, ix["teammate_0_has_flag"]] = 1.0
    assert defends(cfg, mate_carries).all()


def test_demonstrator_reacts_late_and_sometimes_errs():
    cfg = demo_config()
    from splash.ctf import CTFGame
    from splash.demos.demonstrator import defends
    game = CTFGame(cfg, n_games=2000, seed=1)
    both = game.observe(normalized=False)
    raw = np.where(defends(cfg, both[:, 0])[:, None], both[:, 1], both[:, 0])   # each game's attacker
    assert not defends(cfg, raw).any()
    chooser = ScriptedDemonstrator(cfg, 1, 2000, seed=5)
    first = chooser(raw, raw)
    assert (first == OPTIONS.index("flank")).mean() > 0.9       # on its own side it flanks (bar slips)
    held = [chooser(raw, raw) for _ in range(200)]
    wrong = np.mean([(h != first).mean() for h in held])
    assert 0.02 < wrong < 0.5                                     # a share of poor choices, not most
    # it grabs the flag: the switch to retreat comes after a human reaction time, not at once
    from splash.ctf.observation import obs_index
    carrying = raw.copy()
    carrying[:, obs_index(2)["has_flag"]] = 1.0
    retreat = OPTIONS.index("retreat")
    stream = np.stack([chooser(carrying, carrying) for _ in range(40)])
    took = np.argmax(stream == retreat, axis=0)
    lo, hi = REACTION_STEPS
    assert np.median(took) >= lo - 1 and np.mean((took >= lo - 1) & (took <= hi)) > 0.8
    assert isinstance(make_policy("demonstrator", cfg, 0, 4, 0), OptionLevelPolicy)
    with pytest.raises(ValueError, match="plays blue"):
        demonstrator_policy(cfg, 2, 4, 0)


@pytest.mark.slow
def test_generate_and_show_commands(tmp_path):
    out = str(tmp_path / "demos")
    runner = CliRunner()
    res = runner.invoke(main, ["demos", "generate", "--n", "2", "--max-time", "20", "--seed", "3",
                               "--out", out, "--json", "--no-progress"])
    assert res.exit_code == 0, res.output
    record = json.loads(res.output)
    assert record["games"] == 2 and "stand-in" in record["demonstrator"]
    assert sorted(os.listdir(out)) == ["demo_000.npz", "demo_001.npz"]
    res = runner.invoke(main, ["demos", "show", out, "--plot", str(tmp_path / "d.png"), "--game", "1"])
    assert res.exit_code == 0, res.output
    assert "2 demonstration(s)" in res.output and "agent 1 options" in res.output
    assert os.path.getsize(tmp_path / "d.png") > 1000
    # a damaged file is named and skipped; the good one is still shown
    with open(os.path.join(out, "demo_001.npz"), "r+b") as f:
        f.truncate(100)
    res = runner.invoke(main, ["demos", "show", out, "--json"])
    assert res.exit_code == 1
    assert "demo_001.npz" in res.stderr if hasattr(res, "stderr") else True
    assert json.loads(res.stdout.strip().splitlines()[-1])["games"] == 1


def test_bad_opponent_is_a_usage_error(tmp_path):
    res = CliRunner().invoke(main, ["demos", "generate", "--n", "1", "--opponent", "heuristic:best",
                                    "--out", str(tmp_path)])
    assert res.exit_code == 2 and "heuristic:best" in res.output and "Traceback" not in res.output


def test_keyboard_tool_headless_with_scripted_keys(tmp_path, monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    from splash.demos.record import run_recorder

    cfg = demo_config(max_time=15.0)
    script = [(0, "5"), (0, "w"), (40, "space"), (50, "space"), (80, "1"), (90, "e")]
    files = run_recorder(cfg, ["heuristic:easy"] * 2, 0, str(tmp_path), n_games=1, fps=0, script=script)
    assert files == [str(tmp_path / "human_000.npz")]
    t = load_trajectories(files[0])[0]
    assert len(t) == cfg.max_steps + 1 and "human" in t.meta["demonstrator"]
    guard, attack, flank, avoid = (OPTIONS.index(n) for n in ("guard", "attack", "flank", "avoid"))
    # frames 40-49 are paused, so frame f >= 50 is step f - 10
    np.testing.assert_array_equal(t.option[:70, 0], guard)
    np.testing.assert_array_equal(t.option[70:-1, 0], attack)
    np.testing.assert_array_equal(t.option[:80, 1], flank)
    np.testing.assert_array_equal(t.option[80:-1, 1], avoid)
    again, _ = replay(t)
    np.testing.assert_array_equal(again.raw_obs, t.raw_obs)
    # quitting mid-game saves nothing more; indices never overwrite
    files = run_recorder(cfg, ["heuristic:easy"] * 2, 0, str(tmp_path), n_games=1, fps=0,
                         script=[(5, "escape")])
    assert files == [] and sorted(os.listdir(tmp_path)) == ["human_000.npz"]
