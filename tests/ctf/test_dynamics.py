"""Vehicle models as array functions (ctf.md §2): quirks, the fixed variant, Heron, PID memories."""
import numpy as np
import pytest

from splash.ctf import CTFConfig, CTFGame
from splash.ctf.dynamics import (DynamicsMemory, PIDGains, PIDMemory, params_2024, params_heron_pyquaticus,
                                 step_2024, step_pyquaticus)

DT = 0.1


def call(step, params, mem, speed, v_des, err, **kw):
    """One update of a single agent: (new speed, heading change)."""
    arr = lambda v: np.array([float(v)])  # noqa: E731
    s, turn = step(params, mem, arr(speed), arr(v_des), arr(err), DT, **kw)
    return float(s[0]), float(turn[0])


def primed_2024(thrust, prev_error):
    """The 2024 model and one agent's memory as an earlier update left them: thrust, heading e_prev."""
    p = params_2024()
    mem = DynamicsMemory(p, (1,))
    mem.thrust[:] = thrust
    mem.heading_pid.prev_error[:] = prev_error
    return p, mem


def test_2024_turn_loss_is_subtracted_and_clamp_applies_to_new_speed():
    p, mem = primed_2024(thrust=30.0, prev_error=45.0)
    s, turn = call(step_2024, p, mem, 1.0, 1.5, 45.0)
    # T = 30 + 20·0.5 = 40 -> map 2.0; δ = 0.35·45 = 15.75; s = min(2.0 − 0.85·0.1575, 1.5) = 1.5
    # (1.5 − 1.0)/0.1 > 1 -> quirk: s = 1.5 + 0.1 (not 1.0 + 0.1)
    assert mem.thrust[0] == pytest.approx(40.0)
    assert s == pytest.approx(1.6)
    assert turn == pytest.approx(15.75 * 0.7 * 0.1 * 40 / 50)


def test_2024_fixed_multiplies_turn_loss_and_limits_acceleration():
    p, mem = primed_2024(thrust=30.0, prev_error=45.0)
    s, _ = call(step_2024, p, mem, 1.45, 1.5, 45.0, fixed=True)
    # T = 31 -> map 1.55; s = 1.55·(1 − 0.85·0.1575) = 1.3425, a drop of 0.1075 > 0.1 -> 1.45 − 0.1
    assert mem.thrust[0] == pytest.approx(31.0)
    assert s == pytest.approx(1.35)
    # from rest the fixed model accelerates at exactly 1 m/s²
    mem = DynamicsMemory(p, (1,))
    s, _ = call(step_2024, p, mem, 0.0, 1.5, 0.0, fixed=True)
    assert s == pytest.approx(0.1)


def test_fixed_profile_ramps_speed_at_one_metre_per_second_squared():
    game = CTFGame(CTFConfig(team_size=1, fixed=True), n_games=1)
    game.reset(pos=[[(100.0, 20.0), (30.0, 60.0)]], heading=[[0.0, 90.0]])
    speeds = []
    for _ in range(20):
        game.step(np.array([[4, 16]]))
        speeds.append(game.speed[0, 0])
    np.testing.assert_allclose(speeds[:15], 0.1 * np.arange(1, 16), atol=1e-9)
    np.testing.assert_allclose(speeds[15:], 1.5, atol=1e-9)
    # y = Σ 0.1·(v_i + v_{i−1})/2 over the ramp
    ramp = 0.1 * np.arange(0, 16)
    y15 = 20.0 + np.sum(0.1 * (ramp[1:] + ramp[:-1]) / 2)
    assert y15 == pytest.approx(21.125)
    assert game.pos[0, 0, 1] == pytest.approx(y15 + 5 * 0.15, abs=1e-9)
    # thrust keeps rising while the speed is below the command, up to max_thrust 70
    assert game.thrust[0, 0] == pytest.approx(70.0)


def test_2024_slow_boats_do_not_turn():
    p, mem = primed_2024(thrust=6.0, prev_error=90.0)
    s, turn = call(step_2024, p, mem, 0.3, 0.3, 90.0)
    # T = 6 -> map 0.3; s = 0.3 − 0.85·0.315 = 0.032; decel quirk −0.1; mean (−0.068 + 0.3)/2 < 0.5
    assert s == pytest.approx(0.3 - 0.85 * 0.315 - 0.1)
    assert turn == 0.0


def test_heron_first_call_has_no_derivative_kick_and_rudder_needs_thrust():
    p = params_heron_pyquaticus()
    mem = DynamicsMemory(p, (1,))
    s, turn = call(step_pyquaticus, p, mem, 0.0, 2.0, 90.0)
    # T = 0 + 1.0·2.0 = 2; δ = 0.9·90 = 81 (no D on the first call); s = map(2)·(1 − 0.85·0.81)
    assert mem.thrust[0] == pytest.approx(2.0)
    assert s == pytest.approx(0.05 * (1 - 0.85 * 0.81))
    assert turn == pytest.approx(81 * 0.6 * 0.1 * 2.0 / 50)
    # second call with a new error: D = 0.6·(45 − 90)/0.1 = −270 -> δ = 40.5 − 270 -> clipped −100
    _, turn2 = call(step_pyquaticus, p, mem, s, 2.0, 45.0)
    thrust2 = 2.0 + (2.0 - s)
    assert mem.thrust[0] == pytest.approx(thrust2)
    assert turn2 == pytest.approx(-100 * 0.6 * 0.1 * thrust2 / 50)
    # no thrust: no rudder, no turn
    mem = DynamicsMemory(p, (1,))
    s, turn = call(step_pyquaticus, p, mem, 0.0, 0.0, 90.0)
    assert (s, turn, mem.thrust[0]) == (0.0, 0.0, 0.0)


def test_heron_brakes_at_most_half_a_metre_per_second_squared():
    """The decel limit caps the mapped speed at 0.05 m/s below the stored one per update; the
    stored speed is the mean of the two (the averaged velocity), so it falls 0.025 per update."""
    game = CTFGame(CTFConfig(team_size=1, profile="heron-pyquaticus"), n_games=1)
    game.reset(pos=[[(20.0, 10.0), (30.0, 60.0)]], heading=[[0.0, 90.0]])
    for _ in range(100):
        game.step(np.array([[4, 16]]))
    speeds = [game.speed[0, 0]]
    for _ in range(5):  # a 180° command: rudder 100 -> the map speed drops by 85 %, braking caps it
        game.step(np.array([[0, 16]]))
        speeds.append(game.speed[0, 0])
    np.testing.assert_allclose(np.diff(speeds), -0.5 * 0.5 * 0.1, atol=1e-9)


def test_a_bounced_agent_keeps_its_heading_error_but_loses_its_thrust():
    """ctf.md §2.1: the controllers run (steps 1-5) before the out-of-bounds check (step 6), so the
    heading PID of an agent that bounces remembers this update's error; the bounce zeroes thrust."""
    game = CTFGame(CTFConfig(team_size=1), n_games=1)
    game.reset(pos=[[(100.0, 78.5), (30.0, 60.0)]], heading=[[0.0, 90.0]])  # y > 78: out of bounds
    game.step(np.array([[2, 16]]))  # +90° at full speed
    assert game.oob[0, 0]
    assert game._mem.heading_pid.prev_error[0, 0] == 90.0
    assert game.thrust[0, 0] == 0.0 and game.speed[0, 0] == 0.0
    assert game.heading[0, 0] == -180.0   # heading + 180°, wrapped


def test_pid_memory_survives_reset_as_in_the_original():
    game = CTFGame(CTFConfig(team_size=1), n_games=1)
    start = dict(pos=[[(80.0, 40.0), (30.0, 60.0)]], heading=[[0.0, 90.0]])
    game.reset(**start)
    for _ in range(5):
        game.step(np.array([[2, 16]]))
    game.reset(**start)
    assert game.thrust[0, 0] == 0.0
    game.step(np.array([[2, 16]]))
    # e_prev = 90 from the last episode: δ = 31.5 (no kick); T = 30; s = 1.5 − 0.26775 + 0.1 (quirk)
    s = 1.5 - 0.85 * 0.315 + 0.1
    turn = 31.5 * 0.7 * 0.1 * 30 / 50                     # mean speed s/2 ≥ 0.5: it turns
    assert game.speed[0, 0] == pytest.approx(s)
    assert game.heading[0, 0] == pytest.approx(turn)
    mean = np.radians(turn / 2)
    step = 0.1 * s / 2
    np.testing.assert_allclose(game.pos[0, 0], [80 + step * np.sin(mean), 40 + step * np.cos(mean)], atol=1e-9)


def test_reset_speed_comes_with_the_thrust_that_holds_it():
    for profile, thrust in (("splash2024", 30.0), ("heron", 40.0)):
        game = CTFGame(CTFConfig(team_size=1, profile=profile), n_games=1)
        game.reset(pos=[[(80.0, 40.0), (30.0, 60.0)]], heading=[[0.0, 90.0]], speed=[[1.5 if
                   profile == "splash2024" else 1.0, 0.0]])
        assert game.thrust[0, 0] == pytest.approx(thrust)


def test_pid_integral_accumulates_ki_e_dt_and_is_clamped():
    # the mission's yaw loop (Kp 0.9, Kd 0.6, Ki 0.3, limit 0.3), ctf.md §2.2
    pid = PIDMemory(PIDGains(kp=0.9, kd=0.6, ki=0.3, integral_limit=0.3, zero_first_derivative=True), (1,))
    first = pid.output(np.array([5.0]), DT)
    assert first[0] == pytest.approx(0.9 * 5 + 0.3 * 5 * DT)            # no D on the first call
    second = pid.output(np.array([10.0]), DT)
    # integral 0.15 + 0.3 = 0.45 -> clamped to 0.3; D = 0.6·(10 − 5)/0.1
    assert second[0] == pytest.approx(0.9 * 10 + 0.6 * 50 + 0.3)
    assert pid.integral[0] == pytest.approx(0.3)
