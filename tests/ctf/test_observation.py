"""The 2024-IRL observation: §4.3 order and worked example, hand-computed red cases, bounds, inverse."""
import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from splash.ctf.config import CTFConfig
from splash.ctf.observation import (compute_obs, denormalize, normalize, obs_bounds, obs_dict, obs_index,
                                    obs_names, other_agents, other_blocks)

H3 = 80.0 / 3.0  # y of agent 0 / 2 at reset for 2v2: H/(n+1)


def reset_state(n_games=1, team_size=2):
    """The 2024-IRL reset (ctf.md §1.13) as a plain state object."""
    n = 2 * team_size
    ys = [80.0 / (team_size + 1) * (a % team_size + 1) for a in range(n)]
    xs = [120.0 if a < team_size else 40.0 for a in range(n)]
    one = lambda v: np.tile(np.asarray(v, dtype=float), (n_games, 1))  # noqa: E731
    return SimpleNamespace(
        pos=np.tile(np.stack([xs, ys], -1), (n_games, 1, 1)).astype(float),
        heading=one([-90.0 if a < team_size else 90.0 for a in range(n)]),
        has_flag=np.zeros((n_games, n), bool), on_side=np.ones((n_games, n), bool),
        tagged=np.zeros((n_games, n), bool), cooldown=one([30.0] * n),
        captures=np.zeros((n_games, 2), int))


def named(cfg, row):
    return obs_dict(row, cfg.team_size)


def test_layout_2v2_matches_section_4_3():
    names = obs_names(2)
    assert len(names) == 41
    assert names[:4] == ["opponent_home_bearing", "opponent_home_distance", "own_home_bearing", "own_home_distance"]
    assert names[4:12:2] == [f"wall_{i}_bearing" for i in range(4)]
    assert names[12:20] == ["scrimmage_line_bearing", "scrimmage_line_distance", "has_flag", "on_side",
                            "tagging_cooldown", "is_tagged", "team_score", "opponent_score"]
    assert names[20] == "teammate_0_bearing" and names[26] == "teammate_0_is_tagged"
    assert names[27] == "opponent_0_bearing" and names[34] == "opponent_1_bearing" and names[40] == "opponent_1_is_tagged"
    assert names[20:27] == ["teammate_0_" + f for f in ("bearing", "distance", "relative_heading", "has_flag",
                                                           "on_side", "tagging_cooldown", "is_tagged")]


@pytest.mark.parametrize("team_size", [1, 2, 3, 5])
def test_general_size_formula(team_size):
    cfg = CTFConfig(team_size=team_size)
    assert len(obs_names(team_size)) == 20 + 7 * (2 * team_size - 1) == cfg.obs_dim
    assert len(set(obs_names(team_size))) == cfg.obs_dim
    low, high = obs_bounds(cfg)
    assert low.shape == high.shape == (cfg.obs_dim,)
    obs = compute_obs(cfg, reset_state(3, team_size))
    assert obs.shape == (3, 2 * team_size, cfg.obs_dim)


def test_worked_example_blue_agent_0():
    cfg = CTFConfig()
    o = named(cfg, compute_obs(cfg, reset_state())[0, 0])
    expect = {
        "opponent_home_bearing": 7.595, "opponent_home_distance": 100.885,
        "own_home_bearing": 146.31, "own_home_distance": 24.037,
        "wall_0_bearing": 90.0, "wall_0_distance": 53.333, "wall_1_bearing": -180.0, "wall_1_distance": 40.0,
        "wall_2_bearing": -90.0, "wall_2_distance": 26.667, "wall_3_bearing": 0.0, "wall_3_distance": 120.0,
        "scrimmage_line_bearing": 0.0, "scrimmage_line_distance": 40.0,
        "has_flag": 0, "on_side": 1, "tagging_cooldown": 30.0, "is_tagged": 0, "team_score": 0, "opponent_score": 0,
        "teammate_0_bearing": 90.0, "teammate_0_distance": 26.667, "teammate_0_relative_heading": 90.0,
        "opponent_0_bearing": 0.0, "opponent_0_distance": 80.0, "opponent_0_relative_heading": 0.0,
        "opponent_0_on_side": 1, "opponent_0_tagging_cooldown": 30.0,
    }
    for name, value in expect.items():
        assert o[name] == pytest.approx(value, abs=1e-3), name


def test_red_agents_at_reset_by_hand():
    cfg = CTFConfig()
    obs = compute_obs(cfg, reset_state())
    r2 = named(cfg, obs[0, 2])  # red at (40, 26.67) heading 90; walls: 0 bottom, 1 left, 2 top, 3 right
    expect2 = {
        "opponent_home_bearing": -7.595, "opponent_home_distance": 100.885,
        "own_home_bearing": -146.31, "own_home_distance": 24.037,
        "wall_0_bearing": 90.0, "wall_0_distance": 26.667, "wall_1_bearing": -180.0, "wall_1_distance": 40.0,
        "wall_2_bearing": -90.0, "wall_2_distance": 53.333, "wall_3_bearing": 0.0, "wall_3_distance": 120.0,
        "scrimmage_line_bearing": 0.0, "scrimmage_line_distance": 40.0,
        # teammate = agent 3 at (40, 53.33) heading 90: due north of me; from it I am due south (180)
        "teammate_0_bearing": -90.0, "teammate_0_distance": 26.667, "teammate_0_relative_heading": -90.0,
        # opponent_0 = agent 0 at (120, 26.67) heading -90: dead ahead, pointing at me
        "opponent_0_bearing": 0.0, "opponent_0_distance": 80.0, "opponent_0_relative_heading": 0.0,
        # opponent_1 = agent 1 at (120, 53.33): vector (80, 26.67) -> compass 71.565
        "opponent_1_bearing": -18.435, "opponent_1_distance": 84.327, "opponent_1_relative_heading": 18.435,
    }
    for name, value in expect2.items():
        assert r2[name] == pytest.approx(value, abs=1e-3), name
    # the red agents' teammate / opponent slots follow ids: 3 -> [2, 0, 1]
    assert other_agents(2).tolist() == [[1, 2, 3], [0, 2, 3], [3, 0, 1], [2, 0, 1]]


def test_red_carrier_mid_game_by_hand():
    cfg = CTFConfig()
    s = reset_state()
    s.pos[0, 3] = [100.0, 70.0]       # red agent 3 deep in blue's half, heading south
    s.heading[0, 3] = 180.0
    s.has_flag[0, 3], s.on_side[0, 3], s.tagged[0, 3], s.cooldown[0, 3] = True, False, True, 12.5
    s.captures[0] = [3, 5]             # blue 3, red 5
    s.has_flag[0, 0], s.cooldown[0, 0] = True, 7.0
    o = named(cfg, compute_obs(cfg, s)[0, 3])
    expect = {
        # own home (20, 40): vector (-80, -30) -> compass -110.556; minus heading 180 -> 69.444
        "own_home_bearing": 69.444, "own_home_distance": 85.440,
        # opponent home (140, 40): vector (40, -30) -> compass 126.870 -> -53.130
        "opponent_home_bearing": -53.130, "opponent_home_distance": 50.0,
        "wall_0_bearing": 0.0, "wall_0_distance": 70.0,      # bottom
        "wall_1_bearing": 90.0, "wall_1_distance": 100.0,    # left
        "wall_2_bearing": -180.0, "wall_2_distance": 10.0,   # top, straight behind
        "wall_3_bearing": -90.0, "wall_3_distance": 60.0,    # right
        "scrimmage_line_bearing": 90.0, "scrimmage_line_distance": 20.0,
        "has_flag": 1, "on_side": 0, "tagging_cooldown": 12.5, "is_tagged": 1,
        "team_score": 5, "opponent_score": 3,
        # opponent_0 = blue agent 0 at (120, 26.67) heading -90: vector (20, -43.33) -> compass 155.225
        "opponent_0_bearing": -24.775, "opponent_0_distance": 47.726,
        # from agent 0 to me (-20, 43.33) -> compass -24.775; its heading -90 minus that -> -65.225
        "opponent_0_relative_heading": -65.225,
        "opponent_0_has_flag": 1, "opponent_0_tagging_cooldown": 7.0,
    }
    for name, value in expect.items():
        assert o[name] == pytest.approx(value, abs=1e-3), name


def test_relative_heading_sign_convention():
    """Its heading minus its bearing to me: 0 = it points at me, −180 = straight away (never +180)."""
    cfg = CTFConfig(team_size=1)
    pos = np.array([[[50.0, 40.0], [50.0, 60.0]]])  # agent 1 due north of agent 0

    def rel(h1):
        s = SimpleNamespace(pos=pos, heading=np.array([[0.0, h1]]), has_flag=np.zeros((1, 2), bool),
                            on_side=np.ones((1, 2), bool), tagged=np.zeros((1, 2), bool),
                            cooldown=np.zeros((1, 2)), captures=np.zeros((1, 2), int))
        return named(cfg, compute_obs(cfg, s)[0, 0])["opponent_0_relative_heading"]

    assert rel(180.0) == pytest.approx(0.0)     # pointing straight at me
    assert rel(-90.0) == pytest.approx(90.0)    # heading west: its heading −90 minus bearing-to-me 180
    assert rel(90.0) == pytest.approx(-90.0)
    assert rel(0.0) == pytest.approx(-180.0)    # pointing away wraps to −180, never +180


def test_games_are_independent_and_match_single_game():
    cfg = CTFConfig()
    rng = np.random.default_rng(1)
    s = reset_state(5)
    s.pos = rng.uniform([0, 0], [160, 80], (5, 4, 2))
    s.heading = rng.uniform(-180, 180, (5, 4))
    s.has_flag = rng.random((5, 4)) < 0.3
    s.cooldown = rng.uniform(0, 30, (5, 4))
    s.captures = rng.integers(0, 10, (5, 2))
    batch = compute_obs(cfg, s)
    for g in range(5):
        one = SimpleNamespace(**{k: np.asarray(v)[g:g + 1] for k, v in vars(s).items()})
        np.testing.assert_array_equal(compute_obs(cfg, one)[0], batch[g])


def test_3v3_other_agent_slots_are_teammates_then_opponents_in_id_order():
    cfg = CTFConfig(team_size=3)
    s = reset_state(1, 3)
    s.pos[0] = [[120, 10], [120, 20], [120, 40], [40, 11], [40, 22], [40, 33]]
    obs = compute_obs(cfg, s)[0]
    blocks = other_blocks(obs, 3)                       # (6 agents, 5 others, 7)
    dist = blocks[..., 1]
    me = s.pos[0]
    for a, others in enumerate(other_agents(3)):
        np.testing.assert_allclose(dist[a], np.hypot(*(me[others] - me[a]).T))
    assert other_agents(3)[4].tolist() == [3, 5, 0, 1, 2]
    assert obs_index(3)["opponent_2_is_tagged"] == 54


def test_bounds_section_4_1():
    cfg = CTFConfig(max_score=10, tag_cooldown=30.0)
    low, high = obs_bounds(cfg)
    ix = obs_index(2)
    assert high[ix["opponent_home_distance"]] == pytest.approx(math.hypot(160, 80) + 10) == pytest.approx(188.885, abs=1e-3)
    assert (low[ix["wall_2_bearing"]], high[ix["wall_2_bearing"]]) == (-180, 180)
    assert (low[ix["scrimmage_line_distance"]], high[ix["scrimmage_line_distance"]]) == (0, 80)
    assert (low[ix["tagging_cooldown"]], high[ix["tagging_cooldown"]]) == (0, 30)
    assert high[ix["opponent_1_tagging_cooldown"]] == 30
    assert (low[ix["team_score"]], high[ix["opponent_score"]]) == (0, 10)
    assert (low[ix["teammate_0_has_flag"]], high[ix["teammate_0_has_flag"]]) == (0, 1)
    assert (low[ix["opponent_0_relative_heading"]], high[ix["opponent_0_relative_heading"]]) == (-180, 180)
    heron = obs_bounds(CTFConfig(profile="heron", tag_cooldown=60.0, max_score=20))[1]
    assert heron[ix["tagging_cooldown"]] == 60 and heron[ix["team_score"]] == 20


def test_normalize_maps_bounds_to_unit_and_does_not_clip():
    cfg = CTFConfig()
    low, high = obs_bounds(cfg)
    np.testing.assert_allclose(normalize(cfg, low), -1.0)
    np.testing.assert_allclose(normalize(cfg, high), 1.0)
    ix = obs_index(2)
    beyond = high.copy()
    beyond[ix["scrimmage_line_distance"]] = 120.0        # 1.5 × the bound
    assert normalize(cfg, beyond)[ix["scrimmage_line_distance"]] == pytest.approx(2.0)
    booleans = normalize(cfg, compute_obs(cfg, reset_state()))[0, 0]
    assert booleans[ix["on_side"]] == 1.0 and booleans[ix["has_flag"]] == -1.0


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, (3, 2, 41), elements=st.floats(-1e4, 1e4, allow_nan=False)))
def test_normalize_denormalize_round_trip(raw):
    cfg = CTFConfig()
    np.testing.assert_allclose(denormalize(cfg, normalize(cfg, raw)), raw, rtol=1e-12, atol=1e-9)
    norm = raw / 1e4
    np.testing.assert_allclose(normalize(cfg, denormalize(cfg, norm)), norm, rtol=1e-12, atol=1e-12)


def test_bad_shapes_name_the_problem():
    cfg = CTFConfig()
    with pytest.raises(ValueError, match="obs_dim = 41"):
        normalize(cfg, np.zeros((2, 40)))
    with pytest.raises(ValueError, match="expected \\(41,\\)"):
        obs_dict(np.zeros(40), 2)
    s = reset_state(1, 3)
    with pytest.raises(ValueError, match="team size 2"):
        compute_obs(cfg, s)


def test_engine_observe_at_reset_is_the_worked_example():
    from splash.ctf.game import CTFGame

    cfg = CTFConfig()
    game = CTFGame(cfg, n_games=3, seed=0)
    game.reset()
    raw = game.observe(normalized=False)
    np.testing.assert_allclose(raw, compute_obs(cfg, reset_state(3)), atol=1e-9)
    o = named(cfg, raw[2, 0])
    assert (o["opponent_home_bearing"], o["own_home_distance"]) == (pytest.approx(7.595, abs=1e-3),
                                                                    pytest.approx(24.037, abs=1e-3))
    assert (o["wall_1_bearing"], o["opponent_0_distance"]) == (-180.0, pytest.approx(80.0))
    np.testing.assert_allclose(game.observe(), normalize(cfg, raw))


def _reference_row(cfg, s, g, a):
    """ctf.md §4.2 for one agent, straight from the definitions with math.atan2 (closest points by clamping)."""
    w, h = cfg.world_size
    team = a // cfg.team_size
    px, py = s.pos[g, a]

    def polar(tx, ty):
        return (math.degrees(math.atan2(tx - px, ty - py)) - s.heading[g, a], math.hypot(tx - px, ty - py))

    cx, cy = min(max(px, 0.0), w), min(max(py, 0.0), h)
    walls = {"top": (cx, h), "right": (w, cy), "bottom": (cx, 0.0), "left": (0.0, cy)}
    order = ["top", "right", "bottom", "left"] if team == 0 else ["bottom", "left", "top", "right"]
    homes = {0: (140.0, 40.0), 1: (20.0, 40.0)}
    row = [*polar(*homes[1 - team]), *polar(*homes[team])]
    for name in order:
        row += polar(*walls[name])
    row += polar(80.0, cy)
    row += [s.has_flag[g, a], s.on_side[g, a], s.cooldown[g, a], s.tagged[g, a],
            s.captures[g, team], s.captures[g, 1 - team]]
    for b in other_agents(cfg.team_size)[a]:
        bx, by = s.pos[g, b]
        back = math.degrees(math.atan2(px - bx, py - by))
        row += [*polar(bx, by), s.heading[g, b] - back, s.has_flag[g, b], s.on_side[g, b],
                s.cooldown[g, b], s.tagged[g, b]]
    return np.array(row, dtype=float)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2 ** 32 - 1))
def test_matches_the_definitions_everywhere_including_on_and_past_the_edges(seed):
    cfg = CTFConfig()
    rng = np.random.default_rng(seed)
    s = reset_state(6)
    s.pos = rng.uniform([-4, -4], [164, 84], (6, 4, 2))
    s.pos[0, 0], s.pos[1, 1], s.pos[2, 2] = [80.0, 30.0], [160.0, 80.0], [0.0, 12.0]   # line, corner, wall
    s.pos[3, 3] = [-3.0, 85.0]                                                           # past a corner
    s.heading = rng.uniform(-180, 180, (6, 4))
    s.has_flag, s.tagged = rng.random((6, 4)) < 0.5, rng.random((6, 4)) < 0.5
    s.cooldown, s.captures = rng.uniform(0, 30, (6, 4)), rng.integers(0, 10, (6, 2))
    got = compute_obs(cfg, s)
    low, high = obs_bounds(cfg)
    angle = high == 180
    for g in range(6):
        for a in range(4):
            want = _reference_row(cfg, s, g, a)
            diff = got[g, a] - want
            diff[angle] = (diff[angle] + 180.0) % 360.0 - 180.0
            np.testing.assert_allclose(diff, 0.0, atol=1e-9, err_msg=f"game {g} agent {a}")
            assert (got[g, a][angle] >= -180).all() and (got[g, a][angle] < 180).all()
