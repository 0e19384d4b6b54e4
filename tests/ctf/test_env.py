"""The PettingZoo wrapper: passes PettingZoo's own API test and matches the array engine step for step."""
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from splash.ctf import NOOP, CTFConfig
from splash.ctf.env import CTFParallelEnv
from splash.ctf.game import CTFGame
from splash.ctf.observation import normalize
from splash.ctf.policy import make_policy


def test_passes_pettingzoo_parallel_api_test_through_the_end_of_a_game():
    env = CTFParallelEnv(CTFConfig(max_time=20.0))     # 200 steps: truncation is reached
    parallel_api_test(env, num_cycles=400)
    assert env.agents == []


def test_passes_with_default_settings_and_raw_observations():
    parallel_api_test(CTFParallelEnv(normalize_obs=False), num_cycles=300)


def test_same_seed_same_episode_by_pettingzoo_seed_test():
    parallel_seed_test(lambda: CTFParallelEnv(CTFConfig(max_time=15.0)), num_cycles=200)


def test_ids_and_spaces_follow_pyquaticus_2024():
    env = CTFParallelEnv()
    assert env.possible_agents == [0, 1, 2, 3]
    assert env.action_space(0).n == 17
    space = env.observation_space(3)
    assert space.shape == (41,) and space.low.min() == -1.0 and space.high.max() == 1.0
    obs, infos = env.reset(seed=0)
    assert set(obs) == set(infos) == {0, 1, 2, 3}
    assert all(space.contains(o) for o in obs.values())
    assert np.allclose(obs[0], normalize(env.config, infos[0]["unnorm_obs"]), atol=1e-6)


def test_global_state_is_the_2024_irl_vector():
    env = CTFParallelEnv()
    _, infos = env.reset(seed=0)
    state = env.state()
    assert state.shape == (34,) and env.state_space.contains(state)
    assert np.array_equal(infos[2]["global_state"], state)
    # blue agent 0 at reset: (120, 26.67) heading -90, untagged, on side, cooldown full (ctf.md §1.13)
    x, y, heading, has_flag, on_side, cooldown, tagged = state[:7]
    assert x == pytest.approx((120 - 80) / 90) and y == pytest.approx((80 / 3 - 40) / 50)
    assert heading == pytest.approx(-0.5)
    assert (has_flag, on_side, cooldown, tagged) == (-1.0, 1.0, 1.0, -1.0)
    assert state[28:30] == pytest.approx([(140 - 80) / 90, 0.0])        # blue flag home
    assert state[32:] == pytest.approx([-1.0, -1.0])                    # no captures yet


def test_env_steps_exactly_like_the_array_engine():
    cfg = CTFConfig(max_time=30.0)
    env = CTFParallelEnv(cfg, seed=4)
    env.reset()
    game = CTFGame(cfg, n_games=1, seed=4)
    game.reset()
    rng = np.random.default_rng(0)
    for _ in range(120):
        acts = rng.integers(0, 17, size=4)
        obs, *_ = env.step({0: acts[0], 1: acts[1], 3: acts[3]})    # agent 2 missing -> no-op
        acts[2] = NOOP
        game.step(acts[None, :])
    assert np.allclose(env.game.pos, game.pos)
    assert np.allclose(obs[1], game.observe(normalized=True)[0, 1], atol=1e-6)


def test_capture_rewards_the_scoring_team_and_ends_the_game():
    cfg = CTFConfig(max_time=200.0, max_score=1)
    env = CTFParallelEnv(cfg)
    obs, infos = env.reset(seed=0)
    blue = [make_policy("attacker:hard", cfg, a, 1, 0) for a in (0, 1)]
    total = {a: 0.0 for a in env.possible_agents}
    while env.agents:
        actions = {a: int(blue[a].act(infos[a]["unnorm_obs"][None])[0]) for a in (0, 1)}
        actions.update({2: NOOP, 3: NOOP})
        obs, rew, term, trunc, infos = env.step(actions)
        for a, r in rew.items():
            total[a] += r
    assert total == {0: 1.0, 1: 1.0, 2: -1.0, 3: -1.0}
    assert all(term.values()) and not any(trunc.values())
    with pytest.raises(RuntimeError, match="reset"):
        env.step({0: NOOP})


def test_bad_input_is_refused_clearly():
    with pytest.raises(ValueError, match="render_mode"):
        CTFParallelEnv(render_mode="human")
    env = CTFParallelEnv()
    env.reset()
    with pytest.raises(KeyError, match="unknown agent"):
        env.step({7: 4})
    for action in (4.7, "4", None):
        with pytest.raises(ValueError, match="action of agent 1"):
            env.step({0: 4, 1: action})
    with pytest.raises(ValueError, match=r"index 17 at position \[0, 3\]"):
        env.step({3: 17})
    assert env.game.time[0] == 0.0          # nothing moved


def test_rgb_array_render_is_a_picture_of_the_game_so_far():
    env = CTFParallelEnv(CTFConfig(max_time=10.0), render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(20):
        env.step({a: 4 for a in env.agents})
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape[2] == 3 and frame.shape[0] > 300
    assert CTFParallelEnv().render() is None
