"""The options interface: shapes, ranges, the 4-action set, and options next to discrete policies."""
import numpy as np
import pytest

from splash.ctf import CTFConfig, CTFGame
from splash.ctf.match import run_match
from splash.ctf.policy import make_policy
from splash.options import (LOW_LEVEL_ACTIONS, OPTIONS, FixedOption, OptionLevelPolicy, option_actions,
                            option_commands)


def _raw(cfg, n_games=64, seed=0):
    game = CTFGame(cfg, n_games=n_games, seed=seed)
    game.reset(random_init=True)
    game.has_flag[::5, 0] = True       # some carriers, some tagged agents, to reach every branch
    game.tagged[::7, 2] = True
    game.on_side[:, :] = game.pos[..., 0] >= cfg.scrimmage_x
    game.on_side[:, 2:] = game.pos[:, 2:, 0] <= cfg.scrimmage_x
    return game.observe(normalized=False)


def test_option_order_is_the_interface():
    assert OPTIONS == ("attack", "flank", "avoid", "retreat", "guard", "tag", "noop")
    assert LOW_LEVEL_ACTIONS == (16, 4, 1, 7)


@pytest.mark.parametrize("profile", ["splash2024", "heron"])
def test_every_option_gives_bounded_commands_and_a_paper_action(profile):
    cfg = CTFConfig(profile=profile)
    raw = _raw(cfg)
    for agent in range(cfg.n_agents):
        for k in range(len(OPTIONS)):
            option = np.full(len(raw), k)
            speed, heading = option_commands(cfg, option, raw[:, agent])
            assert speed.shape == heading.shape == (len(raw),)
            assert np.isfinite(speed).all() and np.isfinite(heading).all()
            assert ((speed >= 0) & (speed <= cfg.max_speed)).all()
            assert ((heading > -180) & (heading <= 180)).all()
            assert set(option_actions(cfg, option, raw[:, agent]).tolist()) <= set(LOW_LEVEL_ACTIONS)


def test_a_mixed_batch_equals_each_option_alone():
    cfg = CTFConfig()
    raw = _raw(cfg)[:, 0]
    mixed = np.arange(len(raw)) % len(OPTIONS)
    speed, heading = option_commands(cfg, mixed, raw)
    for k in range(len(OPTIONS)):
        rows = mixed == k
        s, h = option_commands(cfg, np.full(rows.sum(), k), raw[rows])
        np.testing.assert_array_equal(speed[rows], s)
        np.testing.assert_array_equal(heading[rows], h)


def test_noop_stops_and_maps_to_action_16():
    cfg = CTFConfig()
    raw = _raw(cfg)[:, 1]
    speed, _ = option_commands(cfg, np.full(len(raw), 6), raw)
    assert (speed == 0).all()
    assert (option_actions(cfg, np.full(len(raw), 6), raw) == 16).all()


def test_bad_options_are_named():
    cfg = CTFConfig()
    raw = _raw(cfg, 4)[:, 0]
    with pytest.raises(ValueError, match="option index 7"):
        option_commands(cfg, np.array([0, 1, 7, 2]), raw)
    with pytest.raises(ValueError, match="expected \\(N, 41\\)"):
        option_commands(cfg, np.zeros(4, int), raw[:, :40])
    with pytest.raises(ValueError, match="unknown option 'dance'"):
        make_policy("option:dance", cfg, 0, 4, 0)


def test_option_level_policy_remembers_its_options_and_returns_commands():
    cfg = CTFConfig()
    raw = _raw(cfg, 8)[:, 0]
    calls = []

    def chooser(raw_obs, norm_obs):
        calls.append(norm_obs)
        return np.arange(len(raw_obs)) % 7

    policy = OptionLevelPolicy(chooser, cfg, 8)
    assert (policy.last_option == -1).all()
    out = policy.act(raw)
    assert out.shape == (8, 2) and out.dtype.kind == "f"
    np.testing.assert_array_equal(policy.last_option, np.arange(8) % 7)
    assert np.abs(calls[0]).max() <= 1.0 + 1e-9            # the chooser sees the normalized observation
    policy.reset(np.array([1, 2]))
    assert list(policy.last_option[:3]) == [0, -1, -1]
    assert FixedOption("tag")(raw, raw).tolist() == [5] * 8


def test_run_match_takes_options_next_to_heuristics():
    cfg = CTFConfig(max_time=60.0)
    result = run_match(cfg, ["option:guard", "heuristic:easy"], ["heuristic:easy", "option:attack"],
                       n_games=3, seed=1)
    assert result.games == 3
    # a continuous command equal to a discrete action moves the boat the same way
    a, b = CTFGame(cfg, 2), CTFGame(cfg, 2)
    for _ in range(30):
        a.step(np.array([[0, 4, 8, 16]] * 2))
        b.step(np.array([[[1.5, 180.0], [1.5, 0.0], [0.75, 180.0], [0.0, 0.0]]] * 2))
    np.testing.assert_array_equal(a.pos, b.pos)
