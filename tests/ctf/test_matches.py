"""The heuristic matches of ctf.md §6.4, and the audit that pins the engine behind them.

The easy heuristics are deterministic, so an easy match is one fixed trajectory. Rather than pin
scores taken from our own runs, the engine is checked step by step against `ScalarGame`: a plain,
one-agent-at-a-time reading of the 2024 rules (ctf.md §1.4-§1.10, §2.1) and of the easy
heuristics (§6.1-§6.4), written independently of the vectorized code on purpose. The oracle is
itself checked against pyquaticus 2024's recorded traces (tests/data/pyquaticus_traces): it follows
them exactly as far as the engine does and leaves them at the same step, i.e. it shares the engine's
remaining misreading of the original's arithmetic (issue 6). The §6.4 reference scores are headless;
`--rendered-physics` is only the stepping the original uses when it renders.
"""
import math
from pathlib import Path
from typing import Dict, List, Tuple

import numpy as np
import pytest

from splash.ctf import keepout2024
from splash.ctf import CTFGame
from splash.ctf.config import CTFConfig
from splash.ctf.dynamics import DynamicsMemory, params_2024, step_2024
from splash.ctf.match import run_match
from splash.ctf.reference import load_trace

MATCH = CTFConfig(max_time=600.0, max_score=10)
STEPS = 6000                       # 600 s at 10 Hz

# ---- an independent scalar oracle ---------------------------------------------------------------

_THRUST = [-100.0, 0.0, 20.0, 40.0, 60.0, 80.0, 100.0]
_SPEED = [-2.0, 0.0, 1.0, 2.0, 3.0, 5.0, 5.0]
_TABLE = [(s, float(h)) for s in (1.5, 0.75) for h in (180, 135, 90, 45, 0, -45, -90, -135)] + [(0.0, 0.0)]


def _wrap(deg: float) -> float:
    while deg > 180.0:
        deg -= 360.0
    while deg < -180.0:
        deg += 360.0
    return deg


def _bearing_2024(frm, to, heading: float) -> float:
    """Relative bearing as the original computes it: compass (90 − atan2(dy, dx)) mod 360, then
    (compass − heading) mod 360, each folded to (−180, 180]."""
    compass = _wrap((90.0 - math.degrees(math.atan2(to[1] - frm[1], to[0] - frm[0]))) % 360.0)
    return _wrap((compass - heading) % 360.0)


def _range_bearing(frm, to, heading: float) -> Tuple[float, float]:
    dx, dy = to[0] - frm[0], to[1] - frm[1]
    return math.hypot(dx, dy), _wrap(math.degrees(math.atan2(dx, dy)) - heading)


class _Boat:
    def __init__(self, ident: int, team: int, pos: List[float], heading: float):
        self.id, self.team, self.pos, self.prev, self.heading = ident, team, pos, list(pos), heading
        self.speed = self.thrust = self.prev_heading_error = 0.0
        self.tagged = self.has_flag = False
        self.on_side, self.cooldown = True, 30.0


class ScalarGame:
    """n v n (2v2 unless told), 2024 rules, no obstacles; every agent handled in id order as ctf.md
    describes. ``start`` = (positions, headings) of all agents replaces the §1.13 spawn."""

    W, H, R, CATCH, KEEPOUT, COOL, VMAX, DT = 160.0, 80.0, 2.0, 10.0, 5.0, 30.0, 1.5, 0.1
    HOME = ((140.0, 40.0), (20.0, 40.0))

    def __init__(self, n: int = 2, start=None):
        if start is None:
            start = ([[120.0 if i < n else 40.0, 80.0 / (n + 1) * (i % n + 1)] for i in range(2 * n)],
                     [-90.0 if i < n else 90.0 for i in range(2 * n)])
        self.boats = [_Boat(i, i // n, [float(v) for v in start[0][i]], float(start[1][i]))
                      for i in range(2 * n)]
        self.flag = [list(self.HOME[0]), list(self.HOME[1])]
        self.taken = [False, False]
        self.captures, self.grabs, self.tags = [0, 0], [0, 0], [0, 0]

    def step(self, actions: List[int]) -> None:
        for b in self.boats:
            b.cooldown = min(b.cooldown + self.DT, self.COOL)
        for b in self.boats:
            self._move(b, actions[b.id])
        self._events()

    def _move(self, b: _Boat, action: int) -> None:
        """§2.1 in the original's own arithmetic: actions reach the controllers as a float32
        (speed, heading) pair, and above 0.1 m/s speed and heading are read back from a float32
        velocity vector, so a boat's speed is then a float32 (kept as np.float32 here, and a
        float32 minus a float32 is a float32 difference)."""
        x, y = b.pos
        b.on_side = x >= 80.0 if b.team == 0 else x <= 80.0
        if b.tagged:
            want, error = self.VMAX, _bearing_2024(b.pos, self.HOME[b.team], b.heading)
            speed_error = want - float(b.speed)
        else:
            want32, error32 = (np.float32(v) for v in _TABLE[action])
            want, error = float(want32), float(error32)
            both32 = isinstance(b.speed, np.float32)
            speed_error = float(want32 - b.speed) if both32 else want - float(b.speed)
        # §2.1 steps 1-5; the PIDs run before the out-of-bounds check
        rudder = max(-100.0, min(100.0, 0.35 * error + 0.07 * ((error - b.prev_heading_error) / self.DT)))
        b.prev_heading_error = error
        thrust = max(-70.0, min(70.0, b.thrust + 20.0 * speed_error))
        v = float(b.speed)
        s = min(float(np.interp(thrust, _THRUST, _SPEED)) - abs(rudder) / 100.0 * 0.85, self.VMAX)
        if (s - v) / self.DT > 1.0:
            s += 1.0 * self.DT
        elif (v - s) / self.DT > 1.0:
            s -= 1.0 * self.DT
        turn = rudder * 0.7 * self.DT * (1.0 + (abs(thrust) - 50.0) / 50.0)
        turn = -turn if thrust < 0 else turn
        if (s + v) / 2.0 < 0.5:
            turn = 0.0
        heading = _wrap(b.heading + turn)
        if not (self.R <= x <= self.W - self.R and self.R <= y <= self.H - self.R):   # §1.9 bounce
            self.tags[1 - b.team] += 1
            if b.has_flag:
                self._flag_home(1 - b.team)
            b.pos, b.prev = list(b.prev), list(b.prev)
            b.heading, b.speed, b.thrust, b.has_flag = _wrap(b.heading + 180.0), 0.0, 0.0, False
            return
        angle = math.radians((90.0 - heading) % 360.0)
        vel = np.array([s * math.cos(angle), s * math.sin(angle)], dtype=np.float32)
        home = np.array(self.HOME[b.team])
        if math.hypot(x - home[0], y - home[1]) < self.KEEPOUT and not self.taken[b.team]:   # §1.10
            point, vel = keepout2024.slide(np.array(b.pos), np.array(b.prev), home, self.KEEPOUT, vel)
            x, y = float(point[0]), float(point[1])
        if s > 0.1:
            s = np.linalg.norm(vel)
            heading = _wrap((90.0 - math.degrees(math.atan2(vel[1], vel[0]))) % 360.0)
        h0, h1 = math.radians(b.heading), math.radians(heading)
        mean = math.atan2(math.sin(h1) + math.sin(h0), math.cos(h1) + math.cos(h0))
        both32 = isinstance(s, np.float32) and isinstance(b.speed, np.float32)
        travel = float(s + b.speed) / 2.0 if both32 else (float(s) + float(b.speed)) / 2.0
        b.prev, b.pos = [x, y], [x + math.sin(mean) * travel * self.DT, y + math.cos(mean) * travel * self.DT]
        if b.has_flag:
            self.flag[1 - b.team] = list(b.pos)
        b.speed = self.VMAX if s > self.VMAX else (0.0 if s < 0.0 else s)
        b.heading, b.thrust = heading, thrust

    def _flag_home(self, team: int) -> None:
        self.flag[team], self.taken[team] = list(self.HOME[team]), False

    def _events(self) -> None:
        near = lambda p, q: math.hypot(p[0] - q[0], p[1] - q[1])   # noqa: E731
        for b in self.boats:                                         # grabs
            if not (b.has_flag or self.taken[1 - b.team] or b.tagged) and near(b.pos, self.flag[1 - b.team]) < self.CATCH:
                b.has_flag, self.taken[1 - b.team] = True, True
                self.grabs[b.team] += 1
        for b in self.boats:                                         # tags
            if b.on_side and b.cooldown == self.COOL and not b.tagged:
                for o in self.boats:
                    if o.team != b.team and not o.tagged and not o.on_side and 0.0 < near(b.pos, o.pos) < self.CATCH:
                        o.tagged, b.cooldown = True, 0.0
                        self.tags[b.team] += 1
                        if o.has_flag:
                            o.has_flag = False
                            self._flag_home(b.team)
                        break
        for b in self.boats:                                         # first capture only
            if b.on_side and b.has_flag:
                b.has_flag = False
                self._flag_home(1 - b.team)
                self.captures[b.team] += 1
                break
        for b in self.boats:                                         # untags
            if b.tagged and near(b.pos, self.HOME[b.team]) < self.CATCH:
                b.tagged = False

    # ---- the easy heuristics, from an agent's own view (§6.1) ----------------------------------
    def view(self, me: int) -> Dict[str, object]:
        b = self.boats[me]
        v = {"my_flag": _range_bearing(b.pos, self.HOME[b.team], b.heading),
             "their_flag": _range_bearing(b.pos, self.HOME[1 - b.team], b.heading),
             "home_bearing": _range_bearing(b.pos, self.HOME[b.team], b.heading)[1],
             "has_flag": b.has_flag, "mate_has_flag": False, "opponents": [], "opp_tagged": []}
        for o in self.boats:
            if o.id == me:
                continue
            seen = _range_bearing(b.pos, o.pos, b.heading)
            if o.team == b.team and o.has_flag:
                v["mate_has_flag"], v["their_flag"] = True, seen
            if o.team != b.team:
                v["opponents"].append(seen)
                v["opp_tagged"].append(o.tagged)
                if o.has_flag:
                    v["my_flag"] = seen
        if b.has_flag:
            v["their_flag"] = (0.0, 0.0)
        return v


def _half_speed(bearing: float) -> int:
    return 12 if -1.0 <= bearing <= 1.0 else (14 if bearing < -1.0 else 10)


def scalar_attacker(v) -> int:
    return _half_speed(v["home_bearing"] if v["has_flag"] or v["mate_has_flag"] else v["their_flag"][1])


def scalar_defender(v) -> int:
    d, b = v["my_flag"]
    if d > 21.0:
        return _half_speed(b)
    return _half_speed(math.degrees(math.atan2(-math.sin(math.radians(b)), -math.cos(math.radians(b)))))


def scalar_heuristic(v) -> int:
    d, b = v["my_flag"]
    fx, fy = d * math.cos(math.radians(b)), d * math.sin(math.radians(b))
    cx = np.mean([r * math.cos(math.radians(a)) for r, a in v["opponents"]])
    cy = np.mean([r * math.sin(math.radians(a)) for r, a in v["opponents"]])
    close = math.hypot(cx - fx, cy - fy) < 30.0
    return scalar_defender(v) if close and not all(v["opp_tagged"]) else scalar_attacker(v)


SCALAR = {"attacker:easy": scalar_attacker, "defender:easy": scalar_defender, "heuristic:easy": scalar_heuristic}


def scalar_match(specs: List[str], steps: int = STEPS):
    game = ScalarGame()
    track = [[list(b.pos) for b in game.boats]]
    for _ in range(steps):
        game.step([SCALAR[s](game.view(i)) for i, s in enumerate(specs)])
        track.append([list(b.pos) for b in game.boats])
    return game, np.array(track)


# ---- unit: the order-of-operations detail the audit found ------------------------------------


def test_full_rudder_restart_loses_exactly_the_turn_loss():
    """A boat at rest (as after a bounce) told to turn 180° at half speed.

    Fresh heading PID: δ = 0.35·180 + 0.07·180/0.1 = 189 -> 100; T = 0 + 20·0.75 = 15 -> 0.75 m/s;
    s = 0.75 − (100/100)·0.85 = −0.1. The decel clamp needs (v − s)/dt > 1, and 0.1/0.1 is not, so
    s stays −0.1 (a computed loss of 0.8500000000000001 used to tip it to −0.2).
    """
    params = params_2024()
    mem = DynamicsMemory(params, (1,))
    new, turn = step_2024(params, mem, np.zeros(1), np.array([0.75]), np.array([180.0]), 0.1)
    assert new[0] == pytest.approx(-0.1, abs=1e-12)
    assert turn[0] == 0.0                               # mean speed −0.05 < 0.5: no turn
    assert mem.thrust[0] == pytest.approx(15.0)


# ---- the oracle against the original's traces ----------------------------------------------------

TRACES = Path(__file__).resolve().parents[1] / "data" / "pyquaticus_traces"


def _oracle_on_trace(name: str) -> Tuple[np.ndarray, "ScalarGame", object]:
    """The oracle fed a trace's recorded actions: per step the largest position gap (m) to the
    trace, the final oracle game, and the trace."""
    t = load_trace(str(TRACES / f"{name}.csv.gz"))
    game = ScalarGame()
    gaps = []
    for k in range(1, t.steps + 1):
        game.step([int(a) for a in t.action[k]])
        pos = np.array([b.pos for b in game.boats])
        gaps.append(max(np.abs(pos[:, 0] - t.state["x"][k]).max(), np.abs(pos[:, 1] - t.state["y"][k]).max()))
    return np.array(gaps), game, t


@pytest.mark.parametrize("name", ["atteasy_vs_defeasy", pytest.param("random_actions", marks=pytest.mark.slow),
                                  pytest.param("heasy_vs_atteasy_defeasy", marks=pytest.mark.slow),
                                  pytest.param("hhard_vs_heasy", marks=pytest.mark.slow)])
def test_scalar_oracle_reproduces_the_original_trace(name):
    """The oracle's reading of the rules, fed pyquaticus's recorded actions, stays on pyquaticus's
    positions for all 6000 steps and ends with its scores (captures, tags, grabs per team)."""
    gap, game, t = _oracle_on_trace(name)
    assert gap.max() < 1e-4, f"{name}: oracle leaves the trace at step {int(np.argmax(gap >= 1e-4)) + 1}"
    final = [game.captures[0], game.captures[1], game.tags[0], game.tags[1], game.grabs[0], game.grabs[1]]
    assert final == t.scores[-1].tolist()


def test_short_easy_match_follows_the_scalar_rules_step_by_step():
    """The default-run version of the long oracle matches below: the first 60 s of the easy
    attacker/defender match, with the oracle's own heuristics choosing every action."""
    specs = ["attacker:easy"] * 2 + ["defender:easy"] * 2
    short = CTFConfig(max_time=60.0, max_score=10)
    result = run_match(short, specs[:2], specs[2:], n_games=1, seed=0, trace_game=0)
    game, track = scalar_match(specs, steps=600)
    gap = np.abs(result.trace.arrays["pos"][:, 0] - track).max(axis=(1, 2))
    assert gap.max() < 1e-3, f"engine leaves the scalar rules at step {int(np.argmax(gap >= 1e-3))}"
    np.testing.assert_array_equal(result.tags[0], game.tags)
    np.testing.assert_array_equal(result.grabs[0], game.grabs)


@pytest.mark.parametrize("team_size, seed", [(2, 8), (3, 2), (3, 7), (3, 8)])   # seeds with tags and grabs
def test_crowded_random_games_follow_the_scalar_rules_from_both_sides(team_size, seed):
    """Issue 15: short games of random actions started crowded around the scrimmage line and near
    both flags, so that both teams tag, re-meet tagged agents, grab, drop and untag; 2v2 and 3v3.
    Every step's positions and the per-team tags, grabs and captures must be the oracle's."""
    rng = np.random.default_rng(seed)
    n, steps = team_size, 300
    cfg = CTFConfig(team_size=n, max_time=steps * 0.1, max_score=10)
    pos = np.column_stack([rng.uniform(62.0, 98.0, 2 * n), rng.uniform(25.0, 55.0, 2 * n)])
    pos[0], pos[n] = (30.0, 40.0), (130.0, 40.0)       # one raider by each flag
    heading = rng.uniform(-180.0, 180.0, 2 * n)
    actions = rng.integers(0, 17, (steps, 2 * n))
    game = CTFGame(cfg)
    game.reset(pos=[pos], heading=[heading])
    oracle = ScalarGame(n, (pos.tolist(), heading.tolist()))
    for t in range(steps):
        game.step(actions[t][None].astype(np.int64))
        oracle.step(actions[t].tolist())
        gap = np.abs(game.pos[0] - np.array([b.pos for b in oracle.boats])).max()
        assert gap < 1e-6, f"step {t + 1}: engine leaves the scalar rules by {gap:.3g} m"
        assert [list(game.tags[0]), list(game.grabs[0]), list(game.captures[0])] == \
            [oracle.tags, oracle.grabs, oracle.captures], f"step {t + 1}"
        assert list(game.tagged[0]) == [b.tagged for b in oracle.boats], f"step {t + 1}"
    assert sum(oracle.tags) >= 2 and sum(oracle.grabs) >= 1, "too quiet a game to check the rules"


# ---- the §6.4 matches --------------------------------------------------------------------------


def _engine_match(blue: List[str], red: List[str]):
    return run_match(MATCH, blue, red, n_games=1, seed=0, trace_game=0)


@pytest.mark.slow
@pytest.mark.parametrize("blue, red", [
    (["attacker:easy"] * 2, ["defender:easy"] * 2),
    (["heuristic:easy"] * 2, ["attacker:easy", "defender:easy"]),
])
def test_easy_matches_follow_the_scalar_rules_step_by_step(blue, red):
    result = _engine_match(blue, red)
    game, track = scalar_match(blue + red)
    engine_track = result.trace.arrays["pos"][:, 0]          # float32 in the trace: ~1e-5 m
    assert engine_track.shape == track.shape == (STEPS + 1, 4, 2)
    gap = np.abs(engine_track - track).max(axis=(1, 2))
    assert gap.max() < 1e-3, f"engine leaves the scalar rules at step {int(np.argmax(gap >= 1e-3))}"
    np.testing.assert_array_equal(result.captures[0], game.captures)
    np.testing.assert_array_equal(result.grabs[0], game.grabs)
    np.testing.assert_array_equal(result.tags[0], game.tags)
    assert result.grabs[0, 0] >= 1 and result.end_time[0] == pytest.approx(600.0)


@pytest.mark.slow
def test_easy_mirror_is_a_deadlock_with_no_grabs_or_tags():
    result = run_match(MATCH, ["heuristic:easy"] * 2, ["heuristic:easy"] * 2, n_games=2, seed=3)
    assert result.captures.sum() == result.grabs.sum() == result.tags.sum() == 0     # §6.4: 0:0
    np.testing.assert_allclose(result.end_time, 600.0)


# The original's render mode runs int(render_fps·tau) = 3 motion updates of 1/30 s per 0.1 s step,
# with PIDs built for dt = 1/30 (ctf.md §2.1); clock, cooldowns and events still tick once per step.
# In our configuration terms that is tau = 1/30 with sim_speedup = 3. It is a different stepping, not
# the one the §6.4 reference scores were measured with (those are headless).
RENDERED = CTFConfig(max_time=600.0, max_score=10, tau=1.0 / 30.0, sim_speedup=3)


def test_rendered_physics_is_three_thirtieth_second_updates_per_step():
    result = run_match(CTFConfig(max_time=5.0, max_score=10, tau=1.0 / 30.0, sim_speedup=3),
                       ["attacker:easy"] * 2, ["defender:easy"] * 2, n_games=1, seed=0)
    assert RENDERED.step_dt == pytest.approx(0.1) and RENDERED.max_steps == 6000
    assert result.end_time[0] == pytest.approx(5.0)


# §6.4 / README of the traces: headless pyquaticus 2024, blue:red captures, tags, grabs
HEADLESS_REFERENCE = [
    (["heuristic:easy"] * 2, ["heuristic:easy"] * 2, [0, 0], [0, 0], [0, 0]),
    (["heuristic:easy"] * 2, ["attacker:easy", "defender:easy"], [2, 1], [4, 3], [3, 1]),
    (["attacker:easy"] * 2, ["defender:easy"] * 2, [2, 0], [4, 3], [2, 0]),
]


@pytest.mark.slow
@pytest.mark.parametrize("blue, red, captures, tags, grabs", HEADLESS_REFERENCE)
def test_headless_engine_gives_the_reference_match_scores(blue, red, captures, tags, grabs):
    result = run_match(CTFConfig(max_time=600.0, max_score=100), blue, red, n_games=1, seed=0)
    assert result.end_time[0] == pytest.approx(600.0)
    assert [result.captures[0].tolist(), result.tags[0].tolist(), result.grabs[0].tolist()] == \
        [captures, tags, grabs]


@pytest.mark.slow
def test_hard_mirror_ends_without_captures():
    result = run_match(MATCH, ["heuristic:hard"] * 2, ["heuristic:hard"] * 2, n_games=2, seed=0)
    assert result.captures.sum() == 0                    # §6.4: 0:0
    # hard draws no random numbers: both games of the batch are the same game
    np.testing.assert_array_equal(result.tags[0], result.tags[1])


@pytest.mark.slow
def test_medium_mirror_is_a_low_scoring_tagging_game():
    """§6.4 measured one seed-0 game: 0:0 with 5:5 tags. Our random streams are not the original's,
    so per game: both sides tag, and captures stay rare (at most one per game)."""
    result = run_match(MATCH, ["heuristic:medium"] * 2, ["heuristic:medium"] * 2, n_games=2, seed=0)
    assert (result.tags > 0).all()
    assert (result.captures.sum(axis=1) <= 1).all()
