"""Engine details the mutation check found untested (issue 15): the 2024 relative-bearing fold, the
varied start's per-agent headings, and the reset's error for a bad game selection."""
import numpy as np
import pytest

from splash.ctf import NOOP, CTFConfig, CTFGame
from splash.ctf.game import _relative_bearing_2024


def test_2024_relative_bearing_folds_everything_above_180_degrees():
    south, east = np.array([0.0, -1.0]), np.array([1.0, 0.0])
    # compass 180 − heading −0.5 = 180.5 -> −179.5 (a left turn); exactly 180 stays 180 (a right turn)
    assert _relative_bearing_2024(south, np.array(-0.5)) == pytest.approx(-179.5)
    assert _relative_bearing_2024(south, np.array(0.0)) == 180.0
    assert _relative_bearing_2024(east, np.array(-100.0)) == pytest.approx(-170.0)   # 190 -> −170


def test_varied_start_turns_each_agent_by_its_own_draw_within_45_degrees():
    game = CTFGame(CTFConfig(team_size=3), n_games=50, seed=3)
    game.reset(varied=True)
    turn = (game.heading - np.where(np.arange(6) < 3, -90.0, 90.0) + 180.0) % 360.0 - 180.0
    assert np.abs(turn).max() <= 45.0
    assert np.unique(np.round(turn, 9)).size == turn.size   # one draw per agent and game


def test_reset_names_a_bad_game_selection():
    game = CTFGame(CTFConfig(team_size=1), n_games=2)
    with pytest.raises(TypeError, match="games must be a bool mask or integer indices, got float64"):
        game.reset(games=np.array([0.5]))


def keep_out_game(heading, speed):
    """Fixed-profile 1v1 game whose blue agent starts the update 0.05 m inside its keep-out circle
    (radius 5 m round (140, 40)) on its west side, having come straight east from 1 m outside."""
    game = CTFGame(CTFConfig(team_size=1, fixed=True), n_games=1)
    game.reset(pos=[[(135.05, 40.0), (30.0, 40.0)]], heading=[[heading, 90.0]], speed=[[speed, 0.0]])
    game.prev_pos[0, 0] = (134.0, 40.0)
    return game


def test_keep_out_puts_an_agent_back_where_its_path_entered_the_circle():
    game = keep_out_game(90.0, 0.0)
    game.step(np.array([[16, 16]]))                 # no-op: it does not move on from there
    # entry point on the 5.1 m circle along the path (134, 40) -> (135.05, 40)
    np.testing.assert_allclose(game.pos[0, 0], [140.0 - 5.1, 40.0], atol=1e-12)
    np.testing.assert_allclose(game.prev_pos[0, 0], [140.0 - 5.1, 40.0], atol=1e-12)


def test_keep_out_pushes_an_agent_placed_on_its_flag_toward_the_scrimmage_line():
    for x in (140.0, 137.0):   # on its own flag / 3 m west of it, placed there (no path)
        game = CTFGame(CTFConfig(team_size=1, fixed=True), n_games=1)
        game.reset(pos=[[(x, 40.0), (30.0, 40.0)]], heading=[[0.0, 90.0]])
        game.step(np.array([[16, 16]]))
        # straight out from the flag (from dead centre: toward the scrimmage line, west for blue)
        np.testing.assert_allclose(game.pos[0, 0], [140.0 - 5.1, 40.0], atol=1e-12)


@pytest.mark.parametrize("speed", [1.5, 0.8])
def test_keep_out_removes_the_radial_part_of_the_velocity(speed):
    game = keep_out_game(45.0, speed)
    act = np.zeros((1, 2, 2))
    act[0, 0] = (speed, 0.0)                        # straight on at the speed it holds
    game.step(act)
    # at the circle's west point the outward normal is (−1, 0): (sin 45°, cos 45°)·s loses its east
    # part, leaving s·cos 45° due north; the move uses the mean of old and new speed and heading
    slid = speed * np.cos(np.radians(45.0))
    assert game.speed[0, 0] == pytest.approx(slid)
    assert game.heading[0, 0] == pytest.approx(0.0, abs=1e-9)
    travel = 0.1 * 0.5 * (slid + speed)
    mean = np.radians(22.5)
    np.testing.assert_allclose(game.pos[0, 0], [134.9 + travel * np.sin(mean), 40.0 + travel * np.cos(mean)],
                               atol=1e-9)


def test_a_bounce_restores_the_path_start_and_a_float64_speed():
    game = CTFGame(CTFConfig(team_size=1), n_games=1)
    game.reset(pos=[[(100.0, 77.9), (30.0, 60.0)]], heading=[[0.0, 90.0]], speed=[[1.5, 0.0]])
    game.step(np.array([[4, NOOP]]))                  # north to y = 78.05, past the 78 m margin
    game.step(np.array([[4, NOOP]]))                  # starts out of bounds: back to 77.9, stopped
    assert game.oob[0, 0] and game.pos[0, 0].tolist() == game.prev_pos[0, 0].tolist() == [100.0, 77.9]
    act = np.zeros((1, 2, 2))
    act[0, 0] = (1.3, 0.0)                          # not a float32 number
    game.step(act)
    # speed error 1.3 − 0 in float64 (0 after a bounce is no float32 value): thrust 20·1.3
    assert game.thrust[0, 0] == 20.0 * 1.3


def test_2024_compass_folds_due_south_to_plus_180():
    from splash.ctf.game import _compass_2024
    assert _compass_2024(np.array([0.0, -1.0, -1.0]), np.array([-1.0, 0.0, 1e-12])).tolist() == \
        pytest.approx([180.0, -90.0, -90.0])


def test_2024_speed_of_exactly_a_tenth_is_kept_as_a_float64():
    """Only speeds above 0.1 m/s are read back from the float32 velocity (ctf.md §2.1): from rest a
    command of 0.1 m/s gives exactly 0.1 (thrust 2 -> map 0.1, no clamp), stored as it is."""
    game = CTFGame(CTFConfig(team_size=1), n_games=1)
    game.reset(pos=[[(100.0, 40.0), (30.0, 40.0)]], heading=[[0.0, 90.0]])
    act = np.zeros((1, 2, 2))
    act[0, 0] = (0.1, 0.0)
    game.step(act)
    assert game.speed[0, 0] == 0.1 and not game._speed32[0, 0]


@pytest.mark.parametrize("blue, red", [((158.0, 40.0), (2.0, 40.0)),     # on x = W − r and x = r
                                       ((100.0, 78.0), (40.0, 2.0))])    # on y = H − r and y = r
def test_an_agent_exactly_on_the_boundary_margin_is_in_bounds(blue, red):
    """OOB iff the centre is outside the closed [r, W − r] × [r, H − r] (ctf.md §1.9; W, H = 160, 80, r = 2)."""
    game = CTFGame(CTFConfig(team_size=1), n_games=1)
    game.reset(pos=[[blue, red]], heading=[[0.0, 0.0]])
    for _ in range(2):
        game.step(np.array([[16, 16]]))                 # at rest, no-op: they stay on the line
    assert not game.oob.any() and game.tags[0].tolist() == [0, 0]
    assert game.pos[0].tolist() == [list(blue), list(red)] and game.heading[0].tolist() == [0.0, 0.0]


def test_an_agent_just_past_the_margin_bounces_and_counts_as_a_tag_for_the_other_team():
    game = CTFGame(CTFConfig(team_size=1), n_games=1)
    game.reset(pos=[[(158.01, 40.0), (30.0, 40.0)]], heading=[[0.0, 90.0]])
    game.step(np.array([[16, 16]]))
    assert game.oob[0].tolist() == [True, False] and game.tags[0].tolist() == [0, 1]   # red's counter
    assert abs(game.heading[0, 0]) == 180.0 and game.pos[0, 0].tolist() == [158.01, 40.0]   # turned, not moved


@pytest.mark.parametrize("profile", ["heron", "heron-pyquaticus"])
def test_an_agent_past_the_margin_bounces_under_the_heron_profiles_too(profile):
    """The non-2024 motion path bounces the same way (ctf.md §1.9): flag off, turned about, not moved."""
    game = CTFGame(CTFConfig(team_size=1, profile=profile), n_games=1)
    game.reset(pos=[[(158.01, 40.0), (30.0, 40.0)]], heading=[[0.0, 90.0]])
    game.step(np.array([[16, 16]]))
    assert game.oob[0].tolist() == [True, False] and game.tags[0].tolist() == [0, 1]
    assert abs(game.heading[0, 0]) == 180.0 and game.pos[0, 0].tolist() == [158.01, 40.0]
    assert game.speed[0, 0] == 0.0


def test_counters_are_integers_and_event_flags_booleans():
    """What the engine hands to JSON, masks and indexing: counts as int64, per-step events as bool."""
    game = CTFGame(CTFConfig(team_size=2), n_games=3)
    game.reset()
    assert (game.made_tag == -1).all()                 # −1: no tag made, from the reset on
    game.step(np.full((3, 4), 16))
    for name in ("grabs", "steps", "made_tag", "tags", "captures"):
        assert getattr(game, name).dtype == np.int64, name
    for name in ("grabbed", "captured", "oob", "tagged", "has_flag"):
        assert getattr(game, name).dtype == bool, name
    assert (game.made_tag == -1).all()                 # no tag made


def test_wrong_shaped_inputs_are_named_in_the_error():
    game = CTFGame(CTFConfig(team_size=1), n_games=2)
    with pytest.raises(ValueError, match=r"continuous actions have shape \(2, 2\), expected \(2, 2, 2\)"):
        game.step(np.zeros((2, 2), dtype=float))
    with pytest.raises(ValueError, match=r"CTFGame.reset: speed has shape \(3,\), expected \(2, 2\)"):
        game.reset(speed=[1.0, 2.0, 3.0])


@pytest.mark.parametrize("profile", ["splash2024", "heron"])
def test_a_speed_command_above_the_top_speed_is_the_top_speed(profile):
    """A continuous command of 10x the top speed moves the agent exactly as the top speed does."""
    cfg = CTFConfig(team_size=1, profile=profile)
    runs = []
    for v in (cfg.max_speed, 10 * cfg.max_speed):
        game = CTFGame(cfg, n_games=1)
        game.reset(pos=[[(40.0, 40.0), (120.0, 40.0)]], heading=[[90.0, -90.0]])
        trace = []
        for _ in range(60):
            game.step(np.array([[[v, 5.0], [0.0, 0.0]]]))
            trace.append(np.concatenate([game.pos[0, 0], [game.speed[0, 0], game.heading[0, 0]]]))
        runs.append(np.array(trace))
    assert runs[1][:, 2].max() <= cfg.max_speed and runs[1][-1, 2] > 0.5 * cfg.max_speed      # under way
    np.testing.assert_array_equal(runs[0], runs[1])


def test_random_start_fills_each_half_outside_the_keep_out_with_any_heading():
    cfg = CTFConfig()
    game = CTFGame(cfg, n_games=2000, seed=5)
    game.reset(random_init=True)
    h = game.heading
    assert (h >= -180.0).all() and (h < 180.0).all() and h.min() < -179.0 and h.max() > 179.0
    assert np.unique(h).size == h.size                     # one draw per agent and game
    home = cfg.flag_home[cfg.team_of]
    dist = np.hypot(*np.moveaxis(game.pos - home, -1, 0))
    # without the redraw ~1.2 % of the 8,000 starts would fall inside the 5 m circle
    assert (dist > cfg.flag_keepout).all() and dist.min() < cfg.flag_keepout + 0.5
    x = game.pos[..., 0]
    assert x[:, :2].min() < cfg.scrimmage_x + 0.5 and x[:, 2:].max() > cfg.scrimmage_x - 0.5


def test_varied_start_jitter_fills_its_whole_box_and_stops_2_m_outside_the_keep_out():
    cfg = CTFConfig()
    game = CTFGame(cfg, n_games=2000, seed=6)
    game.reset(varied=True)
    spawn = CTFGame(cfg, n_games=1).pos[0]
    jitter = game.pos - spawn
    dx, dy = cfg.width / 8.0, 0.45 * cfg.height / 3          # 20 m and 12 m for 2v2
    for k, d in ((0, dx), (1, dy)):
        assert np.abs(jitter[..., k]).max() <= d + 1e-9
        assert jitter[..., k].min() < -0.97 * d and jitter[..., k].max() > 0.97 * d
    home = cfg.flag_home[cfg.team_of]
    dist = np.hypot(*np.moveaxis(game.pos - home, -1, 0))
    assert (dist > cfg.flag_keepout + 2.0).all() and dist.min() < cfg.flag_keepout + 2.3


def test_reset_takes_negative_game_indices_down_to_minus_n_and_no_index_n():
    game = CTFGame(CTFConfig(team_size=1), n_games=3)
    game.step(np.full((3, 2), 4))
    moved = game.pos.copy()
    game.reset(games=np.array([-3]))                         # game 0, counted from the end
    np.testing.assert_array_equal(game.pos[0], CTFGame(CTFConfig(team_size=1), n_games=1).pos[0])
    np.testing.assert_array_equal(game.pos[1:], moved[1:])
    with pytest.raises(ValueError, match="out of range for 3 games"):
        game.reset(games=np.array([3]))


def test_the_default_seed_is_0():
    a, b = CTFGame(CTFConfig(), n_games=4), CTFGame(CTFConfig(), n_games=4, seed=0)
    a.reset(random_init=True)
    b.reset(random_init=True)
    np.testing.assert_array_equal(a.pos, b.pos)


def test_wrong_engine_arguments_name_what_was_given():
    with pytest.raises(TypeError, match="cfg must be a CTFConfig, got dict"):
        CTFGame({})
    game = CTFGame(CTFConfig(team_size=1))
    with pytest.raises(TypeError, match=r"^CTFGame\.step: actions must be int indices or float"):
        game.step(np.array([["a", "b"]]))


def test_a_negative_speed_command_is_a_stop_command():
    cfg = CTFConfig(team_size=1)
    stop, reverse = CTFGame(cfg), CTFGame(cfg)
    for game, v in ((stop, 0.0), (reverse, -1.0)):
        game.reset(pos=[[(100.0, 40.0), (40.0, 40.0)]], heading=[[90.0, 0.0]], speed=[[1.5, 0.0]])
        for _ in range(20):
            game.step(np.array([[[v, 0.0], [0.0, 0.0]]]))
    np.testing.assert_array_equal(reverse.pos, stop.pos)
    assert (stop.speed >= 0).all() and stop.pos[0, 0, 0] > 100.0


def test_a_2024_heading_just_west_of_south_stays_in_minus_180_to_180():
    # moving at cruise on compass -179.5 (the float32 velocity round trip re-derives the heading)
    game = CTFGame(CTFConfig(team_size=1))
    game.reset(pos=[[(120.0, 60.0), (40.0, 40.0)]], heading=[[-179.5, 0.0]], speed=[[1.5, 0.0]])
    game.step(np.array([[4, NOOP]]))
    assert game.heading[0, 0] == pytest.approx(-179.5, abs=1e-4)


def test_varied_start_is_clipped_to_the_boundary_margin_when_the_jitter_would_leave_it():
    # a 25 m margin is narrower than the jitter box (x ± 20 m, y ± 12 m round the spawns): every
    # start inside [25, 135] x [25, 55], some on each margin line
    cfg = CTFConfig(agent_radius=25.0)
    game = CTFGame(cfg, n_games=500, seed=2)
    game.reset(varied=True)
    x, y = game.pos[..., 0], game.pos[..., 1]
    assert x.min() == 25.0 and x.max() == 135.0 and y.min() == 25.0 and y.max() == 55.0
    assert (x[:, 2:] <= cfg.scrimmage_x).all() and (x[:, :2] >= cfg.scrimmage_x).all()
