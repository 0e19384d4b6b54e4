"""Motion, keep-out and bounce details the mutation check of game.py found untested (issue 15).

Each expected number is worked out from ctf.md (§1.3 on-side, §1.9 bounce, §1.10 keep-out, §2.1
dynamics) for a small scene; none is read off the engine. Where a test pins the 2024 original's
float32 arithmetic (its velocity is a float32 2-vector; the engine's docstrings in game.py and
keepout2024.py describe it) the comment says so and the float64 alternative is shown to differ.
"""
import warnings

import numpy as np
import pytest

from splash.ctf import NOOP, CTFConfig, CTFGame

STRAIGHT = 4
BLUE_HOME, RED_HOME = np.array([140.0, 40.0]), np.array([20.0, 40.0])
R = 5.1                                   # keep-out radius 5 m + the 0.1 m placement buffer


def game_of(blue, red, heading=(0.0, 0.0), speed=(0.0, 0.0), **cfg):
    """1v1 game started at the given blue/red positions, headings (deg) and speeds (m/s)."""
    game = CTFGame(CTFConfig(team_size=1, **cfg), n_games=1)
    game.reset(pos=[[blue, red]], heading=[list(heading)], speed=[list(speed)])
    return game


def continuous(blue=(0.0, 0.0), red=(0.0, 0.0)):
    """(1, 2, 2) continuous action: (speed m/s, relative heading deg) for blue and red."""
    return np.array([[blue, red]], dtype=float)


def compass_of(v):
    return np.degrees(np.arctan2(v[0], v[1]))


# ---- keep-out: who is inside (ctf.md §1.10 "closer than the keep-out distance") ----------------------

def test_an_agent_exactly_5_m_from_its_own_flag_is_not_inside_the_keep_out():
    game = game_of((135.0, 40.0), (25.0, 40.0))
    game.step(np.array([[NOOP, NOOP]]))
    assert game.pos[0].tolist() == [[135.0, 40.0], [25.0, 40.0]]


def test_a_red_defender_is_pushed_out_of_its_keep_out_without_any_bounce():
    # red at rest 2.24 m from its flag (20, 40), the blue agent in open water: out along (2, 1)/sqrt(5)
    game = game_of((120.0, 40.0), (22.0, 41.0))
    game.step(np.array([[NOOP, NOOP]]))
    np.testing.assert_allclose(game.pos[0, 1], RED_HOME + R * np.array([2.0, 1.0]) / np.sqrt(5.0), atol=1e-9)
    assert game.pos[0, 0].tolist() == [120.0, 40.0]


# ---- keep-out placement (fixed/Heron geometry, CTFGame._keep_out) -----------------------------------

@pytest.mark.parametrize("offset, out", [((0.0, 0.0), (-1.0, 0.0)),     # dead centre: toward scrimmage
                                         ((-0.3, 0.4), (-0.6, 0.8)),    # 0.5 m off the flag
                                         ((2.4, -1.8), (0.8, -0.6))])   # 3 m off, east of it
def test_an_agent_placed_inside_is_pushed_straight_out_without_a_numpy_warning(offset, out):
    """Placed by reset (no path to follow): out along flag -> agent, to the 5.1 m circle; no
    RuntimeWarning (the no-path case divides 0 by 0 on the way and must say nothing)."""
    game = game_of(tuple(BLUE_HOME + offset), (30.0, 40.0), fixed=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        game.step(np.array([[NOOP, NOOP]]))
    np.testing.assert_allclose(game.pos[0, 0], BLUE_HOME + R * np.array(out), atol=1e-12)


def test_a_fixed_profile_head_on_approach_stops_on_the_circle_and_keeps_its_heading():
    # cruising east along y = 40 at 1.5 m/s: 134.9 -> 135.05 (inside 5 m); next update it is put back
    # where the path crossed the 5.1 m circle (x = 134.9, a 0.15 m step), its all-radial velocity
    # vanishes, and a zero vector has no heading: it keeps 90° and drifts on by the mean speed
    # (0 + 1.5) / 2 · 0.1 s = 0.075 m east
    game = game_of((134.9, 40.0), (30.0, 40.0), heading=(90.0, 90.0), speed=(1.5, 0.0), fixed=True)
    game.step(np.array([[STRAIGHT, NOOP]]))
    assert game.pos[0, 0, 0] == pytest.approx(135.05)
    game.step(np.array([[STRAIGHT, NOOP]]))
    assert game.speed[0, 0] == pytest.approx(0.0, abs=1e-9)
    assert game.heading[0, 0] == pytest.approx(90.0, abs=1e-9)
    np.testing.assert_allclose(game.pos[0, 0], [134.9 + 0.075, 40.0], atol=1e-9)


def diagonal_entry_game(**cfg):
    """Blue at 0.8 m/s heading 135° (south-east) whose last 0.08 m step took it from 5.05 m to 4.97 m
    from its flag, along a line that crosses the 5.1 m circle at E = home + 5.1·(−0.6, 0.8)."""
    unit = np.array([np.sin(np.radians(135.0)), np.cos(np.radians(135.0))])
    entry = BLUE_HOME + R * np.array([-0.6, 0.8])
    prev, pos = entry + 0.05 * unit, entry + 0.13 * unit
    assert 5.0 <= np.hypot(*(prev - BLUE_HOME)) < R and np.hypot(*(pos - BLUE_HOME)) < 5.0
    game = game_of(tuple(pos), (30.0, 40.0), heading=(135.0, 90.0), speed=(0.8, 0.0), **cfg)
    game.prev_pos[0, 0] = prev
    return game, entry


def slid_after_entry(velocity):
    """(speed, heading, position) after the update that slides ``velocity`` (east, north) at E."""
    u = np.array([-0.6, 0.8])
    slid = velocity - velocity.dot(u) * u
    s, heading = np.hypot(*slid), compass_of(slid)
    mean = np.radians((135.0 + heading) / 2.0)        # |turn| < 180°: the mean is the half-way angle
    entry = BLUE_HOME + R * u
    return s, heading, entry + 0.1 * 0.5 * (s + 0.8) * np.array([np.sin(mean), np.cos(mean)])


@pytest.mark.parametrize("fixed", [True, False])
def test_a_diagonal_entry_is_put_back_on_the_path_and_slides_along_the_tangent(fixed):
    """The straight command (0.8 m/s, 0°) keeps 0.8 m/s and 135°; the agent goes back to E (where its
    path entered, not straight out from the flag) and keeps only the tangential part of its velocity:
    0.8·(sin 135°, cos 135°) minus its projection on (−0.6, 0.8) = 0.1131 m/s at 53.13°."""
    game, entry = diagonal_entry_game(fixed=fixed)
    game.step(continuous(blue=(0.8, 0.0)))
    velocity = 0.8 * np.array([np.sin(np.radians(135.0)), np.cos(np.radians(135.0))])
    s, heading, pos = slid_after_entry(velocity)
    assert s == pytest.approx(0.8 * np.sqrt(2.0) / 10.0) and heading == pytest.approx(53.130102354)
    assert game.speed[0, 0] == pytest.approx(s, abs=1e-7)
    assert game.heading[0, 0] == pytest.approx(heading, abs=1e-5)
    np.testing.assert_allclose(game.pos[0, 0], pos, atol=1e-8)


def test_the_2024_slide_starts_from_the_float32_velocity():
    """The 2024 original hands the slide a float32 velocity vector (east, north) = s·(cos, sin) of the
    math angle 90° − 135° = −45° ≡ 315°: the slid speed is that vector's tangential part, which here
    differs from the float64 one by 5.2e-9 m/s."""
    game, _ = diagonal_entry_game()
    game.step(continuous(blue=(0.8, 0.0)))
    rad = np.radians(315.0)
    vel32 = np.array([0.8 * np.cos(rad), 0.8 * np.sin(rad)], dtype=np.float32).astype(float)
    s32, _, _ = slid_after_entry(vel32)
    s64, _, _ = slid_after_entry(0.8 * np.array([np.cos(rad), np.sin(rad)]))
    assert abs(s32 - s64) > 1e-9
    assert game.speed[0, 0] == pytest.approx(s32, abs=1e-12)


@pytest.mark.parametrize("fixed", [True, False])
def test_a_slide_uses_the_velocity_after_this_updates_turn(fixed):
    """At the circle's west point (134.9, 40) the outward normal is (−1, 0), so only the north part of
    the velocity stays. Command (1.5 m/s, +10°) from cruise at 45°: rudder = 0.35·10 + 0.07·(10 − 0)/0.1
    = 10.5 (fresh PID); turn = 10.5·0.7·0.1·(1 + (30 − 50)/50) = 0.441°; the turn loss cuts the speed
    (2024: 1.5 − 0.0893, fixed: 1.5·(1 − 0.0893), clamped to 1.4 by its 1 m/s² limit)."""
    game = game_of((135.05, 40.0), (30.0, 40.0), heading=(45.0, 90.0), speed=(1.5, 0.0), fixed=fixed)
    game.prev_pos[0, 0] = (134.0, 40.0)            # came straight east from 1 m outside the 5.1 m circle
    game.step(continuous(blue=(1.5, 10.0)))
    s = 1.4 if fixed else 1.5 - 0.85 * 10.5 / 100
    slid = s * np.cos(np.radians(45.0 + 0.441))
    assert game.speed[0, 0] == pytest.approx(slid, abs=1e-6)
    assert game.heading[0, 0] == pytest.approx(0.0, abs=1e-5)
    travel = 0.1 * 0.5 * (slid + 1.5)
    mean = np.radians(22.5)
    np.testing.assert_allclose(game.pos[0, 0], [134.9 + travel * np.sin(mean), 40.0 + travel * np.cos(mean)],
                               atol=1e-6)


@pytest.mark.parametrize("fixed", [True, False])
def test_a_slow_agent_slid_off_its_flag_keeps_its_speed_and_heading(fixed):
    """From rest a command of exactly 0.1 m/s gives exactly 0.1 m/s (thrust 2 -> 0.1); speed and
    heading come from the slid velocity only above 0.1 m/s (ctf.md §2.1 step 7), so the agent placed
    3 m west of its flag is put on the circle at (134.9, 40) and still heads 45° at 0.1 m/s, moving
    0.1·(0.1 + 0)/2 = 0.005 m along 45° (too slow to turn)."""
    game = game_of((137.0, 40.0), (30.0, 40.0), heading=(45.0, 90.0), fixed=fixed)
    game.step(continuous(blue=(0.1, 0.0)))
    assert game.speed[0, 0] == 0.1 and game.heading[0, 0] == 45.0
    step = 0.005 * np.sqrt(0.5)
    np.testing.assert_allclose(game.pos[0, 0], [134.9 + step, 40.0 + step], atol=1e-12)


# ---- bounce (ctf.md §1.9) --------------------------------------------------------------------------

def test_bounces_in_both_updates_of_a_sim_speedup_step_are_all_reported():
    """sim_speedup 2: blue (at 78.05, one 0.15 m step past the 78 m margin) bounces in the first
    update, red (at 77.95, moving north at 1.5 m/s) passes the margin in it and bounces in the second."""
    game = game_of((100.0, 78.05), (40.0, 77.95), speed=(0.0, 1.5), sim_speedup=2)
    game.prev_pos[0, 0] = (100.0, 77.9)
    game.step(np.array([[NOOP, STRAIGHT]]))
    assert game.oob[0].tolist() == [True, True] and game.tags[0].tolist() == [1, 1]
    np.testing.assert_allclose(game.pos[0], [[100.0, 77.9], [40.0, 77.95]], atol=1e-12)


def test_a_bounce_drops_only_the_bouncing_agents_flag_and_keeps_other_tags():
    """Red bounces off the south wall while blue carries the red flag in open water and a second red
    agent is tagged far from home: only red's bounce takes effect (with tag_on_wall_collision it is
    tagged too; the carrier keeps the flag, the tagged agent stays tagged)."""
    game = CTFGame(CTFConfig(team_size=2, tag_on_wall_collision=True), n_games=1)
    game.reset(pos=[[(60.0, 40.0), (150.0, 10.0), (30.0, 1.9), (100.0, 60.0)]], heading=[[0.0] * 4])
    game.has_flag[0, 0] = game.flag_taken[0, 1] = True
    game.tagged[0, 3] = True
    game.step(np.array([[NOOP, NOOP, NOOP, NOOP]]))
    assert game.oob[0].tolist() == [False, False, True, False]
    assert game.has_flag[0].tolist() == [True, False, False, False] and game.flag_taken[0].tolist() == [False, True]
    assert game.tagged[0].tolist() == [False, False, True, True]
    assert game.tags[0].tolist() == [1, 0]


def test_a_bounce_turns_the_heading_by_adding_180_degrees():
    """heading += 180° then wrapped to [−180, 180): from 179.9° that is 359.9° − 360° in float64,
    −0.1 up to the rounding of 359.9 (which is what the original stores, bit for bit)."""
    game = game_of((100.0, 1.95), (30.0, 40.0), heading=(179.9, 90.0))
    game.step(np.array([[NOOP, NOOP]]))
    assert game.oob[0, 0] and game.heading[0, 0] == (179.9 + 180.0) - 360.0


# ---- 2024 integration arithmetic (ctf.md §2.1 steps 7-9) -------------------------------------------

def test_2024_mean_speed_of_two_float32_speeds_is_a_float32_sum():
    """Straight north: at 1.5 m/s (a float32 number, re-derived from the float32 velocity) then a
    command of 1.43 m/s, whose float32 speed 1.42999995 has an odd last bit: the original adds the two
    float32 speeds in float32 (2.92999983, not 2.92999995), and the position moves by half of it · 0.1 s."""
    game = game_of((100.0, 40.0), (30.0, 40.0), heading=(0.0, 90.0), speed=(1.5, 0.0))
    game.step(np.array([[STRAIGHT, NOOP]]))
    y1 = game.pos[0, 0, 1]
    assert y1 == pytest.approx(40.15) and game.speed[0, 0] == 1.5
    game.step(continuous(blue=(1.43, 0.0)))
    assert game.speed[0, 0] == float(np.float32(1.43))
    total32 = float(np.float32(1.43) + np.float32(1.5))
    assert abs(total32 - (float(np.float32(1.43)) + 1.5)) > 1e-7
    assert game.pos[0, 0, 1] == pytest.approx(y1 + 0.1 * total32 / 2.0, abs=1e-12)


# ---- on-side and stored speed (ctf.md §1.3, §2.1 step 9) -------------------------------------------

def test_blue_exactly_on_the_scrimmage_line_is_on_its_side():
    game = game_of((80.0, 20.0), (80.0, 60.0))
    game.step(np.array([[NOOP, NOOP]]))
    assert game.on_side[0].tolist() == [True, True]


def test_a_fixed_profile_stop_never_stores_a_negative_speed():
    """No-op from cruise: the 1 m/s² limit takes 0.1 m/s off per step down to 0 (15 steps), and the
    stored speed is clip(s, 0, max) however far the thrust has gone negative."""
    game = game_of((100.0, 40.0), (30.0, 40.0), speed=(1.5, 0.0), fixed=True)
    speeds = []
    for _ in range(20):
        game.step(np.array([[NOOP, NOOP]]))
        speeds.append(game.speed[0, 0])
    np.testing.assert_allclose(speeds, np.maximum(1.5 - 0.1 * np.arange(1, 21), 0.0), atol=1e-9)


def test_a_fixed_profile_boat_that_has_stopped_stays_where_it_stopped():
    """No-op from cruise at (100, 40) heading east: 15 updates of 0.1 m/s less, each moving by the
    mean of old and new speed x 0.1 s (0.1 x (1.45 + 1.35 + ... + 0.05) = 1.125 m); then the
    thrust keeps winding down below 0 and the boat, at 0 m/s, does not move (it drifted backwards
    5 mm an update before)."""
    game = game_of((100.0, 40.0), (30.0, 40.0), heading=(90.0, 0.0), speed=(1.5, 0.0), fixed=True)
    xs = []
    for _ in range(60):
        game.step(np.array([[NOOP, NOOP]]))
        xs.append(game.pos[0, 0, 0])
    np.testing.assert_allclose(xs[14:], 101.125, atol=1e-9)
