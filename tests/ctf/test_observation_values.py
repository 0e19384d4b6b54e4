"""Hand-worked observation values the mutation check found untested (issue 15): compass directions,
bearings from past a field corner, the helpers' output types and shapes, `normalize` writing
into a caller's strided array, coincident agents, and the rules of the result pool."""
import weakref
from types import SimpleNamespace

import numpy as np
import pytest

from splash.ctf.config import CTFConfig
from splash.ctf.observation import (_centre_and_half_width, _ReusedOutputs, compass, compute_obs, normalize, obs_dict, obs_index,
                                    other_blocks)

CFG = CTFConfig()   # 2v2, 160 x 80 m, blue defends the east half


def test_compass_of_the_four_axes_and_a_diagonal():
    vec = np.array([[0.0, 1.0], [1.0, 0.0], [0.0, -1.0], [-1.0, 0.0], [1.0, 1.0]])   # (east, north)
    assert compass(vec).tolist() == pytest.approx([0.0, 90.0, 180.0, -90.0, 45.0])


def test_walls_seen_from_past_the_south_west_corner_are_north_east():
    """A blue agent at (−1, −1), heading north: the nearest point of the left and bottom walls and
    of the scrimmage line's foot is the corner region; by hand (§4.2, blue: wall 2 bottom, 3 left)."""
    state = SimpleNamespace(
        pos=np.array([[[-1.0, -1.0], [120.0, 60.0], [40.0, 20.0], [40.0, 60.0]]]),
        heading=np.zeros((1, 4)), has_flag=np.zeros((1, 4), bool), on_side=np.ones((1, 4), bool),
        tagged=np.zeros((1, 4), bool), cooldown=np.full((1, 4), 30.0), captures=np.zeros((1, 2), int))
    row = obs_dict(compute_obs(CFG, state)[0, 0], 2)
    for wall in ("wall_2", "wall_3"):   # closest point (0, 0): 1 m east and 1 m north
        assert row[f"{wall}_bearing"] == pytest.approx(45.0)
        assert row[f"{wall}_distance"] == pytest.approx(np.sqrt(2.0))
    # scrimmage segment x = 80, y in [0, 80]: closest point (80, 0), 81 m east and 1 m north
    assert row["scrimmage_line_bearing"] == pytest.approx(np.degrees(np.arctan2(81.0, 1.0)))
    assert row["scrimmage_line_distance"] == pytest.approx(np.hypot(81.0, 1.0))


def test_obs_dict_values_are_floats_and_other_blocks_keep_leading_axes():
    row = obs_dict(np.arange(41), 2)
    assert all(type(v) is float for v in row.values()) and row["opponent_0_bearing"] == 27.0
    obs = np.arange(2 * 4 * 41, dtype=float).reshape(2, 4, 41)   # (games, agents, obs)
    blocks = other_blocks(obs, 2)
    assert blocks.shape == (2, 4, 3, 7)
    assert blocks[1, 2, 1, 0] == obs[1, 2, obs_index(2)["opponent_0_bearing"]]


def test_normalize_writes_into_a_strided_out_array():
    raw = np.random.default_rng(4).uniform(-300, 300, size=(8, 4, 41))
    mid, half = _centre_and_half_width(CFG)
    holder = np.zeros((8, 4, 82))
    out = holder[..., ::2]                         # not contiguous: the reshaping fast path cannot write it
    assert normalize(CFG, raw, out=out) is out
    np.testing.assert_array_equal(out, (raw - mid) / half)
    assert not holder[..., 1::2].any()


@pytest.mark.parametrize("pos, wall", [((160.0, 40.0), "wall_1"), ((100.0, 0.0), "wall_2"), ((100.0, 80.0), "wall_0")])
def test_an_agent_on_a_wall_sees_it_at_bearing_zero_and_distance_zero(pos, wall):
    """On the wall the closest point is the agent itself: atan2(0, 0) = 0, as the original computes it
    (blue, §4.2: wall 0 top, 1 right, 2 bottom)."""
    state = SimpleNamespace(
        pos=np.array([[pos, [120.0, 60.0], [40.0, 20.0], [40.0, 60.0]]]), heading=np.zeros((1, 4)),
        has_flag=np.zeros((1, 4), bool), on_side=np.ones((1, 4), bool), tagged=np.zeros((1, 4), bool),
        cooldown=np.full((1, 4), 30.0), captures=np.zeros((1, 2), int))
    row = obs_dict(compute_obs(CFG, state)[0, 0], 2)
    assert (row[f"{wall}_bearing"], row[f"{wall}_distance"]) == (0.0, 0.0)


def test_coincident_agents_see_each_other_due_north_at_distance_zero():
    """Blue 0 and red 0 on the same point: atan2(0, 0) = 0 from either side (as the original
    computes each direction), so bearing = 0 − own heading, relative heading = other's heading − 0."""
    state = SimpleNamespace(
        pos=np.array([[[100.0, 40.0], [120.0, 60.0], [100.0, 40.0], [40.0, 60.0]]]),
        heading=np.array([[30.0, 0.0, -60.0, 0.0]]), has_flag=np.zeros((1, 4), bool),
        on_side=np.ones((1, 4), bool), tagged=np.zeros((1, 4), bool), cooldown=np.zeros((1, 4)),
        captures=np.zeros((1, 2), int))
    obs = compute_obs(CFG, state)[0]
    blue, red = obs_dict(obs[0], 2), obs_dict(obs[2], 2)
    assert (blue["opponent_0_bearing"], blue["opponent_0_distance"], blue["opponent_0_relative_heading"]) == \
        (-30.0, 0.0, -60.0)
    assert (red["opponent_0_bearing"], red["opponent_0_distance"], red["opponent_0_relative_heading"]) == \
        (60.0, 0.0, 30.0)


def test_agents_one_metre_apart_along_an_axis_see_each_other_at_right_angles():
    """Red 0 one metre east of blue 0, red 1 one metre north of blue 1, all heading north: blue 0 sees
    red 0 at 90°, red 0 sees blue 0 at −90°; blue 1 sees red 1 at 0°, red 1 sees blue 1 at 180° (−180)."""
    state = SimpleNamespace(
        pos=np.array([[[100.0, 40.0], [120.0, 60.0], [101.0, 40.0], [120.0, 61.0]]]),
        heading=np.zeros((1, 4)), has_flag=np.zeros((1, 4), bool), on_side=np.ones((1, 4), bool),
        tagged=np.zeros((1, 4), bool), cooldown=np.zeros((1, 4)), captures=np.zeros((1, 2), int))
    rows = [obs_dict(o, 2) for o in compute_obs(CFG, state)[0]]
    assert (rows[0]["opponent_0_bearing"], rows[2]["opponent_0_bearing"]) == (90.0, -90.0)
    assert (rows[1]["opponent_1_bearing"], rows[3]["opponent_1_bearing"]) == (0.0, -180.0)
    assert rows[0]["opponent_0_distance"] == rows[3]["opponent_1_distance"] == 1.0

LO, HI = _ReusedOutputs.MIN_BYTES // 8, _ReusedOutputs.MAX_BYTES // 8   # float64 counts: 256 KiB, 32 MiB


@pytest.mark.parametrize("n", [LO, HI])
def test_pool_hands_a_dropped_array_of_the_pooled_sizes_out_again(n):
    pool = _ReusedOutputs()
    first = pool.empty((n,))
    kept = weakref.ref(first)
    held = pool.empty((n,))
    assert held is not first            # held by the caller: never handed out
    del first
    assert kept() is not None           # the pool keeps it ...
    again = pool.empty((n,))
    assert again is kept() and again.shape == (n,) and again.dtype == np.float64   # ... and hands it out
    other = pool.empty((n // 2, 2))     # same bytes, other shape: a fresh one
    assert other is not again and other is not held


@pytest.mark.parametrize("n", [LO - 1, HI + 1])
def test_pool_leaves_arrays_outside_its_size_range_to_the_allocator(n):
    pool = _ReusedOutputs()
    first = pool.empty((n,))
    kept = weakref.ref(first)
    assert first.shape == (n,)
    del first
    assert kept() is None               # not kept: freed with the caller's last reference


def test_pool_keeps_the_four_newest_arrays():
    pool = _ReusedOutputs()
    held = [pool.empty((LO,)) for _ in range(5)]     # all held: five fresh arrays
    kept = [weakref.ref(a) for a in held]
    del held
    assert kept[0]() is None and all(k() is not None for k in kept[1:])
    again = [pool.empty((LO,)) for _ in range(5)]    # held again: the 2nd-5th come back, then a fresh one
    assert all(a is k() for a, k in zip(again[:4], kept[1:])) and all(again[4] is not a for a in again[:4])
