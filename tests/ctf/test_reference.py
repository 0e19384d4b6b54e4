"""The reference numbers of ctf.md §14 and §2.3, re-derived by hand from the §2 formulas.

Each expected value is written as the arithmetic of the spec's model so a reader can check it:
2024 thrust grows by 20·(v_des − v), speed = thrust-map(T) − 0.85·|δ|/100 capped at 1.5, the
accel-clamp quirk adds 0.1 m/s to the *new* speed, position advances by dt·(s + v)/2.
"""
import numpy as np
import pytest

from splash.ctf import ACTION_MAP, NOOP, CTFConfig, CTFGame


def lone_blue(profile="splash2024", pos=(100.0, 20.0), heading=0.0, **kw):
    """Team size 1: blue at ``pos`` at rest, red parked far away and idle (action 16)."""
    game = CTFGame(CTFConfig(profile=profile, team_size=1, **kw), n_games=1)
    game.reset(pos=[[pos, (30.0, 60.0)]], heading=[[heading, 90.0]])
    return game


def run(game, action, steps):
    trace = []
    for _ in range(steps):
        game.step(np.array([[action, NOOP]]))
        trace.append((game.pos[0, 0].copy(), game.speed[0, 0], game.heading[0, 0], game.thrust[0, 0]))
    return trace


def test_action_4_full_speed_north_for_ten_seconds():
    trace = run(lone_blue(), 4, 100)
    pos1, speed1, _, thrust1 = trace[0]
    # step 1: T = 0 + 20·1.5 = 30 -> map 1.5; clamp quirk: s = 1.5 + 0.1; y += 0.1·(1.6 + 0)/2
    assert thrust1 == pytest.approx(30.0)
    assert speed1 == pytest.approx(1.5)
    assert pos1[1] == pytest.approx(20.080, abs=1e-3)
    steps = np.array([p[1] for p, *_ in trace])
    np.testing.assert_allclose(np.diff(steps), 0.15, atol=1e-9)
    np.testing.assert_allclose(trace[-1][0], [100.0, 20.08 + 99 * 0.15], atol=1e-3)
    np.testing.assert_allclose(trace[-1][0], [100.0, 34.930], atol=1e-3)


def test_action_12_half_speed_oscillates_between_055_and_095():
    trace = run(lone_blue(), 12, 60)
    speeds = np.array([t[1] for t in trace])
    thrusts = np.array([t[3] for t in trace])
    # step 1: T = 15, s = 0.75 + 0.1 = 0.85; step 2: T = 15 + 20·(0.75 − 0.85) = 13, s = 0.65 − 0.1
    assert speeds[0] == pytest.approx(0.85) and thrusts[0] == pytest.approx(15.0)
    np.testing.assert_allclose(speeds[1::2], 0.55, atol=1e-9)
    np.testing.assert_allclose(speeds[2::2], 0.95, atol=1e-9)
    np.testing.assert_allclose(thrusts[1::2], 13.0, atol=1e-9)
    np.testing.assert_allclose(thrusts[2::2], 17.0, atol=1e-9)
    # y: 0.0425 (step 1) + 0.07 (step 2) + 0.075 per later step (mean of 0.55 and 0.95)
    y_1s = 20.0 + 0.1 * 0.85 / 2 + 0.1 * (0.85 + 0.55) / 2 + 8 * 0.075
    assert trace[9][0][1] == pytest.approx(y_1s, abs=1e-9)
    assert trace[9][0][1] == pytest.approx(20.713, abs=1e-3)
    assert trace[59][0][1] == pytest.approx(y_1s + 50 * 0.075, abs=1e-9)
    assert trace[59][0][1] == pytest.approx(24.463, abs=1e-3)


@pytest.mark.parametrize("action, spec_rate, spec_radius", [
    (2, 19.4, 4.4), (6, -19.4, 4.4), (1, 29.8, 2.9), (7, -29.8, 2.9), (0, 39.7, 2.2),
])
def test_constant_turn_actions_turn_at_the_measured_rates(action, spec_rate, spec_radius):
    err = ACTION_MAP[action, 1]
    trace = run(lone_blue(pos=(80.0, 40.0)), action, 40)
    # step 1 (fresh PID, e_prev = 0): δ = 0.35·e + 0.07·e/0.1 (clipped ±100); T = 30
    d1 = float(np.clip(0.35 * err + 0.7 * err, -100, 100))
    s1 = 1.5 - 0.85 * abs(d1) / 100 + 0.1                 # subtractive loss, then the clamp quirk
    assert trace[0][1] == pytest.approx(s1)
    assert trace[0][2] == pytest.approx(0.0)              # mean speed s1/2 < 0.5: no turn
    # step 2 onward: T = 30 + 20·(1.5 − s1) is held (speed sits at the 1.5 cap), δ = 0.35·e
    thrust = 30 + 20 * (1.5 - s1)
    per_step = 0.35 * err * 0.7 * 0.1 * thrust / 50       # δ·(70/100)·dt·(1 + (|T| − 50)/50)
    assert trace[1][3] == pytest.approx(thrust)
    headings = np.unwrap(np.radians([t[2] for t in trace]))
    # the original reads the heading back from a float32 velocity each update (ctf.md §2.1), so
    # each step's turn carries float32 rounding of up to a few 1e-6 deg
    np.testing.assert_allclose(np.degrees(np.diff(headings[1:])), per_step, atol=1e-5)
    assert all(t[1] == pytest.approx(1.5) for t in trace[1:])
    rate = per_step * 10
    assert rate == pytest.approx(spec_rate, abs=0.1)
    assert 1.5 / np.radians(abs(rate)) == pytest.approx(spec_radius, abs=0.05)


def test_noop_stops_in_one_step_after_a_short_coast():
    game = lone_blue()
    run(game, 4, 20)
    y = game.pos[0, 0, 1]
    run(game, NOOP, 1)
    # T = 30 − 20·1.5 = 0 -> s = 0 − 0.1 (decel quirk): y += 0.1·(−0.1 + 1.5)/2
    assert game.pos[0, 0, 1] - y == pytest.approx(0.07, abs=1e-9)
    assert game.speed[0, 0] == 0.0


def test_heron_spin_up_is_slow():
    trace = run(lone_blue(profile="heron-pyquaticus", pos=(20.0, 10.0)), 4, 100)
    speeds = np.array([t[1] for t in trace])
    # below T = 40 the thrust map is v = T/40; the speed PID adds (2 − v) to the thrust each update,
    # and the stored speed is the mean of the old speed and the mapped one (the averaged velocity)
    thrust, v, expected = 0.0, 0.0, []
    while thrust + 2.0 - v <= 40.0:  # while T stays on the first map segment
        thrust += 2.0 - v
        v = 0.5 * (v + thrust / 40.0)
        expected.append(v)
    assert len(expected) > 20
    np.testing.assert_allclose(speeds[:len(expected)], expected, atol=1e-9)
    # the spec's measurements on the original (≈0.41 after 1 s, 1.04 after 3 s, 1.71 after 10 s)
    assert speeds[9] == pytest.approx(0.41, abs=0.005)
    assert speeds[29] == pytest.approx(1.04, abs=0.005)
    assert speeds[99] == pytest.approx(1.71, abs=0.005)
    assert np.all(np.diff(speeds) > 0) and speeds[-1] < 2.0


@pytest.mark.parametrize("action, settled", [(2, 2.0 * (1 - 0.85 * 0.81)), (1, 0.3), (0, 0.3)])
def test_heron_large_heading_errors_spin_nearly_in_place(action, settled):
    trace = run(lone_blue(profile="heron-pyquaticus", pos=(80.0, 40.0)), action, 300)
    # thrust saturates at 100 -> map 2.0; rudder 0.9·e clipped to 100; speed = 2·(1 − 0.85·|δ|/100)
    assert trace[-1][3] == pytest.approx(100.0)
    assert trace[-1][1] == pytest.approx(settled, abs=1e-9)
    assert 0.3 - 1e-9 <= trace[-1][1] <= 0.63
