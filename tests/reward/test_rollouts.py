import numpy as np
import pytest

from splash.ctf.config import CTFConfig
from splash.options import OPTIONS
from splash.rollouts import BinSpec, EpsGreedy, noisy_policy, run_bins


def test_eps_greedy_has_the_probabilities_of_eq_5():
    n = 200_000
    base = lambda raw, norm: np.full(len(raw), 2)  # noqa: E731
    chooser = EpsGreedy(base, 0.5, np.random.default_rng(0))
    opt = chooser(np.zeros((n, 1)), np.zeros((n, 1)))
    freq = np.bincount(opt, minlength=len(OPTIONS)) / n
    k = len(OPTIONS)
    assert freq[2] == pytest.approx(1 - 0.5 + 0.5 / k, abs=0.005)
    assert np.delete(freq, 2) == pytest.approx(np.full(k - 1, 0.5 / k), abs=0.004)
    assert (EpsGreedy(base, 0.0, np.random.default_rng(1))(np.zeros((50, 1)), None) == 2).all()


def test_eps_per_game_and_noop_games():
    eps = np.array([0.0, 1.0, 0.3])
    noop = np.array([False, False, True])
    chooser = EpsGreedy(lambda raw, norm: np.full(len(raw), 1), eps, np.random.default_rng(0), noop)
    seen = np.stack([chooser(np.zeros((3, 1)), None) for _ in range(400)])
    assert (seen[:, 0] == 1).all() and (seen[:, 2] == OPTIONS.index("noop")).all()
    assert len(set(seen[:, 1])) == len(OPTIONS)
    with pytest.raises(ValueError, match="epsilon"):
        EpsGreedy(None, 1.5, np.random.default_rng(0))


def test_noise_only_over_options_level_policies():
    from splash.ctf.policy import make_policy

    cfg = CTFConfig()
    with pytest.raises(ValueError, match="not an options-level policy"):
        noisy_policy(make_policy("heuristic:easy", cfg, 0, 2, 0), 0.5, cfg, 2, 0, np.random.default_rng(0))


def test_rollouts_of_several_bins_share_an_engine_and_record_what_pairs_need():
    cfg = CTFConfig(max_time=8.0)
    bins = [BinSpec("0.50", 0.5, 3), BinSpec("noop", None, 2), BinSpec("0.00", 0.0, 2, "unseen", None)]
    res = run_bins(cfg, "option:attack", ["heuristic:easy"] * 2, bins, seed=4)
    trajs = res["trajectories"]
    assert {k: len(v) for k, v in trajs.items()} == {"0.50": 3, "noop": 2, "0.00": 2}
    t = trajs["0.50"][0]
    assert t.obs.shape == (cfg.max_steps // 4 + 1, 2, cfg.obs_dim)        # every 4 steps + the final state
    assert t.meta["eps"] == 0.5 and t.meta["bin"] == "0.50" and t.meta["downsample"] == 4
    assert {"seed", "eta", "psi", "initial_state"} <= set(t.meta)
    assert (trajs["noop"][0].option[:-1] == OPTIONS.index("noop")).all() and trajs["noop"][0].meta["eps"] is None
    # every rollout from its own varied start: no two games of a bin begin alike
    starts = [np.array(tr.meta["initial_state"]["pos"]) for tr in trajs["0.50"]]
    assert not np.allclose(starts[0], starts[1])
    assert trajs["0.50"][0].downsample(10).obs.shape[0] == len(range(0, cfg.max_steps // 4 + 1, 10))
    assert [s["name"] for s in res["summaries"]] == ["0.50", "noop", "0.00"]


def test_rollouts_of_a_team_given_one_policy_per_agent():
    cfg = CTFConfig(max_time=4.0)
    bins = [BinSpec("0.00", 0.0, 2, "unseen", None)]
    res = run_bins(cfg, "option:attack,option:guard", ["heuristic:easy"] * 2, bins, seed=4)
    t = res["trajectories"]["0.00"][0]
    assert (t.option[:-1, 0] == OPTIONS.index("attack")).all()
    assert (t.option[:-1, 1] == OPTIONS.index("guard")).all()
    assert t.meta["policy"] == "option:attack,option:guard"
    with pytest.raises(ValueError, match="3 policies given for a team of 2"):
        run_bins(cfg, "option:attack,option:guard,option:tag", ["heuristic:easy"] * 2, bins, seed=4)


def test_rollout_shards_carry_a_per_agent_rl_team(tmp_path):
    """A per-agent RL team (one file per agent, meta.team_agent) as the rollout policy: each shard gets
    both files' bytes and each agent its own file (the runtime refuses a file on another agent's slot)."""
    from tests.rl.helpers import random_options_policy
    from splash.rollouts import run_rollouts
    from splash.trajectory import load_trajectories

    cfg = CTFConfig(max_time=4.0)
    files = [random_options_policy(tmp_path / f"policy.agent{k}.npz", cfg=cfg, seed=k, meta={"team_agent": k})
             for k in range(2)]
    spec = ",".join(f"bc:{f}" for f in files)
    bins = [BinSpec("0.50", 0.5, 2, "train", None), BinSpec("0.00", 0.0, 1, "unseen", None)]
    summaries = run_rollouts(cfg, spec, ["heuristic:easy"] * 2, bins, str(tmp_path / "out"), seed=3, workers=2,
                             progress=False)
    assert [s["name"] for s in summaries] == ["0.50", "0.00"]
    t = load_trajectories(str(tmp_path / "out" / "0.50.npz"))[0]
    assert t.meta["policy"] == spec                                   # the files as given, not the shard's copies
    swapped = ",".join(f"bc:{f}" for f in files[::-1])
    with pytest.raises(ValueError, match="team_agent is 1"):
        run_rollouts(cfg, swapped, ["heuristic:easy"] * 2, bins, str(tmp_path / "bad"), workers=1, progress=False)
