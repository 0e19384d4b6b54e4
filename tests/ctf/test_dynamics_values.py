"""Hand-worked values for the dynamics rules the mutation check found untested (issue 15).

Each test pins one rule of ctf.md §2 with numbers worked out by hand: the 2024 no-turn threshold
from both sides, the Heron thrust floor and rudder cut, the zero-turn-at-rest rule, the profile
constants of §2.2 and the mission files, the MOOS apps' NAV_* phase per game, and the
`HeronVehicles` defaults and limits the MOOS vehicle app relies on.
"""
import numpy as np
import pytest

from splash.ctf import CTFConfig, CTFGame
from splash.ctf.dynamics import (DynamicsMemory, HeronVehicles, MarinePIDMemory, PIDGains, _snap, params_2024,
                                 params_heron, params_heron_legacy, params_heron_pyquaticus, step_2024, step_moos,
                                 step_pyquaticus)

from tests.ctf.test_dynamics import DT, call as one

NORTH = np.zeros(1)   # step_moos also takes the true heading


# ---- 2024: no turn while the mean speed is below 0.5 m/s ------------------------------------------
@pytest.mark.parametrize("speed, thrust, turns", [(0.4, 8.0, False), (0.6, 12.0, True)])
def test_2024_turns_only_when_the_mean_of_old_and_new_speed_reaches_half_a_metre(speed, thrust, turns):
    p = params_2024()
    mem = DynamicsMemory(p, (1,))
    mem.thrust[:] = thrust                  # the thrust that holds `speed` (map 20 -> 1 m/s)
    mem.heading_pid.prev_error[:] = 10.0    # same error as last update: no D term
    new, turn = one(step_2024, p, mem, speed, speed, 10.0)
    # δ = 0.35·10 = 3.5; loss 0.85·0.035 = 0.02975 subtracted (2024 quirk); no accel clamp
    assert new == pytest.approx(speed - 0.02975)
    # mean (s + s − 0.02975)/2 = 0.385 (< 0.5: no turn; a 0.25 threshold would turn) or 0.585
    # turn = δ·0.7·dt·(1 + (T − 50)/50): T = 12 -> 3.5·0.07·0.24 = 0.0588
    assert turn == (pytest.approx(3.5 * 0.07 * (1 + (thrust - 50) / 50)) if turns else 0.0)


# ---- Heron (pyquaticus 2025 and the MOOS apps): thrust floor, rudder cut, zero turn at rest --------
@pytest.mark.parametrize("step", [step_pyquaticus, step_moos])
def test_thrust_below_a_hundredth_is_cut(step):
    p = params_heron() if step is step_moos else params_heron_pyquaticus()
    kw = {"heading": NORTH} if step is step_moos else {}
    for desired, thrust in ((0.005, 0.0), (0.01, 0.01)):   # "thrust < 0.01 -> 0": 0.01 itself stays
        mem = DynamicsMemory(p, (1,))
        one(step, p, mem, 0.0, desired, 0.0, **kw)
        assert mem.thrust[0] == thrust


def test_pyquaticus_small_thrust_still_steers():
    p = params_heron_pyquaticus()
    mem = DynamicsMemory(p, (1,))
    new, turn = one(step_pyquaticus, p, mem, 0.0, 0.5, 10.0)
    # T = 0.5 (> 0: the rudder works); δ = 0.9·10 = 9 (no D on the first call); map(0.5) = 0.0125
    assert mem.thrust[0] == 0.5
    assert new == pytest.approx(0.0125 * (1 - 0.85 * 0.09))
    assert turn == pytest.approx(9 * 0.5 * 0.6 * DT / 50)   # δ·T·(turn_rate/100)·dt/50


def test_moos_small_thrust_runs_the_yaw_loop_and_steers():
    p = params_heron()
    mem = DynamicsMemory(p, (1,))
    new, turn = one(step_moos, p, mem, 0.0, 0.5, 10.0, heading=NORTH)
    assert mem.thrust[0] == 0.5 and mem.heading_pid.count[0] == 1
    # δ = 9; new = map(0.5)·(1 − 0.85·0.09); rate = 60·new/5 (turn-speed map)
    assert new == pytest.approx(0.0125 * (1 - 0.85 * 0.09))
    assert turn == pytest.approx(9 * 0.5 * (60 * new / 5 / 100) * DT / 50)


@pytest.mark.parametrize("step", [step_pyquaticus, step_moos])
def test_heron_turns_at_a_new_speed_of_exactly_one_metre_per_second(step):
    """Only a new speed of 0 stops the turn: braking from 1.05 m/s lands on exactly 1.0 and turns."""
    p = params_heron() if step is step_moos else params_heron_pyquaticus()
    mem = DynamicsMemory(p, (1,))
    mem.restart(np.array([0]), p, np.zeros(1), np.array([1.05]))   # thrust 43 holds 1.05 m/s
    kw = {"heading": NORTH} if step is step_moos else {}
    new, turn = one(step, p, mem, 1.05, 1.05, 10.0, **kw)
    # δ = 9: map speed 1.05·(1 − 0.0765) = 0.9697 is below the braking limit 1.05 − 0.5·0.1 = 1.0
    assert new == 1.0
    rate = 60.0 * (1.0 / 5.0 if step is step_moos else 1.0)
    assert turn == pytest.approx(9 * 43.0 * rate / 100 * DT / 50)


def test_legacy_yaw_loop_runs_without_thrust_the_v22_one_waits():
    legacy = params_heron_legacy()
    mem = DynamicsMemory(legacy, (1,))
    mem.restart(np.array([0]), legacy, np.zeros(1), np.array([1.0]))
    one(step_moos, legacy, mem, 1.0, 0.0, 30.0, heading=NORTH)
    assert mem.thrust[0] == 0.0 and mem.heading_pid.count[0] == 1   # desired 0 cuts thrust; loop ran
    mem.restart(np.array([0]), legacy, np.zeros(1), np.array([1.0]))
    one(step_moos, legacy, mem, 1.0, 0.001, 0.0, heading=NORTH)
    assert mem.thrust[0] == 0.0                                     # |desired| <= 0.001 counts as a stop
    v22 = params_heron()
    mem = DynamicsMemory(v22, (1,))
    one(step_moos, v22, mem, 0.0, 0.0, 30.0, heading=NORTH)
    assert mem.thrust[0] == 0.0 and mem.heading_pid.count[0] == 0   # no thrust: the loop waits


# ---- the profile constants (ctf.md §2.2; mission files charles-2025) -------------------------------
@pytest.mark.parametrize("make", [params_heron, params_heron_legacy, params_heron_pyquaticus])
def test_heron_profiles_have_the_documented_constants(make):
    p = make()
    assert p.max_speed == 2.0 and make(1.7).max_speed == 1.7
    assert (p.map_thrust, p.map_speed) == ((0.0, 40.0, 100.0), (0.0, 1.0, 2.0))
    assert (p.max_thrust, p.max_rudder, p.turn_rate, p.turn_loss, p.max_acc, p.max_dec) == \
        (100.0, 100.0, 60.0, 0.85, 0.0, 0.5)
    assert (p.speed_pid.kp, p.speed_pid.kd, p.speed_pid.ki) == (1.0, 0.0, 0.0)
    assert (p.heading_pid.kp, p.heading_pid.kd, p.heading_pid.ki) == (0.9, 0.6, 0.0)
    if make is params_heron_pyquaticus:
        assert p.moos is None and p.heading_pid.zero_first_derivative is True
    else:
        legacy = make is params_heron_legacy
        m = p.moos
        assert (m.deriv_samples, m.nav_every, m.nav_speed_step) == (9, 2, 0.01)
        assert m.turn_full_speed == (0.0 if legacy else 5.0)
        assert m.yaw_needs_thrust is (not legacy) and m.stop_cuts_thrust is legacy


def test_nav_phase_is_kept_per_game_when_one_game_is_reset():
    """NAV_* are posted after every second update of each game: resetting one game restarts only its
    phase, so a reset game moves like a fresh one and the other like it was never touched."""
    cfg = CTFConfig(profile="heron", team_size=1)
    start = dict(pos=[[(100.0, 40.0), (30.0, 40.0)]], heading=[[0.0, 90.0]])
    act = np.array([[2, 16]])   # +90° at full speed: the heading changes every update
    both = CTFGame(cfg, n_games=2)
    both.reset(**{k: v * 2 for k, v in start.items()})
    both.step(np.repeat(act, 2, 0))
    both.reset(games=[1], **start)
    for _ in range(3):
        both.step(np.repeat(act, 2, 0))
    for g, steps in ((0, 4), (1, 3)):
        alone = CTFGame(cfg, n_games=1)
        alone.reset(**start)
        for _ in range(steps):
            alone.step(act)
        np.testing.assert_array_equal(both.heading[g], alone.heading[0])
        np.testing.assert_array_equal(both.pos[g], alone.pos[0])


# ---- HeronVehicles: what the MOOS vehicle app relies on -------------------------------------------
def test_heron_vehicles_defaults_and_nav_names():
    boat = HeronVehicles()
    out = boat.nav()
    assert sorted(out) == ["NAV_HEADING", "NAV_SPEED", "NAV_X", "NAV_Y"]
    assert [v.tolist() for v in (out["NAV_X"], out["NAV_Y"], out["NAV_HEADING"], out["NAV_SPEED"])] == \
        [[0.0], [0.0], [0.0], [0.0]]
    assert HeronVehicles(heading=-90.0).heading.tolist() == [270.0]
    assert HeronVehicles(heading=450.0).heading.tolist() == [90.0]
    assert HeronVehicles(speed=2.0).speed.tolist() == [2.0]        # the top speed itself is allowed
    legacy = HeronVehicles(profile="heron-legacy")
    assert legacy.params.moos.stop_cuts_thrust
    with pytest.raises(ValueError) as err:
        HeronVehicles(profile="splash2024")
    assert str(err.value) == ("HeronVehicles: profile 'splash2024' is not a MOOS Heron profile "
                              "('heron' or 'heron-legacy')")


def test_heron_vehicles_step_a_tenth_of_a_second_by_default_and_clip_the_command():
    def run(speed_cmd, dt=None):
        boat = HeronVehicles(speed=1.0, heading=10.0)
        for _ in range(5):
            boat.advance(speed_cmd, 40.0) if dt is None else boat.advance(speed_cmd, 40.0, dt)
        return np.array([boat.x[0], boat.y[0], boat.heading[0], boat.speed[0]])

    np.testing.assert_array_equal(run(1.0), run(1.0, 0.1))
    np.testing.assert_array_equal(run(-1.0), run(0.0))      # desired speed clipped to [0, max]
    np.testing.assert_array_equal(run(5.0), run(2.0))
    assert not np.array_equal(run(0.0), run(2.0))


def test_heron_vehicles_heading_wraps_to_0_360():
    boat = HeronVehicles(speed=1.0, heading=359.0)
    seen = []
    for _ in range(20):
        boat.advance(1.0, 30.0)
        seen.append(boat.heading[0])
    assert all(0.0 <= h < 360.0 for h in seen) and seen[0] > 359.0 and 0.0 < seen[-1] < 30.0


# ---- 2024 ties and reverse thrust ---------------------------------------------------------------
def test_2024_a_change_of_exactly_max_acc_dt_is_not_clamped():
    p = params_2024()
    mem = DynamicsMemory(p, (1,))
    new, _ = one(step_2024, p, mem, 0.0, 0.1, 0.0)    # T = 20·0.1 = 2 -> map 0.1: (0.1 − 0)/0.1 = 1, not > 1
    assert mem.thrust[0] == 2.0 and new == 0.1
    new, _ = one(step_2024, p, mem, 0.1, 0.0, 0.0)    # T = 2 − 20·0.1 = 0 -> 0: a drop of exactly 1 m/s²
    assert mem.thrust[0] == 0.0 and new == 0.0


def test_2024_fixed_turns_at_a_mean_speed_of_exactly_half_a_metre():
    p = params_2024()
    mem = DynamicsMemory(p, (1,))
    mem.heading_pid.prev_error[:] = 10.0
    new, turn = one(step_2024, p, mem, 0.45, 1.5, 10.0, fixed=True)
    # T = 20·1.05 = 21 -> map 1.05·(1 − 0.02975) = 1.019, accel-limited to 0.45 + 0.1: mean 0.5 turns
    assert new == 0.55
    assert turn == pytest.approx(3.5 * 0.07 * (1 + (21 - 50) / 50))


def test_2024_reverse_thrust_turns_the_other_way():
    p = params_2024()
    mem = DynamicsMemory(p, (1,))
    mem.thrust[:] = 5.0
    mem.heading_pid.prev_error[:] = 10.0
    new, turn = one(step_2024, p, mem, 1.5, 0.5, 10.0)
    # T = 5 + 20·(0.5 − 1.5) = −15 -> map −0.3; −0.3 − 0.02975, decel quirk −0.1; mean 0.535 ≥ 0.5
    assert mem.thrust[0] == -15.0
    assert new == pytest.approx(-0.42975)
    assert turn == pytest.approx(-3.5 * 0.07 * (1 + (15 - 50) / 50))   # |T| in the rate, sign flipped
    assert p.thrust_to_speed(np.array([-50.0]))[0] == -1.0              # map −100 -> −2 m/s


# ---- Heron: no acceleration limit, speed capped at the profile's max ------------------------------
@pytest.mark.parametrize("step", [step_pyquaticus, step_moos])
def test_heron_speed_jumps_up_without_a_limit_and_is_capped_at_max_speed(step):
    for max_speed, thrust, expected in ((2.0, 40.0, 1.0), (1.0, 100.0, 1.0)):
        p = params_heron(max_speed) if step is step_moos else params_heron_pyquaticus(max_speed)
        mem = DynamicsMemory(p, (1,))
        mem.restart(np.array([0]), p, np.zeros(1), np.array([0.5]))
        mem.thrust[:] = thrust
        kw = {"heading": NORTH} if step is step_moos else {}
        new, _ = one(step, p, mem, 0.5, 0.5, 0.0, **kw)
        # T stays (no speed error); map(40) = 1.0: from 0.5 in one update (max_acc 0 = unlimited);
        # map(100) = 2.0 is cut to the 1.0 m/s top speed
        assert mem.thrust[0] == thrust and new == expected


# ---- the MOOS yaw loop with agents that do not all run --------------------------------------------
def test_yaw_loop_first_run_of_a_late_agent_has_no_derivative_and_counts_its_own_runs():
    pid = MarinePIDMemory(PIDGains(kp=1.0, kd=1.0), 9, (2,))
    pid.output(np.array([5.0, 5.0]), DT, np.array([True, False]), 100.0)
    out = pid.output(np.array([7.0, 3.0]), DT, np.array([True, True]), 100.0)
    assert out[0] == pytest.approx(7 + (7 - 5) / 0.1)
    assert out[1] == 3.0                              # agent 1's first run: P only
    assert pid.count.tolist() == [2, 1]
    pid.output(np.array([7.0, 3.0]), DT, np.array([False, True]), 100.0)
    assert pid.count.tolist() == [2, 2]


def test_yaw_integral_is_clamped_both_ways_kept_where_the_loop_waits_and_added_to_p():
    pid = MarinePIDMemory(PIDGains(kp=1.0, ki=0.3, integral_limit=0.3), 9, (2,))
    both = np.array([True, True])
    pid.output(np.array([5.0, -5.0]), DT, both, 100.0)         # first run: no time step
    for _ in range(3):   # +-0.15 a run: 0.15, 0.3, 0.45 -> clamped to +-0.3
        out = pid.output(np.array([5.0, -5.0]), DT, both, 100.0)
    assert pid.integral.tolist() == pytest.approx([0.3, -0.3])
    assert out.tolist() == pytest.approx([5.3, -5.3])           # P + I
    out = pid.output(np.array([-5.0, 5.0]), DT, np.array([True, False]), 100.0)
    assert pid.integral.tolist() == pytest.approx([0.15, -0.3])  # agent 1 did not run: kept
    assert out.tolist() == pytest.approx([-5.0 + 0.15, 0.0])


def test_snap_to_a_step_of_zero_leaves_the_value():
    assert _snap(np.array([0.123]), 0.0).tolist() == [0.123]
    assert _snap(np.array([0.125]), 0.01).tolist() == pytest.approx([0.13])


def test_pid_integral_is_clamped_both_ways_at_its_limit():
    # ki 1, dt 0.1: the integral moves 0.1 a call at an error of 1 and stops at the limit 0.5
    from splash.ctf.dynamics import PIDMemory
    for sign in (1.0, -1.0):
        pid = PIDMemory(PIDGains(kp=0.0, ki=1.0, integral_limit=0.5), (1,))
        outs = [float(pid.output(np.array([sign]), 0.1)[0]) for _ in range(8)]
        np.testing.assert_allclose(outs, sign * np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.5, 0.5, 0.5]), atol=1e-12)


def test_speed_to_thrust_takes_the_smallest_thrust_of_a_plateau():
    # the map holds 1 m/s from 20 % to 40 % thrust: the smallest thrust that holds it is 20 %
    from dataclasses import replace
    p = replace(params_2024(), map_thrust=(0.0, 20.0, 40.0, 60.0), map_speed=(0.0, 1.0, 1.0, 2.0))
    np.testing.assert_allclose(p.speed_to_thrust(np.array([0.5, 1.0, 1.5, 2.0])), [10.0, 20.0, 50.0, 60.0])
    v = np.linspace(0.0, 2.0, 41)
    np.testing.assert_allclose(p.thrust_to_speed(p.speed_to_thrust(v)), v, atol=1e-12)


@pytest.mark.parametrize("thrust, speed, message", [
    ((0.0, 20.0), (0.0,), "equal-length"),
    ((0.0, 20.0, 10.0), (0.0, 1.0, 2.0), "strictly increasing"),
    ((0.0, 20.0, 40.0), (0.0, 1.0, 0.5), "not decreasing"),
    ((-100.0, -50.0), (-2.0, -1.0), "thrust >= 0"),
])
def test_a_bad_thrust_map_is_refused_by_name(thrust, speed, message):
    from dataclasses import replace
    with pytest.raises(ValueError, match=message):
        replace(params_2024(), map_thrust=thrust, map_speed=speed)
