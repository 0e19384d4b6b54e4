"""`OptionGames`: a held option plays exactly as `OptionLevelPolicy` plays it; opponents share the
games; a finished game restarts; the VecEnv reports its end as SB3 expects."""
import dataclasses

import numpy as np

from splash.ctf.actions import action_map, joint_actions
from splash.ctf.game import CTFGame
from splash.ctf.policy import make_policy
from splash.options import OPTION_INDEX
from splash.rl.env import CTFVecEnv
from splash.rl.games import OptionGames
from splash.rl.reward import ScoreReward
from tests.rl.helpers import CFG


def test_held_options_play_as_the_option_policies():
    names = ("attack", "guard")
    games = OptionGames(CFG, ["heuristic:medium"], 3, decision_steps=5, seed=4)
    ref = CTFGame(CFG, n_games=3, seed=4)
    ref.reset(varied=True)
    blue = [make_policy(f"option:{n}", CFG, a, 3, 4) for a, n in enumerate(names)]
    red = [make_policy("heuristic:medium", CFG, 2 + a, 3, 4 + 7919) for a in range(2)]
    table = action_map(CFG)
    options = np.tile([OPTION_INDEX[n] for n in names], 3)
    for _ in range(4):
        games.decide(options)
        for _ in range(5):
            raw = ref.observe(normalized=False)
            ref.step(joint_actions(table, [p.act(raw[:, a]) for a, p in enumerate(blue + red)]))
    np.testing.assert_array_equal(games.game.pos, ref.pos)
    np.testing.assert_array_equal(games.obs, ref.observe(normalized=False)[:, :2].reshape(6, -1))


def test_opponents_share_the_games_and_finished_games_restart():
    cfg = dataclasses.replace(CFG, max_time=3.0)
    games = OptionGames(cfg, ["noop", "heuristic:hard"], 4, decision_steps=10, seed=0)
    assert games.opponent_of_game.tolist() == [0, 1, 0, 1]
    start = games.obs.copy()
    for k in range(3):
        d = games.decide(np.zeros(8, dtype=int))
        assert d.done.all() == (k == 2)
    assert not d.by_score.any()                        # the clock ended them
    assert not np.array_equal(d.final_obs, start)
    assert (games.game.steps == 0).all() and not games.game.done.any()    # restarted, fresh varied starts
    assert not np.array_equal(games.obs, start)


def test_vec_env_marks_the_end_as_truncation_for_a_learned_reward_only_on_the_clock():
    cfg = dataclasses.replace(CFG, max_time=2.0)
    env = CTFVecEnv(cfg, ["noop"], 2, 10, ScoreReward(), seed=0)
    env.reset()
    for _ in range(2):
        env.step_async(np.zeros(4, dtype=int))
        obs, rewards, dones, infos = env.step_wait()
    assert dones.all() and obs.shape == (4, cfg.obs_dim) and obs.dtype == np.float32
    assert all(i["TimeLimit.truncated"] for i in infos)     # time ran out: bootstrap
    assert all(i["terminal_observation"].shape == (cfg.obs_dim,) for i in infos)
    assert len(env.finished) == 2 and {f["opponent"] for f in env.finished} == {0}


def test_team_credit_pays_each_agent_its_teams_mean_and_agent_credit_its_own(tmp_path):
    from splash.rl.reward import LearnedReward
    from tests.rl.helpers import distance_reward

    path = distance_reward(tmp_path / "far.npz", +1.0)
    games = OptionGames(CFG, ["noop"], 3, decision_steps=1, seed=2)
    own = LearnedReward(path, CFG, credit="agent").raw(games.obs)
    team = LearnedReward(path, CFG, credit="team").raw(games.obs)
    assert len(set(np.round(own, 6))) == 6          # six agents, six distances
    np.testing.assert_allclose(team, np.repeat(own.reshape(3, 2).mean(axis=1), 2))
