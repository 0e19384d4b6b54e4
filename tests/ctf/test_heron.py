"""The `heron` profile against the real uSimMarineV22 + pMarinePIDV22 (issue 16), and its parts.

The three reference runs (logs/moos_heron_reference) are replayed through the engine: every 0.1 s the
DESIRED_SPEED / DESIRED_HEADING last posted before that time become the agent's continuous action, and
the engine's pose is compared with every NAV_* record over the whole run, to the README's run-to-run
spread: position within 1 m, mean turn rate within 10 %, time to 90 % of a step within 0.3 s.
"""
import gzip
from functools import lru_cache

import numpy as np
import pytest

from splash.ctf import CTFConfig, CTFGame
from splash.ctf.dynamics import (DynamicsMemory, HeronVehicles, MarinePIDMemory, PIDGains, params_heron,
                                 params_heron_legacy, step_moos)
from splash.ctf.observation import wrap180
from tests.data import HERON_REFERENCE

DT = 0.1
START = (300.0, 100.0)   # blue's half of a 400 x 400 m field: no wall, flag or opponent on the way
RUNS = {"spinup_2ms_then_turn90": 90.0, "spinup_1ms_then_turn180": -180.0, "spinup_2ms_then_stop": None}


@lru_cache(maxsize=None)
def reference(run: str) -> dict:
    """variable -> (times, values) of one reference run."""
    series: dict = {}
    with gzip.open(HERON_REFERENCE / f"{run}.csv.gz", "rt") as f:
        next(f)
        for line in f:
            t, var, _, value = line.rstrip("\n").split(",")
            series.setdefault(var, ([], []))
            series[var][0].append(float(t))
            series[var][1].append(float(value))
    return {k: (np.array(t), np.array(v)) for k, (t, v) in series.items()}


def latest(series: tuple, t: float) -> float:
    i = np.searchsorted(series[0], t, side="right") - 1
    return float(series[1][i]) if i >= 0 else 0.0


@lru_cache(maxsize=None)
def replay(run: str, profile: str = "heron") -> np.ndarray:
    """(T, 5) time, x, y, heading (compass, unwrapped), speed of the engine driven by the run's DESIRED_*."""
    ref = reference(run)
    t_nav = ref["NAV_X"][0]
    t0, steps = t_nav[0], int(round((t_nav[-1] - t_nav[0]) / DT))
    cfg = CTFConfig(profile=profile, team_size=1, world_size=(400.0, 400.0), max_time=200.0)
    game = CTFGame(cfg, n_games=1)
    game.reset(pos=[[START, (50.0, 300.0)]], heading=[[0.0, 0.0]])
    rows = [(t0, 0.0, 0.0, 0.0, 0.0)]
    action = np.zeros((1, 2, 2))
    for k in range(1, steps + 1):
        t = t0 + k * DT
        action[0, 0] = latest(ref["DESIRED_SPEED"], t), wrap180(latest(ref["DESIRED_HEADING"], t) - game.heading[0, 0])
        game.step(action)
        x, y = game.pos[0, 0] - START
        rows.append((t, x, y, game.heading[0, 0], game.speed[0, 0]))
    out = np.array(rows)
    out[:, 3] = np.degrees(np.unwrap(np.radians(out[:, 3])))
    return out


def nav(run: str) -> np.ndarray:
    """(T, 5) time, x, y, heading (unwrapped), speed of the run's NAV_* records."""
    ref = reference(run)
    cols = [ref["NAV_X"][0]] + [ref[v][1] for v in ("NAV_X", "NAV_Y", "NAV_HEADING", "NAV_SPEED")]
    out = np.stack(cols, axis=1)
    out[:, 3] = np.degrees(np.unwrap(np.radians(out[:, 3])))
    return out


def at(track: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(t, track[:, 0], track[:, i]) for i in range(1, 5)], axis=1)


def phases(run: str) -> tuple:
    t, k = reference(run)["HERON_PHASE"]
    return t[k == 1][0], t[k == 2][0]


def crossing(t: np.ndarray, v: np.ndarray, level: float, after: float, rising: bool = True) -> float:
    """First time after ``after`` that ``v`` reaches ``level`` (falls below it), interpolated between
    samples; inf if it never does."""
    reached = (t > after) & ((v >= level) if rising else (v < level))
    if not reached.any():
        return np.inf
    i = int(np.argmax(reached))
    if i == 0 or v[i] == v[i - 1]:
        return float(t[i])
    return float(t[i - 1] + (level - v[i - 1]) / (v[i] - v[i - 1]) * (t[i] - t[i - 1]))


def figures(run: str, track: np.ndarray) -> dict:
    """The README's figures of one run, from a (time, x, y, heading, speed) track at the NAV times."""
    t, x, y, h, s = track.T
    t1, t2 = phases(run)
    cruise = reference(run)["DESIRED_SPEED"][1].max()
    out = {"t50": crossing(t, s, 0.5 * cruise, t1) - t1, "t90": crossing(t, s, 0.9 * cruise, t1) - t1}
    step = RUNS[run]
    if step is None:   # coast-down: speed falls to half and to 0.1 m/s; distance to the end of the run
        out["half"] = crossing(t, s, 0.5 * cruise, t2, rising=False) - t2
        out["stop"] = crossing(t, s, 0.1, t2, rising=False) - t2
        out["coast"] = float(np.hypot(x[-1] - np.interp(t2, t, x), y[-1] - np.interp(t2, t, y)))
        return out
    before = np.nonzero(t <= t2)[0][-1]   # the heading the step starts from
    turned = (h - h[before]) * np.sign(step)
    t10 = crossing(t, turned, 0.1 * abs(step), t2)
    t90 = crossing(t, turned, 0.9 * abs(step), t2)
    out.update(rate=0.8 * abs(step) / (t90 - t10), to90=t90 - t2, lowest=float(s[t >= t2].min()),
               after10=float(np.interp(t2 + 10, t, turned)), after20=float(np.interp(t2 + 20, t, turned)))
    return out


@pytest.mark.parametrize("run", RUNS)
def test_replayed_desired_values_reproduce_the_nav_records_over_the_whole_run(run):
    ref = nav(run)
    model = at(replay(run), ref[:, 0])
    off = np.hypot(model[:, 0] - ref[:, 1], model[:, 1] - ref[:, 2])
    assert off.max() < 1.0, f"position {off.max():.2f} m off at t = {ref[off.argmax(), 0]:.1f} s"
    assert np.abs(model[:, 2] - ref[:, 3]).max() < 3.0        # heading, deg
    assert np.abs(model[:, 3] - ref[:, 4]).max() < 0.05       # speed, m/s (NAV_SPEED is snapped to 0.01)
    mine, real = figures(run, np.column_stack([ref[:, 0], model])), figures(run, ref)
    assert abs(mine["t90"] - real["t90"]) < 0.3 and abs(mine["t50"] - real["t50"]) < 0.3
    if RUNS[run] is None:
        assert abs(mine["half"] - real["half"]) < 0.3 and abs(mine["stop"] - real["stop"]) < 0.3
        assert mine["coast"] == pytest.approx(real["coast"], abs=0.5)
        return
    # mean turn rate over the first 10 and 20 s of the step, and between 10 % and 90 % of it where the
    # run gets there (the 180° turn at 1 m/s does not in 20 s)
    assert mine["after10"] == pytest.approx(real["after10"], rel=0.10)
    assert mine["after20"] == pytest.approx(real["after20"], rel=0.10)
    assert np.isfinite(real["to90"]) == np.isfinite(mine["to90"])
    if np.isfinite(real["to90"]):
        assert mine["rate"] == pytest.approx(real["rate"], rel=0.10)
        assert abs(mine["to90"] - real["to90"]) < 0.3
    assert mine["lowest"] == pytest.approx(real["lowest"], abs=0.05)


def test_the_reference_runs_show_the_readme_figures():
    """The copied runs are the README's: +90° at 10.6°/s, 90 % after 6.9 s; 180° turned 51° / 154°."""
    turn90 = figures("spinup_2ms_then_turn90", nav("spinup_2ms_then_turn90"))
    assert turn90["rate"] == pytest.approx(10.6, abs=0.2) and turn90["to90"] == pytest.approx(6.9, abs=0.1)
    assert turn90["t90"] == pytest.approx(12.0, abs=0.15) and turn90["lowest"] == pytest.approx(1.49, abs=0.02)
    turn180 = figures("spinup_1ms_then_turn180", nav("spinup_1ms_then_turn180"))
    assert turn180["after10"] == pytest.approx(51, abs=1.5) and turn180["after20"] == pytest.approx(154, abs=1.5)
    assert turn180["lowest"] == pytest.approx(0.19)
    stop = figures("spinup_2ms_then_stop", nav("spinup_2ms_then_stop"))
    assert stop["half"] == pytest.approx(4.0, abs=0.1) and stop["stop"] == pytest.approx(12.6, abs=0.1)
    assert stop["coast"] == pytest.approx(9.4, abs=0.1)


def test_the_pyquaticus_model_turns_about_twice_as_fast_as_the_moos_apps():
    """Why issue 16 exists: heron-pyquaticus has neither the turn-speed map nor the averaged derivative."""
    real = figures("spinup_2ms_then_turn90", nav("spinup_2ms_then_turn90"))
    ref = nav("spinup_2ms_then_turn90")
    fast = figures("spinup_2ms_then_turn90",
                   np.column_stack([ref[:, 0], at(replay("spinup_2ms_then_turn90", "heron-pyquaticus"), ref[:, 0])]))
    assert fast["rate"] > 1.8 * real["rate"] and fast["to90"] < 0.6 * real["to90"]


# ---- the parts ------------------------------------------------------------------------------------
def test_yaw_derivative_is_the_mean_of_the_last_nine_difference_quotients():
    pid = MarinePIDMemory(PIDGains(kp=0.0, kd=1.0), 9, (1,))
    run = np.ones(1, dtype=bool)
    errors = [0.0, 10.0, 30.0] + [30.0] * 10
    outs = [pid.output(np.array([e]), DT, run, 1e9)[0] for e in errors]
    assert outs[0] == 0.0                                  # first run: no derivative
    assert outs[1] == pytest.approx(100.0)                 # (10 − 0)/0.1
    assert outs[2] == pytest.approx((100.0 + 200.0) / 2)  # mean of the two quotients so far
    assert outs[9] == pytest.approx(300.0 / 9)             # 9 samples: 100, 200 and seven zeros
    assert outs[10] == pytest.approx(200.0 / 9)            # the 100 has dropped out
    assert outs[11] == 0.0


def test_yaw_loop_runs_only_where_asked_and_measures_time_since_its_last_run():
    pid = MarinePIDMemory(PIDGains(kp=1.0, kd=1.0), 9, (2,))
    assert list(pid.output(np.array([5.0, 5.0]), DT, np.array([True, True]), 100.0)) == [5.0, 5.0]
    out = pid.output(np.array([7.0, 7.0]), DT, np.array([True, False]), 100.0)
    assert out[0] == pytest.approx(7 + 20) and out[1] == 0.0    # agent 1 did not run: no output
    out = pid.output(np.array([9.0, 9.0]), DT, np.array([True, True]), 100.0)
    assert out[0] == pytest.approx(9 + (20 + 20) / 2)
    assert out[1] == pytest.approx(9 + (9 - 5) / 0.2)           # 0.2 s since its last run
    assert pid.output(np.array([500.0, -500.0]), DT, np.array([True, True]), 100.0).tolist() == [100, -100]


def test_yaw_integral_accumulates_ki_e_dt_from_the_second_run_and_is_clamped():
    pid = MarinePIDMemory(PIDGains(kp=0.0, ki=0.3, integral_limit=0.3), 9, (1,))
    run = np.ones(1, dtype=bool)
    assert pid.output(np.array([5.0]), DT, run, 100.0)[0] == 0.0       # no time step on the first run
    assert pid.output(np.array([5.0]), DT, run, 100.0)[0] == pytest.approx(0.15)
    assert pid.output(np.array([5.0]), DT, run, 100.0)[0] == pytest.approx(0.3)   # 0.3 limit


def one_update(params, mem, speed, desired_speed, error, heading=0.0):
    arr = lambda v: np.array([float(v)])   # noqa: E731
    new, turn = step_moos(params, mem, arr(speed), arr(desired_speed), arr(error), DT, arr(heading))
    return new[0], turn[0]


def test_turn_rate_grows_with_speed_up_to_five_metres_per_second():
    p = params_heron()
    for speed, thrust in ((1.0, 40.0), (2.0, 100.0)):
        mem = DynamicsMemory(p, (1,))
        mem.restart(np.array([0]), p, np.zeros(1), np.array([speed]))   # with the thrust that holds it
        assert mem.thrust[0] == thrust
        new, turn = one_update(p, mem, speed, speed, 2.0)   # small: the turn loss stays within braking
        rudder = 0.9 * 2.0                                  # first run: P only
        assert new == pytest.approx(speed * (1 - 0.85 * rudder / 100))
        # δ·(turn_rate·v/5 / 100)·dt·T/50, v = the new (mapped) speed
        assert turn == pytest.approx(rudder * 60 * new / 5 / 100 * DT * thrust / 50)
    legacy = params_heron_legacy()
    mem = DynamicsMemory(legacy, (1,))
    mem.restart(np.array([0]), legacy, np.zeros(1), np.array([1.0]))
    _, turn = one_update(legacy, mem, 1.0, 1.0, 2.0)
    assert turn == pytest.approx(1.8 * 60 / 100 * DT * 40 / 50)   # no turn-speed map: full rate


def test_the_pid_reads_nav_posted_every_second_update_with_the_speed_snapped():
    p = params_heron()
    mem = DynamicsMemory(p, (1,))
    seen = []
    speed = 0.0
    for _ in range(6):
        new, _ = one_update(p, mem, speed, 2.0, 0.0)
        speed = 0.5 * (new + speed)
        seen.append((mem.nav_speed[0], speed))
    # the 1st update reads the start, the 2nd the state after the 1st, the 3rd the same, the 4th the 3rd's
    assert seen[0][0] == 0.0 and seen[0][1] == pytest.approx(0.025)
    assert seen[1][0] == pytest.approx(0.03)   # 0.025 m/s snapped to 0.03, as NAV_SPEED shows it
    assert seen[2][0] == seen[1][0] and seen[3][0] == pytest.approx(np.floor(seen[2][1] * 100 + 0.5) / 100)
    assert seen[3][0] != seen[2][0] and seen[4][0] == seen[3][0]


def test_a_heading_error_of_exactly_180_degrees_turns_left():
    p = params_heron()
    mem = DynamicsMemory(p, (1,))
    mem.restart(np.array([0]), p, np.zeros(1), np.array([1.0]))
    _, turn = one_update(p, mem, 1.0, 1.0, -180.0)
    assert turn < 0


def test_no_thrust_no_rudder_and_the_yaw_loop_waits():
    p = params_heron()
    mem = DynamicsMemory(p, (1,))
    new, turn = one_update(p, mem, 0.0, 0.0, 90.0)
    assert (new, turn, mem.thrust[0], mem.heading_pid.count[0]) == (0.0, 0.0, 0.0, 0)


def test_legacy_pid_cuts_thrust_at_desired_speed_zero():
    for params, coasting in ((params_heron(), True), (params_heron_legacy(), False)):
        mem = DynamicsMemory(params, (1,))
        mem.restart(np.array([0]), params, np.zeros(1), np.array([2.0]))
        one_update(params, mem, 2.0, 0.0, 0.0)
        assert (mem.thrust[0] > 0) == coasting   # V22 winds the thrust down by the speed error


def test_the_engine_steps_many_games_like_one_and_freezes_finished_ones():
    cfg = CTFConfig(profile="heron", team_size=1, max_time=3.0)
    rng = np.random.default_rng(1)
    actions = np.stack([rng.uniform([0, -180], [2, 180], (4, 2)) for _ in range(40)])  # (T, games, 2)
    many = CTFGame(cfg, n_games=4)
    many.reset(pos=[[(100.0, 40.0), (30.0, 40.0)]] * 4, heading=[[0.0, 90.0]] * 4)
    for a in actions:
        act = np.zeros((4, 2, 2))
        act[:, 0] = a
        many.step(act)
    for g in range(4):
        one = CTFGame(cfg, n_games=1)
        one.reset(pos=[[(100.0, 40.0), (30.0, 40.0)]], heading=[[0.0, 90.0]])
        for a in actions[:30]:   # max_time 3 s: the game ends after 30 steps and stays frozen
            act = np.zeros((1, 2, 2))
            act[0, 0] = a[g]
            one.step(act)
        np.testing.assert_allclose(many.pos[g], one.pos[0], atol=1e-12)
        np.testing.assert_allclose(many.heading[g], one.heading[0], atol=1e-12)
        for a_many, a_one in zip(many._mem.arrays(), one._mem.arrays()):
            np.testing.assert_allclose(a_many[g], a_one[0], atol=1e-12)


def test_reset_gives_the_moos_models_fresh_controllers():
    cfg = CTFConfig(profile="heron", team_size=1)
    game = CTFGame(cfg, n_games=1)
    for _ in range(20):
        game.step(np.array([[2, 16]]))
    game.reset(heading=[[45.0, 90.0]], speed=[[1.0, 0.0]])
    mem = game._mem
    assert mem.heading_pid.count[0, 0] == 0 and not mem.heading_pid.history.any()
    assert mem.nav_heading[0, 0] == 45.0 and mem.nav_speed[0, 0] == 1.0 and mem.thrust[0, 0] == 40.0


def test_heron_vehicles_follow_the_reference_run_like_the_engine():
    run = "spinup_2ms_then_turn90"
    ref = reference(run)
    t0, track = ref["NAV_X"][0][0], replay(run)
    boat = HeronVehicles(n=2, heading=0.0)
    posted = []
    for k in range(1, len(track)):
        t = t0 + k * DT
        boat.advance(latest(ref["DESIRED_SPEED"], t), latest(ref["DESIRED_HEADING"], t), DT)
        posted.append(boat.nav_posted)
    out = boat.nav()
    assert out["NAV_X"][1] == out["NAV_X"][0]                      # both vehicles alike
    assert out["NAV_X"][0] == pytest.approx(track[-1, 1], abs=1e-9)
    assert out["NAV_Y"][0] == pytest.approx(track[-1, 2], abs=1e-9)
    assert out["NAV_HEADING"][0] == pytest.approx(track[-1, 3] % 360.0, abs=1e-9)
    assert posted[:4] == [True, False, True, False]
    with pytest.raises(ValueError, match="heron-pyquaticus"):
        HeronVehicles(profile="heron-pyquaticus")


def test_every_profile_says_what_it_is_faithful_to_in_sim_play_help():
    from click.testing import CliRunner

    from splash.cli import main
    from splash.ctf.config import PROFILE_DOCS, PROFILES

    result = CliRunner().invoke(main, ["sim", "play", "--help"], terminal_width=200)
    assert result.exit_code == 0
    assert set(PROFILE_DOCS) == set(PROFILES)
    for name, doc in PROFILE_DOCS.items():
        assert f"{name:<17}{doc}" in result.output


def test_heron_vehicles_refuse_bad_settings_by_name():
    with pytest.raises(ValueError, match="max_speed"):
        HeronVehicles(max_speed=0.0)
    with pytest.raises(ValueError, match="speed"):
        HeronVehicles(speed=3.0)
    with pytest.raises(ValueError, match="dt"):
        HeronVehicles().advance(1.0, 0.0, dt=0.0)
    slow = HeronVehicles(max_speed=1.0)
    for _ in range(300):
        slow.advance(2.0, 0.0)
    assert slow.speed[0] <= 1.0 + 1e-12   # the command is clipped to the top speed
