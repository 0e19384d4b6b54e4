"""Heuristic baselines (ctf.md §6): hand-computed scenarios per mode, vectorized == row-by-row, seeds."""
import copy
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from splash.ctf.config import CTFConfig
from splash.ctf.heuristics import BaseAttacker, BaseDefender, HeuristicCTFAgent
from splash.ctf.observation import obs_index
from splash.ctf.policy import SPECS, NoopPolicy, Policy, RandomPolicy, make_policy

CFG = CTFConfig()
FIXED = CTFConfig(fixed=True)
IX = obs_index(2)


def row(**entries):
    """A 2v2 raw observation row: far walls, far opponents, everything else 0 unless given."""
    base = {f"wall_{i}_distance": 40.0 for i in range(4)}
    base.update({"opponent_home_distance": 100.0, "own_home_distance": 60.0, "own_home_bearing": 180.0,
                 "opponent_0_distance": 150.0, "opponent_0_bearing": 10.0,
                 "opponent_1_distance": 150.0, "opponent_1_bearing": -10.0,
                 "teammate_0_distance": 30.0, "teammate_0_bearing": 90.0, "on_side": 1.0})
    base.update(entries)
    vec = np.zeros(CFG.obs_dim)
    for name, value in base.items():
        vec[IX[name]] = value
    return vec[None]


def act(cls, mode, obs, cfg=CFG, **kw):
    return int(cls(cfg, agent=0, n_games=1, mode=mode, **kw).act(obs)[0])


# ---- BaseAttacker -----------------------------------------------------------------------------

def test_attacker_easy_steers_bang_bang_at_half_speed():
    assert act(BaseAttacker, "easy", row(opponent_home_bearing=30.0)) == 10       # right
    assert act(BaseAttacker, "easy", row(opponent_home_bearing=-30.0)) == 14      # left
    assert act(BaseAttacker, "easy", row(opponent_home_bearing=0.9)) == 12        # within ±1°: straight
    assert act(BaseAttacker, "easy", row(opponent_home_bearing=-1.2)) == 14


def test_attacker_easy_goes_home_when_it_or_a_teammate_has_the_flag():
    assert act(BaseAttacker, "easy", row(has_flag=1, own_home_bearing=-120.0, opponent_home_bearing=50.0)) == 14
    mate = row(teammate_0_has_flag=1, own_home_bearing=45.0, opponent_home_bearing=-50.0)
    assert act(BaseAttacker, "easy", mate) == 10


def test_attacker_medium_sidesteps_a_close_opponent():
    # goal dead ahead, opponent at 5 m, 10° right: 2·(1, 0) − unit(10°) = (1.015, −0.174) -> −9.7° -> left
    close = row(opponent_home_bearing=0.0, opponent_0_distance=5.0, opponent_0_bearing=10.0)
    assert act(BaseAttacker, "medium", close) == 14
    # the same opponent beyond the 10 m threshold is ignored
    assert act(BaseAttacker, "medium", row(opponent_home_bearing=0.0, opponent_0_distance=10.5,
                                             opponent_0_bearing=10.0)) == 12


def test_attacker_hard_swerves_to_the_farther_side_wall_when_blocked():
    # opponent dead ahead at 20 m: goal (1, 0) + avoid (−1, 0) = 0 -> head for wall 0 or wall 2, full speed
    blocked = dict(opponent_home_bearing=0.0, opponent_0_distance=20.0, opponent_0_bearing=0.0)
    assert act(BaseAttacker, "hard", row(**blocked, wall_0_distance=50.0, wall_0_bearing=-90.0,
                                         wall_2_distance=30.0, wall_2_bearing=90.0)) == 6   # 50 > 1.25·30: wall 0
    assert act(BaseAttacker, "hard", row(**blocked, wall_0_distance=30.0, wall_0_bearing=-90.0,
                                         wall_2_distance=50.0, wall_2_bearing=90.0)) == 2   # else wall 2
    # with the flag it heads home at full speed: 1.25·unit(home) only
    assert act(BaseAttacker, "hard", row(has_flag=1, own_home_bearing=100.0)) == 2


def test_attacker_hard_wall_threat_bug():
    # a wall 9 m dead ahead: 2024 stores it as "distance" 81 (> 30, ignored) -> straight on at full speed;
    # fixed it is a threat at 9 m that cancels the goal -> swerve toward wall 2 (behind: bearing 180 -> right)
    obs = row(opponent_home_bearing=0.0, wall_0_distance=9.0, wall_0_bearing=0.0,
              wall_2_distance=71.0, wall_2_bearing=180.0)
    assert act(BaseAttacker, "hard", obs) == 4
    assert act(BaseAttacker, "hard", obs, cfg=FIXED) == 2


# ---- BaseDefender -----------------------------------------------------------------------------

def test_defender_easy_holds_a_ring_around_its_flag():
    assert act(BaseDefender, "easy", row(own_home_distance=30.0, own_home_bearing=40.0)) == 10    # go to flag
    # within flag_keepout 10 + catch_radius 10 + 1 = 21 m: head away (−unit(40°) is at −140°)
    assert act(BaseDefender, "easy", row(own_home_distance=21.0, own_home_bearing=40.0)) == 14
    assert act(BaseDefender, "easy", row(own_home_distance=15.0, own_home_bearing=40.0),
               flag_keepout=2.0) == 10


def test_defender_medium_chases_the_carrier_easy_does_not():
    carrier = row(own_home_distance=30.0, own_home_bearing=40.0,
                  opponent_0_has_flag=1, opponent_0_distance=15.0, opponent_0_bearing=-60.0)
    assert act(BaseDefender, "easy", carrier) == 10      # "my flag" = carrier at 15 m < 21: away (120°)
    assert act(BaseDefender, "medium", carrier) == 14    # chase the carrier at −60°


def test_defender_hard_meets_an_opponent_inside_the_perimeter():
    obs = row(own_home_distance=10.0, own_home_bearing=0.0,
              opponent_0_distance=30.0, opponent_0_bearing=-20.0)   # 20.9 m from my flag < 50
    assert act(BaseDefender, "hard", obs) == 6
    # a tagged nearer opponent is skipped for the untagged one
    obs = row(own_home_distance=10.0, own_home_bearing=0.0, opponent_0_is_tagged=1,
              opponent_0_distance=15.0, opponent_0_bearing=30.0,
              opponent_1_distance=20.0, opponent_1_bearing=-30.0)
    assert act(BaseDefender, "hard", obs) == 6


def test_defender_hard_far_side_perimeter_bug():
    # my flag F at (−80, 0) (bearing 180), enemy E at (0, 20) (bearing 90, 20 m): E is 82.5 m from F.
    # Closest point to me on F->E is D = (−4.71, 18.82), 77.6 m from F (> 50 m perimeter).
    # 2024: F + 50·unit(F − D) = (−128.5, −12.1) -> −174.6° -> left; fixed: F + 50·unit(D − F) -> 158.9° -> right
    obs = row(own_home_distance=80.0, own_home_bearing=180.0,
              opponent_0_distance=20.0, opponent_0_bearing=90.0)
    assert act(BaseDefender, "hard", obs) == 6
    assert act(BaseDefender, "hard", obs, cfg=FIXED) == 2


def test_defender_hard_undefined_guide_point_is_a_noop():
    # both opponents tagged: target the nearest (tagged) one; the defend point is the flag itself, so the
    # perimeter direction is 0/0 and the original's NaN heading leaves its default no-op (16)
    obs = row(own_home_distance=10.0, own_home_bearing=0.0, opponent_0_is_tagged=1, opponent_1_is_tagged=1,
              opponent_0_distance=15.0, opponent_0_bearing=30.0, opponent_1_distance=40.0)
    assert act(BaseDefender, "hard", obs) == 16


def test_defender_hard_wall_threat_bug():
    # chasing a carrier at 2°; wall 5 m away at +5°: 2024 reads it as distance 25 (> 10, ignored) -> right;
    # fixed: unit(2°) − unit(5°) = (0.003, −0.052) -> left
    obs = row(opponent_1_has_flag=1, opponent_1_distance=30.0, opponent_1_bearing=2.0,
              wall_1_distance=5.0, wall_1_bearing=5.0)
    assert act(BaseDefender, "hard", obs) == 2
    assert act(BaseDefender, "hard", obs, cfg=FIXED) == 6


# ---- Heuristic_CTF_Agent ----------------------------------------------------------------------

def crowd(distance=30.0, **extra):
    """Opponents at ±5° and ``distance``; my flag 30 m dead ahead; their flag to the right."""
    entries = dict(own_home_distance=30.0, own_home_bearing=0.0, opponent_home_bearing=90.0,
                   opponent_0_distance=distance, opponent_0_bearing=5.0,
                   opponent_1_distance=distance, opponent_1_bearing=-5.0)
    return row(**{**entries, **extra})


@pytest.mark.parametrize("mode, defend, untroubled", [("easy", 12, 10), ("medium", 12, 4), ("hard", 2, 2)])
def test_combined_defends_when_opponents_crowd_my_flag(mode, defend, untroubled):
    # opponents' centre of mass 0.1 m from my flag: defend. Easy/medium: go to the flag 30 m ahead;
    # hard: the nearest opponent is inside the perimeter, go at it (+5°)
    assert act(HeuristicCTFAgent, mode, crowd()) == defend
    # both tagged: not a threat. Easy and hard attack (their flag at +90°); medium is in the
    # middle ground (centre neither close nor far) on its own side: the random-defence bug's 4
    tagged = crowd(opponent_0_is_tagged=1, opponent_1_is_tagged=1)
    assert act(HeuristicCTFAgent, mode, tagged) == untroubled


@pytest.mark.parametrize("mode", ["medium", "hard"])
def test_combined_priorities(mode):
    full = mode == "hard"
    # I hold the flag: attacker (home at −50°)
    assert act(HeuristicCTFAgent, mode, crowd(has_flag=1, own_home_bearing=-50.0)) == (6 if full else 14)
    # they hold my flag: defender chases the carrier even when their centre is far
    carrier = crowd(distance=150.0, opponent_0_has_flag=1, opponent_0_bearing=-70.0)
    assert act(HeuristicCTFAgent, mode, carrier) == (6 if full else 14)
    # centre far (> 50 m) from my flag: attack
    assert act(HeuristicCTFAgent, mode, crowd(distance=150.0)) == (2 if full else 10)


def test_combined_easy_attacks_unless_threatened():
    assert act(HeuristicCTFAgent, "easy", crowd(distance=65.0)) == 10   # centre 35 m from flag: attack
    # easy ignores "they hold my flag" unless they are close
    assert act(HeuristicCTFAgent, "easy", crowd(distance=150.0, opponent_0_has_flag=1)) == 10


def test_combined_middle_ground_hard_attacks_medium_random_defence():
    middle = crowd(distance=70.0)               # centre 40 m from my flag: neither close nor far
    assert act(HeuristicCTFAgent, "hard", middle) == 2
    # medium on its own side: the original's undefined direction falls back to full speed ahead [BUG]
    assert all(act(HeuristicCTFAgent, "medium", middle, seed=s) == 4 for s in range(10))
    # fixed: a half-speed action, never 4
    fixed = {act(HeuristicCTFAgent, "medium", middle, cfg=FIXED, seed=s) for s in range(20)}
    assert fixed <= {10, 12, 14} and len(fixed) > 1


def test_random_defence_span_is_remembered_per_game_until_reset():
    agent = HeuristicCTFAgent(CFG, agent=0, n_games=3, mode="medium")
    first = np.repeat(crowd(), 3, 0)
    first[:, IX["opponent_home_bearing"]] = 0.0   # their flag 100 m ahead, mine 30 m ahead
    agent.act(first)
    np.testing.assert_allclose(agent.scrimmage, 100.0 + 30.0 / 2)   # [BUG]: opp_x + my_x / 2
    moved = first.copy()
    moved[:, IX["opponent_home_distance"]] = 60.0
    agent.act(moved)
    np.testing.assert_allclose(agent.scrimmage, 115.0)
    agent.reset(np.array([False, True, False]))
    agent.act(moved)
    np.testing.assert_allclose(agent.scrimmage, [115.0, 75.0, 115.0])
    agent.reset()
    assert np.isnan(agent.scrimmage).all()


# ---- row-by-row reference ---------------------------------------------------------------------
# A scalar transcription of ctf.md §6 on a name -> value dict, one agent in one game.

def _rect(d, b):
    return (d * math.cos(math.radians(b)), d * math.sin(math.radians(b)))


def _bang(vec, speeds, nan_action):
    b = math.degrees(math.atan2(vec[1], vec[0]))
    if math.isnan(b):
        return nan_action
    return speeds[0] if -1 <= b <= 1 else (speeds[1] if b < -1 else speeds[2])


def _avoid(threats, thr):
    sx = sy = 0.0
    hit = False
    for d, b in threats:
        if d < thr:
            hit = True
            c = thr / d if d else math.inf
            ux, uy = _rect(1.0, b)
            sx, sy = sx + c * ux, sy + c * uy
    if not hit:
        return (0.0, 0.0)
    n = math.sqrt(sx * sx + sy * sy)
    return (-sx / n, -sy / n) if n else (math.nan, math.nan)


def _state(o):
    s = {"my_flag": (o["own_home_distance"], o["own_home_bearing"]),
         "opp_flag": (o["opponent_home_distance"], o["opponent_home_bearing"]),
         "opps": [(o[f"opponent_{k}_distance"], o[f"opponent_{k}_bearing"]) for k in range(2)],
         "opp_tag": [bool(o[f"opponent_{k}_is_tagged"]) for k in range(2)],
         "opp_has": False, "mate_has": bool(o["teammate_0_has_flag"])}
    for k in range(2):
        if o[f"opponent_{k}_has_flag"]:
            s["opp_has"], s["my_flag"] = True, s["opps"][k]
    if s["mate_has"]:
        s["opp_flag"] = (o["teammate_0_distance"], o["teammate_0_bearing"])
    if o["has_flag"]:
        s["opp_flag"] = (0.0, 0.0)
    return s


def _walls(o, near, fixed):
    out = []
    for pair in ((0, 2), (1, 3)):
        for w in pair:
            d, b = o[f"wall_{w}_distance"], o[f"wall_{w}_bearing"]
            if d < near and -90 < b < 90:
                out.append((d, b) if fixed else tuple(d * c for c in _rect(d, b)))
                break
    return out


def ref_attacker(o, mode, fixed):
    s = _state(o)
    homing = o["has_flag"] or s["mate_has"]
    goal_b = o["own_home_bearing"] if homing else s["opp_flag"][1]
    g = _rect(1.0, goal_b)
    if mode == "easy":
        return _bang(g, (12, 14, 10), 12)
    if mode == "medium":
        a = _avoid(s["opps"], 10.0)
        return _bang((2 * g[0] + a[0], 2 * g[1] + a[1]), (12, 14, 10), 12)
    a = _avoid(s["opps"] + _walls(o, 10.0, fixed), 30.0)
    if homing:
        vec = (1.25 * g[0] + a[0], 1.25 * g[1] + a[1])
    else:
        tot = (g[0] + a[0], g[1] + a[1])
        if (tot == (0.0, 0.0)) or all(abs(abs(gi) - abs(ai)) <= 0.1 for gi, ai in zip(g, a)):
            top, bottom = o["wall_0_distance"], o["wall_2_distance"]
            vec = _rect(top, o["wall_0_bearing"]) if top > 1.25 * bottom else _rect(bottom, o["wall_2_bearing"])
        else:
            vec = (1.25 * g[0] + a[0], 1.25 * g[1] + a[1])
    return _bang(vec, (4, 6, 2), 4)


def ref_defender(o, mode, fixed, keepout=10.0, catch=10.0):
    s = _state(o)
    fd, fb = s["my_flag"]
    to_flag = _rect(1.0, fb)
    if mode in ("easy", "medium"):
        vec = to_flag if fd > keepout + catch + 1 else (-to_flag[0], -to_flag[1])
        if mode == "medium" and s["opp_has"]:
            vec = to_flag
        return _bang(vec, (12, 14, 10), 12)
    cands = [k for k in range(2) if not s["opp_tag"][k]]
    pool = cands or [0, 1]
    k = min(pool, key=lambda j: s["opps"][j][0])
    E, tagged = _rect(*s["opps"][k]), s["opp_tag"][k]
    F = _rect(fd, fb)
    if s["opp_has"]:
        vec = to_flag
    else:
        seg = (E[0] - F[0], E[1] - F[1])
        L = math.hypot(*seg)
        proj = (-F[0] * seg[0] - F[1] * seg[1]) / L
        D = F if proj <= 0 else (E if proj >= L else (F[0] + seg[0] / L * proj, F[1] + seg[1] / L * proj))
        dd = math.hypot(D[0] - F[0], D[1] - F[1])
        if L > 50 or tagged:
            if dd > 50 or tagged:
                sign = 1.0 if fixed else -1.0
                u = ((D[0] - F[0]) / dd, (D[1] - F[1]) / dd) if dd else (math.nan, math.nan)
                vec = (F[0] + sign * u[0] * 50, F[1] + sign * u[1] * 50)
            else:
                vec = D
        else:
            vec = E
    a = _avoid(_walls(o, 7.0, fixed), 10.0)
    return _bang((vec[0] + a[0], vec[1] + a[1]), (4, 6, 2), 16)


def ref_combined(o, mode, fixed, u, memory):
    s = _state(o)
    F, OF = _rect(*s["my_flag"]), _rect(*s["opp_flag"])
    if memory.get("scrimmage") is None:
        memory["scrimmage"] = OF[0] + F[0] / 2
    pts = [_rect(*p) for p in s["opps"]]
    com = (sum(p[0] for p in pts) / 2, sum(p[1] for p in pts) / 2)
    gap = math.hypot(com[0] - F[0], com[1] - F[1])
    close, far = gap < 30 and not all(s["opp_tag"]), gap > 50
    if mode == "easy":
        return ref_defender(o, mode, fixed) if close else ref_attacker(o, mode, fixed)
    if o["has_flag"]:
        return ref_attacker(o, mode, fixed)
    if s["opp_has"] or close:
        return ref_defender(o, mode, fixed)
    if far or mode == "hard":
        return ref_attacker(o, mode, fixed)
    span = memory["scrimmage"]
    if fixed:
        span = (_rect(o["opponent_home_distance"], o["opponent_home_bearing"])[0]
                + _rect(o["own_home_distance"], o["own_home_bearing"])[0]) / 2
    if u[0] < 0.25:
        goal = (u[1] * span, 0.0)
    else:
        near = min(s["opps"], key=lambda p: p[0])
        if u[1] < 0.5:
            goal = _rect(1.0, near[1])
        elif s["my_flag"][0] > 12.0:
            goal = _rect(1.0, s["my_flag"][1])
        else:
            goal = (u[2] * (span - 20.0), 0.0)
    if o["on_side"]:
        if not fixed:
            return 4
        return _bang(goal, (12, 14, 10), 16)
    a = _avoid(s["opps"], 15.0)
    return _bang((goal[0] + a[0], goal[1] + a[1]), (12, 14, 10), 16)


def random_obs(rng, n):
    """Raw 2v2 rows spread over the situations the heuristics branch on."""
    low, high = np.zeros(CFG.obs_dim), np.zeros(CFG.obs_dim)
    for name, i in IX.items():
        if "bearing" in name or "relative_heading" in name:
            low[i], high[i] = -180, 180
        elif "wall" in name:
            low[i], high[i] = 0.5, 25      # walls often near
        elif "distance" in name:
            low[i], high[i] = 0.5, 120
        elif "cooldown" in name:
            high[i] = 30
        elif "score" in name:
            high[i] = 3
    obs = rng.uniform(low, high, (n, CFG.obs_dim))
    for name in ("has_flag", "on_side", "is_tagged"):
        for i in (v for k, v in IX.items() if k.endswith(name)):
            obs[:, i] = rng.random(n) < (0.5 if name == "on_side" else 0.25)
    return obs


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), spec=st.sampled_from([s for s in SPECS if ":" in s]),
       fixed=st.booleans())
def test_vectorized_equals_row_by_row(seed, spec, fixed):
    cfg = FIXED if fixed else CFG
    rng = np.random.default_rng(seed)
    n = 64
    policy = make_policy(spec, cfg, agent=1, n_games=n, seed=seed)
    kind, mode = spec.split(":")
    memories = [{} for _ in range(n)]
    names = list(IX)
    for _ in range(2):                      # two calls: the remembered span must persist
        obs = random_obs(rng, n)
        uniforms = copy.deepcopy(policy.rng).random((n, 3))
        got = policy.act(obs)
        for g in range(n):
            o = dict(zip(names, obs[g].tolist()))
            if kind == "attacker":
                want = ref_attacker(o, mode, fixed)
            elif kind == "defender":
                want = ref_defender(o, mode, fixed)
            else:
                want = ref_combined(o, mode, fixed, uniforms[g], memories[g])
            assert got[g] == want, (spec, fixed, g, o)


# ---- determinism, factory ---------------------------------------------------------------------

@pytest.mark.parametrize("spec", SPECS)
def test_policies_are_reproducible_from_their_seed(spec):
    rng = np.random.default_rng(3)
    obs = [random_obs(rng, 32) for _ in range(5)]
    runs = []
    for _ in range(2):
        p = make_policy(spec, CFG, agent=2, n_games=32, seed=7)
        assert isinstance(p, Policy)
        runs.append(np.stack([p.act(o) for o in obs]))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert runs[0].shape == (5, 32) and runs[0].min() >= 0 and runs[0].max() <= 16


def test_factory_kinds_and_errors():
    assert isinstance(make_policy("noop", CFG, 0, 4, 0), NoopPolicy)
    assert make_policy("noop", CFG, 0, 4, 0).act(np.zeros((4, 41))).tolist() == [16] * 4
    assert isinstance(make_policy("random", CFG, 0, 4, 0), RandomPolicy)
    p = make_policy("defender:hard", CFG, 3, 4, 0)
    assert isinstance(p, BaseDefender) and p.mode == "hard" and p.flag_keepout == 10.0
    assert make_policy("heuristic:easy", CFG, 0, 4, 0).defensiveness == 20.0
    a, b = (make_policy("random", CFG, agent, 1000, 5).act(np.zeros((1000, 41))) for agent in (0, 1))
    assert (a != b).any()                      # agents sharing a seed still get their own streams
    with pytest.raises(ValueError, match="unknown policy spec 'heuristic:expert'"):
        make_policy("heuristic:expert", CFG, 0, 4, 0)
    with pytest.raises(ValueError, match="policy spec None is not a string"):
        make_policy(None, CFG, 0, 4, 0)
    with pytest.raises(ValueError, match="agent 4 outside 0..3"):
        make_policy("defender:easy", CFG, 4, 4, 0)
    with pytest.raises(ValueError, match="expected \\(4, 41\\)"):
        make_policy("attacker:easy", CFG, 0, 4, 0).act(np.zeros((4, 40)))


@pytest.mark.parametrize("team_size", [1, 3])
def test_other_team_sizes(team_size):
    cfg = CTFConfig(team_size=team_size)
    ix = obs_index(team_size)
    rng = np.random.default_rng(team_size)
    obs = rng.uniform(0.5, 100, (16, cfg.obs_dim))
    for spec in SPECS:
        acts = make_policy(spec, cfg, agent=0, n_games=16, seed=0).act(obs)
        assert acts.shape == (16,) and ((acts >= 0) & (acts <= 16)).all()
    # the last opponent carries my flag: the medium defender chases it (at −60°: left)
    carrier = np.zeros((1, cfg.obs_dim))
    for k in range(team_size):
        carrier[0, ix[f"opponent_{k}_distance"]], carrier[0, ix[f"opponent_{k}_bearing"]] = 50.0, 60.0
    last = f"opponent_{team_size - 1}"
    carrier[0, [ix[f"{last}_has_flag"], ix[f"{last}_bearing"], ix["own_home_distance"]]] = [1.0, -60.0, 5.0]
    assert BaseDefender(cfg, 0, 1, mode="medium").act(carrier)[0] == 14
