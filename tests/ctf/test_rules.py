"""Game rules of ctf.md §1 (2024-IRL), each pinned by a small scenario worked out by hand.

Unless a test says otherwise an agent moving "at cruise" was reset with speed 1.5 m/s, which comes
with thrust 30, so the straight action 4 keeps it at exactly 1.5 m/s = 0.15 m per step.
"""
import numpy as np
import pytest

from splash.ctf import NOOP, CTFConfig, CTFGame

STRAIGHT = 4
PARK = {"blue": (150.0, 10.0), "red": (10.0, 70.0)}  # far from everything, on own side


def make(pos, heading, speed=None, n_games=1, **cfg):
    """Game(s) of team size len(pos)//2 started at the given agents' positions/headings/speeds."""
    config = CTFConfig(team_size=len(pos) // 2, **cfg)
    game = CTFGame(config, n_games=n_games)
    game.reset(pos=[pos], heading=[heading], speed=None if speed is None else [speed])
    return game


def act(game, *actions):
    game.step(np.tile(np.array(actions, dtype=np.int64), (game.n_games, 1)))


def test_reset_places_agents_as_in_the_2024_original():
    game = CTFGame(CTFConfig(), n_games=3)
    h = 80 / 3
    np.testing.assert_allclose(game.pos[1], [[120, h], [120, 2 * h], [40, h], [40, 2 * h]])
    np.testing.assert_array_equal(game.heading[2], [-90, -90, 90, 90])
    assert not game.speed.any() and not game.thrust.any()
    assert game.on_side.all() and not game.tagged.any() and not game.has_flag.any()
    np.testing.assert_array_equal(game.cooldown, 30.0)
    np.testing.assert_array_equal(game.flag_pos[0], [[140, 40], [20, 40]])
    assert not game.done.any() and (game.winner == -1).all() and (game.time == 0).all()


def test_on_side_is_taken_from_the_pre_move_position():
    # blue crossing west over x = 80; red parked exactly on the line counts as on-side
    game = make([(80.05, 20.0), (80.0, 60.0)], [-90.0, 0.0], [1.5, 0.0])
    act(game, STRAIGHT, NOOP)
    assert game.pos[0, 0, 0] == pytest.approx(79.9)
    assert game.on_side[0, 0]          # decided at x = 80.05 before moving
    assert game.on_side[0, 1]          # red at exactly x = 80
    act(game, STRAIGHT, NOOP)
    assert not game.on_side[0, 0]


def test_out_of_bounds_bounces_back_and_counts_as_an_opponent_tag():
    # north margin is y = 80 − 2 = 78; checked before moving, so the agent overshoots once
    game = make([(100.0, 77.95), PARK["red"]], [0.0, 90.0], [1.5, 0.0])
    act(game, STRAIGHT, NOOP)
    assert game.pos[0, 0, 1] == pytest.approx(78.10) and not game.oob.any()
    act(game, STRAIGHT, NOOP)
    np.testing.assert_allclose(game.pos[0, 0], [100.0, 77.95])   # back to the previous position
    assert game.heading[0, 0] == -180.0 and game.speed[0, 0] == 0.0 and game.thrust[0, 0] == 0.0
    assert game.oob[0, 0] and list(game.tags[0]) == [0, 1] and not game.tagged.any()
    act(game, STRAIGHT, NOOP)
    # now heading south from rest: T = 30, s = 1.5 + 0.1 (clamp quirk), y −= 0.1·1.6/2
    assert game.pos[0, 0, 1] == pytest.approx(77.95 - 0.08)
    assert not game.oob.any() and list(game.tags[0]) == [0, 1]


def test_out_of_bounds_carrier_drops_the_flag_and_wall_tag_option():
    # red carrier of the blue flag at the east margin (x = 158), moving east
    game = make([PARK["blue"], (158.1, 40.0)], [0.0, 90.0], [0.0, 1.5], tag_on_wall_collision=True)
    game.has_flag[0, 1] = game.flag_taken[0, 0] = True
    act(game, NOOP, STRAIGHT)
    assert game.oob[0, 1] and not game.has_flag[0, 1] and not game.flag_taken[0, 0]
    np.testing.assert_allclose(game.flag_pos[0, 0], [140, 40])
    assert game.tagged[0, 1] and list(game.tags[0]) == [1, 0]


def _keep_out_scenario(**cfg):
    # blue defender sliding along y = 37 toward its own flag (140, 40) at cruise speed
    return make([(135.8, 37.0), PARK["red"]], [90.0, 90.0], [1.5, 0.0], **cfg)


def test_keep_out_places_on_the_circle_and_removes_radial_velocity():
    game = _keep_out_scenario()
    act(game, STRAIGHT, NOOP)   # x = 135.95: distance 5.04, still outside 5 m
    act(game, STRAIGHT, NOOP)   # x = 136.10: distance 4.92, inside (checked next update)
    assert game.pos[0, 0, 0] == pytest.approx(136.10)
    act(game, STRAIGHT, NOOP)
    home, radius = np.array([140.0, 40.0]), 5.1
    entry = np.array([140.0 - np.sqrt(radius ** 2 - 3.0 ** 2), 37.0])  # the path y = 37 meets the circle
    u = (entry - home) / radius
    vel = np.array([1.5, 0.0])
    slide = vel - vel.dot(u) * u
    s = np.hypot(*slide)
    heading = np.degrees(np.arctan2(slide[0], slide[1]))
    mean = np.radians((90.0 + heading) / 2)
    expected = entry + 0.1 * (s + 1.5) / 2 * np.array([np.sin(mean), np.cos(mean)])
    np.testing.assert_allclose(game.pos[0, 0], expected, atol=1e-9)
    assert game.speed[0, 0] == pytest.approx(s) and game.heading[0, 0] == pytest.approx(heading)
    assert np.hypot(*(expected - home)) > 5.0


def test_keep_out_head_on_stops_dead_and_a_start_inside_is_pushed_out():
    game = make([(134.9, 40.0), PARK["red"]], [90.0, 90.0], [1.5, 0.0])
    act(game, STRAIGHT, NOOP)            # x = 135.05: 4.95 m from (140, 40)
    act(game, STRAIGHT, NOOP)            # entry at x = 134.9; the velocity is all radial -> speed ~0
    # The original removes the radial part by turning the mirrored velocity (−1.5, 0) into the
    # flag's frame and back by ±90°; cos(π/2) = 6.1e-17 leaves (−5.6e-33, −9.2e-17): a speed of
    # ~1e-16 m/s that points south, so the heading becomes 180° and the agent moves 0.1·0.75 m
    # along the mean of 90° and 180° (135°) from the entry point.
    assert game.speed[0, 0] == pytest.approx(0.0, abs=1e-9) and game.heading[0, 0] == 180.0
    np.testing.assert_allclose(game.pos[0, 0], [134.9 + 0.075 * np.sin(np.radians(135.0)),
                                                40.0 + 0.075 * np.cos(np.radians(135.0))], atol=1e-9)
    game = make([(138.0, 41.0), PARK["red"]], [0.0, 90.0])   # at rest inside, no path to follow
    act(game, NOOP, NOOP)
    out = np.array([-2.0, 1.0]) / np.sqrt(5.0)
    np.testing.assert_allclose(game.pos[0, 0], np.array([140.0, 40.0]) + 5.1 * out, atol=1e-9)


def test_keep_out_is_off_while_the_own_flag_is_taken_and_for_attackers():
    game = _keep_out_scenario()
    game.pos[0, 1] = game.prev_pos[0, 1] = (100.0, 70.0)   # red holds the blue flag, off its side
    game.has_flag[0, 1] = game.flag_taken[0, 0] = True
    for _ in range(4):
        act(game, STRAIGHT, NOOP)
    assert game.pos[0, 0, 0] == pytest.approx(135.8 + 4 * 0.15)
    # a red attacker drives straight into the blue keep-out zone and grabs
    game = make([PARK["blue"], (133.0, 40.0)], [0.0, 90.0], [0.0, 1.5])
    for _ in range(30):
        act(game, NOOP, STRAIGHT)
    assert game.pos[0, 1, 0] == pytest.approx(133.0 + 30 * 0.15)
    assert game.has_flag[0, 1]


def test_a_bouncing_blue_carrier_frees_the_red_keep_out_in_the_same_update():
    # agents move in id order: blue's bounce returns the red flag before red (a later id) is checked
    game = make([(10.0, 78.5), (22.0, 41.0)], [0.0, 0.0])
    game.has_flag[0, 0] = game.flag_taken[0, 1] = True
    act(game, NOOP, NOOP)
    out = np.array([2.0, 1.0]) / np.sqrt(5.0)
    np.testing.assert_allclose(game.pos[0, 1], np.array([20.0, 40.0]) + 5.1 * out, atol=1e-9)
    # the other way round blue has already moved when the red carrier bounces: one update later
    game = make([(138.0, 41.0), (150.0, 78.5)], [0.0, 0.0])
    game.has_flag[0, 1] = game.flag_taken[0, 0] = True
    act(game, NOOP, NOOP)
    np.testing.assert_allclose(game.pos[0, 0], [138.0, 41.0])
    act(game, NOOP, NOOP)
    out = np.array([-2.0, 1.0]) / np.sqrt(5.0)
    np.testing.assert_allclose(game.pos[0, 0], np.array([140.0, 40.0]) + 5.1 * out, atol=1e-9)


def test_a_bounce_frees_the_keep_out_only_in_its_own_game():
    # game 0: the blue carrier bounces off the north wall and returns the red flag, so red (inside
    # its keep-out) is pushed out; game 1: the carrier is in open water, red's flag stays taken and
    # red keeps its place
    game = CTFGame(CTFConfig(team_size=1), n_games=2)
    game.reset(pos=[[(10.0, 78.5), (22.0, 41.0)], [(10.0, 60.0), (22.0, 41.0)]], heading=[[0.0, 0.0]] * 2)
    game.has_flag[:, 0] = game.flag_taken[:, 1] = True
    act(game, NOOP, NOOP)
    out = np.array([2.0, 1.0]) / np.sqrt(5.0)
    np.testing.assert_allclose(game.pos[0, 1], np.array([20.0, 40.0]) + 5.1 * out, atol=1e-9)
    np.testing.assert_allclose(game.pos[1, 1], [22.0, 41.0])
    assert game.has_flag[1, 0] and not game.has_flag[0, 0]


def test_grab_needs_strictly_less_than_catch_radius_and_goes_to_the_first_agent():
    blue = [PARK["blue"], (10.0, 10.0)]
    game = make(blue + [(130.0, 40.0), PARK["red"]], [0, 0, 90, 90])
    act(game, NOOP, NOOP, NOOP, NOOP)
    assert not game.has_flag.any()                     # agent 2 is exactly 10.0 m from (140, 40)
    # a tagged agent cannot grab: red 2 (tagged, 5.1 m away) leaves it to red 3 (9 m away)
    game = make(blue + [(139.0, 45.0), (131.0, 40.0)], [0, 0, 90, 90])
    game.tagged[0, 2] = True
    act(game, NOOP, NOOP, NOOP, NOOP)
    assert list(game.has_flag[0]) == [False, False, False, True]
    assert game.grabbed[0, 3] and game.flag_taken[0, 0] and list(game.grabs[0]) == [0, 1]
    # both eligible: the first in id order takes it, and only one agent can hold the flag
    game = make(blue + [(139.0, 45.0), (131.0, 40.0)], [0, 0, 90, 90])
    act(game, NOOP, NOOP, NOOP, NOOP)
    assert list(game.has_flag[0]) == [False, False, True, False] and list(game.grabs[0]) == [0, 1]


def test_carried_flag_follows_the_carrier_and_capture_on_crossing():
    game = make([PARK["blue"], (80.1, 40.0)], [0.0, -90.0], [0.0, 1.5])
    game.has_flag[0, 1] = game.flag_taken[0, 0] = True
    act(game, NOOP, STRAIGHT)
    np.testing.assert_allclose(game.flag_pos[0, 0], [79.95, 40.0])
    assert not game.captured.any()                      # on-side was decided at x = 80.1
    act(game, NOOP, STRAIGHT)
    assert game.captured[0, 1] and list(game.captures[0]) == [0, 1]
    assert not game.has_flag.any() and not game.flag_taken.any()
    np.testing.assert_allclose(game.flag_pos[0, 0], [140, 40])


def test_only_the_first_capture_of_a_step_counts():
    game = make([(100.0, 40.0), (60.0, 40.0)], [0.0, 0.0])
    game.has_flag[0] = game.flag_taken[0] = True
    act(game, NOOP, NOOP)
    assert list(game.captures[0]) == [1, 0] and game.has_flag[0, 1]
    act(game, NOOP, NOOP)
    assert list(game.captures[0]) == [1, 1] and not game.has_flag.any()


def test_tag_then_return_home_and_untag():
    # blue 0 on its side, red 1 in blue's half 6 m away
    game = make([(100.0, 40.0), (106.0, 40.0)], [0.0, 0.0])
    game.has_flag[0, 1] = game.flag_taken[0, 0] = True
    act(game, NOOP, NOOP)
    assert game.tagged[0, 1] and game.made_tag[0, 0] == 1 and list(game.tags[0]) == [1, 0]
    assert game.cooldown[0, 0] == 0.0 and game.cooldown[0, 1] == 30.0
    assert not game.has_flag.any() and not game.flag_taken.any()     # the flag went home
    # tagged: it ignores its action and turns onto the bearing of its own home (20, 40) at max speed
    home = np.array([20.0, 40.0])
    distance = []
    for _ in range(150):
        act(game, NOOP, STRAIGHT)
        assert game.tagged[0, 1]
        distance.append(np.hypot(*(home - game.pos[0, 1])))
    to_home = home - game.pos[0, 1]
    assert abs(game.heading[0, 1] - np.degrees(np.arctan2(*to_home))) < 10.0
    assert game.speed[0, 1] == pytest.approx(1.5)
    assert distance[-51] - distance[-1] > 50 * 0.15 * np.cos(np.radians(10.0))


def test_untag_within_catch_radius_of_own_home():
    game = make([PARK["blue"], (30.2, 40.0)], [0.0, -90.0], [0.0, 1.5])
    game.tagged[0, 1] = True
    act(game, NOOP, NOOP)      # forced toward home: bearing 0, x = 30.05, 10.05 m from home
    assert game.tagged[0, 1] and game.pos[0, 1, 0] == pytest.approx(30.05)
    act(game, NOOP, NOOP)      # x = 29.90 < 10 m
    assert not game.tagged[0, 1] and game.cooldown[0, 1] == 30.0


def test_tag_resolution_first_found_in_id_order():
    # 2v2: both blue taggers (on their side) within 10 m of both red targets in blue's half
    pos = [(100.0, 40.0), (100.0, 44.0), (104.0, 40.0), (102.0, 46.0)]
    game = make(pos, [0.0] * 4)
    act(game, *[NOOP] * 4)
    assert list(game.made_tag[0]) == [2, 3, -1, -1]    # blue 0 takes red 2, so blue 1 gets red 3
    assert list(game.tags[0]) == [2, 0]
    # no nearest-first priority: blue 0 is nearer red 3 yet tags red 2, the first eligible id
    game = make([(100.0, 40.0), (100.0, 30.0), (109.0, 40.0), (101.0, 40.0)], [0.0] * 4)
    act(game, *[NOOP] * 4)
    assert game.made_tag[0, 0] == 2                     # red 2 is 9 m away, red 3 only 1 m
    assert game.made_tag[0, 1] == -1 and not game.tagged[0, 3]   # red 3 is 10.05 m from blue 1
    # a target tagged earlier is not eligible; a tagger with nobody left keeps its cooldown
    game = make([(100.0, 40.0), (100.0, 44.0), (104.0, 40.0), (150.0, 70.0)], [0.0] * 4)
    act(game, *[NOOP] * 4)
    assert list(game.made_tag[0]) == [2, -1, -1, -1] and game.cooldown[0, 1] == 30.0


def test_taggers_must_be_on_side_untagged_and_recharged_targets_off_side():
    game = make([(79.0, 40.0), (85.0, 40.0)], [0.0, 0.0])   # blue off its side, red in blue half
    act(game, NOOP, NOOP)
    assert not game.tagged.any()
    game = make([(81.0, 40.0), (79.0, 40.0)], [0.0, 0.0])   # both on their own side
    act(game, NOOP, NOOP)
    assert not game.tagged.any()
    game = make([(100.0, 40.0), (100.0, 40.0)], [0.0, 0.0])  # distance 0 never tags
    act(game, NOOP, NOOP)
    assert not game.tagged.any()
    game = make([(100.0, 40.0), (105.0, 40.0)], [0.0, 0.0])
    game.tagged[0, 0] = True                              # a tagged agent cannot tag
    act(game, NOOP, NOOP)
    assert not game.tagged[0, 1]


@pytest.mark.parametrize("blue_x, red_x, tagged", [
    (100.0, 100.5, 1), (100.0, 110.0, None),     # in blue's half: 0.5 m tags, exactly 10 m does not
    (60.5, 60.0, 0), (70.0, 60.0, None),         # in red's half, red tagging blue
])
def test_tag_distance_is_strictly_between_0_and_the_catch_radius_for_both_teams(blue_x, red_x, tagged):
    game = make([(blue_x, 40.0), (red_x, 40.0)], [0.0, 0.0])
    act(game, NOOP, NOOP)
    assert list(game.tagged[0]) == [tagged == 0, tagged == 1]
    assert list(game.tags[0]) == [int(tagged == 1), int(tagged == 0)]


def test_tag_cooldown_recharges_before_the_tag_check():
    game = make([(100.0, 40.0), (105.0, 40.0)], [0.0, 0.0])
    game.cooldown[0, 0] = 29.8
    act(game, NOOP, NOOP)      # 29.9: not ready
    assert not game.tagged.any() and game.cooldown[0, 0] == pytest.approx(29.9)
    act(game, NOOP, NOOP)      # min(30.0, 30) = 30: ready in this very step
    assert game.tagged[0, 1] and game.cooldown[0, 0] == 0.0


def test_teleport_on_tag_places_the_target_by_its_home_and_clears_next_step():
    game = make([(100.0, 40.0), (105.0, 40.0)], [0.0, 0.0], teleport_on_tag=True)
    act(game, NOOP, NOOP)
    np.testing.assert_allclose(game.pos[0, 1], [20.0 + 5.1, 40.0])
    assert game.tagged[0, 1] and game.speed[0, 1] == 0.0
    act(game, NOOP, NOOP)
    assert not game.tagged.any()


def test_end_of_game_red_checked_first_then_blue_then_clock():
    game = CTFGame(CTFConfig(max_score=2, max_time=0.35), n_games=4)
    game.captures[0] = (2, 2)
    game.captures[1] = (2, 0)
    game.captures[2] = (1, 1)
    game.step(np.full((4, 4), NOOP))
    assert list(game.done) == [True, True, False, False]
    assert list(game.winner) == [1, 0, -1, -1]
    for _ in range(3):
        game.step(np.full((4, 4), NOOP))
    assert game.time[2] == pytest.approx(0.4) and game.done[2] and game.winner[2] == -1


def test_clock_counts_steps_so_max_time_is_an_exact_number_of_steps():
    game = CTFGame(CTFConfig(team_size=1, max_time=100.0), n_games=1)
    for _ in range(999):
        game.step(np.array([[NOOP, NOOP]]))
    assert not game.done[0]
    game.step(np.array([[NOOP, NOOP]]))
    assert game.done[0] and game.time[0] == 100.0 and game.steps[0] == 1000


def test_tagger_is_ready_again_exactly_300_steps_after_a_tag():
    game = make([(100.0, 40.0), (105.0, 40.0)], [0.0, 0.0])
    act(game, NOOP, NOOP)
    assert game.cooldown[0, 0] == 0.0
    for _ in range(299):
        act(game, NOOP, NOOP)
    assert game.cooldown[0, 0] < 30.0
    act(game, NOOP, NOOP)
    assert game.cooldown[0, 0] == 30.0


def test_finished_games_stay_frozen_until_reset():
    game = CTFGame(CTFConfig(max_score=1), n_games=2)
    game.captures[0] = (1, 0)
    actions = np.full((2, 4), STRAIGHT)
    game.step(actions)
    snapshot = {k: np.copy(getattr(game, k)[0]) for k in
                ("pos", "heading", "speed", "thrust", "cooldown", "time", "captures", "tags")}
    for _ in range(5):
        game.step(actions)
    for name, value in snapshot.items():
        np.testing.assert_array_equal(getattr(game, name)[0], value, err_msg=name)
    assert game.time[1] == pytest.approx(0.6) and game.done[0]
    game.reset(games=np.array([True, False]))
    assert not game.done[0] and game.time[0] == 0.0 and game.time[1] == pytest.approx(0.6)


def test_reset_selected_games_leaves_the_others_alone():
    game = CTFGame(CTFConfig(), n_games=3)
    for _ in range(10):
        game.step(np.full((3, 4), STRAIGHT))
    moved = game.pos.copy()
    game.reset(games=np.array([2]), pos=np.full((4, 2), 50.0), heading=np.zeros(4))
    np.testing.assert_array_equal(game.pos[:2], moved[:2])
    np.testing.assert_array_equal(game.pos[2], np.full((4, 2), 50.0))
    assert list(game.on_side[2]) == [False, False, True, True]


def test_seeded_random_starts_and_runs_are_reproducible():
    def run(seed):
        game = CTFGame(CTFConfig(), n_games=16, seed=seed)
        game.reset(random_init=True)
        rng = np.random.default_rng(seed)
        for _ in range(50):
            game.step(rng.integers(0, 17, (16, 4)))
        return game
    a, b, c = run(3), run(3), run(4)
    for name in ("pos", "heading", "speed", "tags", "tagged", "cooldown"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.pos, c.pos)
    start = CTFGame(CTFConfig(), n_games=64, seed=1)
    start.reset(random_init=True)
    x = start.pos[..., 0]
    assert (x[:, :2] >= 80).all() and (x[:, 2:] <= 80).all()
    homes = np.array([[140, 40], [140, 40], [20, 40], [20, 40]])
    assert (np.hypot(*np.moveaxis(start.pos - homes, -1, 0)) > 5.0).all()


def test_batched_games_match_the_same_games_run_one_at_a_time():
    cfg = CTFConfig()
    batch = CTFGame(cfg, n_games=6, seed=7)
    batch.reset(random_init=True)
    starts = (batch.pos.copy(), batch.heading.copy())
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 17, (80, 6, 4))
    for a in actions:
        batch.step(a)
    for g in range(6):
        one = CTFGame(cfg, n_games=1)
        one.reset(pos=starts[0][g:g + 1], heading=starts[1][g:g + 1])
        for a in actions:
            one.step(a[g:g + 1])
        np.testing.assert_allclose(one.pos[0], batch.pos[g], atol=1e-12)
        np.testing.assert_array_equal(one.tags[0], batch.tags[g])


def test_sim_speedup_runs_k_motion_updates_per_step():
    slow = make([(100.0, 20.0), PARK["red"]], [0.0, 90.0])
    fast = make([(100.0, 20.0), PARK["red"]], [0.0, 90.0], sim_speedup=3)
    for _ in range(6):
        act(slow, 2, NOOP)
    for _ in range(2):
        act(fast, 2, NOOP)
    np.testing.assert_allclose(fast.pos, slow.pos, atol=1e-12)
    assert fast.time[0] == pytest.approx(0.6)


def test_continuous_actions_match_the_discrete_table():
    a = make([(100.0, 20.0), PARK["red"]], [0.0, 90.0])
    b = make([(100.0, 20.0), PARK["red"]], [0.0, 90.0])
    for _ in range(10):
        act(a, 3, NOOP)
        b.step(np.array([[[1.5, 45.0], [0.0, 0.0]]]))
    np.testing.assert_allclose(a.pos, b.pos)


@pytest.mark.parametrize("actions, message", [
    (np.zeros((2, 4), dtype=np.int64), "shape"),
    (np.full((1, 4), 17), "outside"),
    (np.array([[4, 4, -18, 4]]), r"index -18 at position \[0, 2\].*\[game, agent\]"),
    (np.array([[[1.0, np.nan]] * 4]), "game 0, agent 0"),
    (np.zeros((1, 4, 2), dtype=np.float64).astype(complex), "int indices or float"),
])
def test_bad_actions_are_rejected_clearly(actions, message):
    game = CTFGame(CTFConfig(), n_games=1)
    with pytest.raises((ValueError, TypeError), match=message):
        game.step(actions)
    assert game.time[0] == 0.0


def test_teleport_on_tag_sends_an_out_of_bounds_agent_back_to_its_spawn():
    game = make([(100.0, 78.5), PARK["red"]], [0.0, 90.0], teleport_on_tag=True)
    act(game, NOOP, NOOP)
    np.testing.assert_allclose(game.pos[0, 0], [120.0, 40.0])      # 3W/4, H/(n+1) for team size 1
    assert game.heading[0, 0] == -90.0 and game.oob[0, 0] and list(game.tags[0]) == [0, 1]


def test_heron_profile_plays_the_same_rules_with_its_own_speeds():
    cfg = CTFConfig(profile="heron", team_size=1)
    assert cfg.max_speed == 2.0 and cfg.action_speeds == (2.0, 1.0)
    assert CTFConfig(profile="heron", max_speed=1.8).max_speed == 1.8
    game = make([(100.0, 40.0), (105.0, 40.0)], [0.0, 0.0], profile="heron")
    act(game, NOOP, NOOP)
    assert game.tagged[0, 1]
    # tagged, red drives home to (20, 40) at the Heron's 2.0 m/s top speed and is untagged on the
    # first step that ends strictly inside 10 m of it: 75 m away, so no sooner than 37.5 s
    home, gap = np.array([20.0, 40.0]), []
    while game.tagged[0, 1] and game.time[0] < 120.0:
        act(game, NOOP, NOOP)
        gap.append(np.hypot(*(game.pos[0, 1] - home)))
        assert game.speed[0, 1] <= 2.0
    assert not game.tagged[0, 1] and gap[-1] < 10.0 <= gap[-2]
    assert game.time[0] >= 0.1 + 75.0 / 2.0


@pytest.mark.parametrize("kwargs, field", [
    ({"profile": "pyq2025"}, "profile"), ({"team_size": 0}, "team_size"),
    ({"sim_speedup": 0}, "sim_speedup"), ({"catch_radius": -1.0}, "catch_radius"),
    ({"world_size": (160.0, 0.0)}, "world_size"), ({"world_size": 160.0}, "world_size"),
    ({"world_size": (160.0, float("nan"))}, "world_size"), ({"max_time": float("inf")}, "max_time"),
    ({"max_time": "long"}, "max_time"), ({"max_time": 1e308}, "max_time"), ({"tau": float("nan")}, "tau"),
    ({"max_score": 1.5}, "max_score"), ({"max_score": "3"}, "max_score"), ({"team_size": True}, "team_size"),
    ({"fixed": "no"}, "fixed"), ({"teleport_on_tag": 1}, "teleport_on_tag"),
])
def test_bad_configuration_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"CTFConfig.{field}"):
        CTFConfig(**kwargs)


def test_configuration_from_numpy_scalars_is_plain_python():
    cfg = CTFConfig(team_size=np.int64(3), max_time=np.float32(60.0), fixed=np.bool_(True))
    assert type(cfg.team_size) is int and type(cfg.max_time) is float and cfg.fixed is True
    assert cfg == CTFConfig(team_size=3, max_time=60.0, fixed=True)


@pytest.mark.parametrize("max_time, tau, speedup, steps", [
    (100.0, 0.1, 1, 1000), (0.35, 0.1, 1, 4), (0.9, 0.3, 1, 3), (6.0, 1.0 / 30.0, 3, 60),
    (0.3, 0.1, 3, 1), (1e-12, 0.1, 1, 1),
])
def test_max_steps_counts_the_step_whose_clock_reaches_max_time(max_time, tau, speedup, steps):
    # 0.9 / 0.3 and 3 x 0.3 both round a hair off 3 in floating point: still 3 steps
    cfg = CTFConfig(team_size=1, max_time=max_time, tau=tau, sim_speedup=speedup)
    assert cfg.max_steps == steps
    game = CTFGame(cfg, n_games=1)
    for _ in range(steps - 1):
        game.step(np.array([[NOOP, NOOP]]))
    assert not game.done[0]
    game.step(np.array([[NOOP, NOOP]]))
    assert game.done[0] and game.steps[0] == steps


@pytest.mark.parametrize("kwargs, message", [
    ({"cfg": None}, "must be a CTFConfig"), ({"n_games": 0}, "n_games"), ({"n_games": 2.5}, "n_games"),
    ({"seed": -1}, "seed"), ({"seed": "zero"}, "seed"),
])
def test_bad_engine_arguments_are_named(kwargs, message):
    args = {"cfg": CTFConfig(), **kwargs}
    with pytest.raises((TypeError, ValueError), match=message):
        CTFGame(args.pop("cfg"), **args)


@pytest.mark.parametrize("kwargs, message", [
    ({"pos": np.zeros((3, 2))}, "pos has shape"),
    ({"heading": np.full((1, 4), np.inf)}, "heading contains non-finite"),
    ({"speed": np.full(4, -1.0)}, r"speed must be in \[0, max_speed = 1.5\]"),
    ({"speed": np.full(4, 1.6)}, r"speed must be in \[0, max_speed = 1.5\]"),
    ({"pos": "north"}, "pos must be numbers shaped"),
    ({"games": np.array([True, False])}, "games mask"),
    ({"games": np.array([5])}, "out of range"),
])
def test_bad_reset_input_is_rejected_and_keeps_the_games(kwargs, message):
    game = CTFGame(CTFConfig(), n_games=3)
    game.step(np.full((3, 4), STRAIGHT))
    before = game.pos.copy()
    with pytest.raises(ValueError, match=message):
        game.reset(**kwargs)
    np.testing.assert_array_equal(game.pos, before)


def test_varied_start_is_seeded_jittered_and_inside_each_half():
    cfg = CTFConfig(varied_start=True)
    a, b = CTFGame(cfg, n_games=200, seed=3), CTFGame(cfg, n_games=200, seed=3)
    np.testing.assert_array_equal(a.pos, b.pos)
    np.testing.assert_array_equal(a.heading, b.heading)
    assert len({tuple(p) for p in a.pos[:, 0].round(6)}) == 200        # 200 different starts
    x, y = a.pos[..., 0], a.pos[..., 1]
    assert (x[:, :2] >= cfg.scrimmage_x).all() and (x[:, 2:] <= cfg.scrimmage_x).all()
    assert (np.abs(x - np.where(cfg.team_of == 0, 120.0, 40.0)) <= 20.0 + 1e-9).all()
    assert (y[:, [0, 2]] < y[:, [1, 3]]).all()                          # slots keep their order
    spawn_heading = np.where(cfg.team_of == 0, -90.0, 90.0)
    assert (np.abs(a.heading - spawn_heading) <= 45.0).all()
    home = cfg.flag_home[cfg.team_of]
    assert (np.hypot(*np.moveaxis(a.pos - home, -1, 0)) > cfg.flag_keepout + 2.0).all()
    a.reset(games=np.array([0]))                                         # a reset draws a new start
    assert not np.array_equal(a.pos[0], b.pos[0])
    plain = CTFGame(CTFConfig(), n_games=2)
    plain.reset(varied=True)
    assert not np.array_equal(plain.pos[0], plain.pos[1])
    a.reset(varied=False)
    assert (a.pos == a.pos[0]).all()


def test_a_dropped_flag_goes_home_and_the_other_teams_flag_stays_carried():
    # blue 0 carries red's flag in red's half, red 2 carries blue's in blue's half; blue 0 is tagged
    # by red 3 (on its side, 5 m away), red 2 keeps blue's flag
    game = make([(50.0, 40.0), PARK["blue"], (140.0, 70.0), (55.0, 40.0)], [0.0, 0.0, 0.0, 0.0])
    game.has_flag[0, [0, 2]] = game.flag_taken[0] = True
    act(game, NOOP, NOOP, NOOP, NOOP)
    assert game.tagged[0, 0] and list(game.has_flag[0]) == [False, False, True, False]
    assert list(game.flag_taken[0]) == [True, False]
    np.testing.assert_allclose(game.flag_pos[0, 1], [20.0, 40.0])
    np.testing.assert_allclose(game.flag_pos[0, 0], game.pos[0, 2])


@pytest.mark.parametrize("carrier", [0, 1])
def test_the_carried_flag_follows_either_blue_agent(carrier):
    pos = [PARK["blue"], (150.0, 20.0), PARK["red"], (10.0, 20.0)]
    pos[carrier] = (60.0, 40.0)                        # in red's half, heading east at cruise
    speed = [0.0] * 4
    speed[carrier] = 1.5
    game = make(pos, [90.0, 90.0, 0.0, 0.0], speed)
    game.has_flag[0, carrier] = game.flag_taken[0, 1] = True
    actions = [NOOP] * 4
    actions[carrier] = STRAIGHT
    act(game, *actions)
    np.testing.assert_allclose(game.flag_pos[0, 1], [60.15, 40.0], atol=1e-9)


def test_grab_and_capture_counters_add_up_over_a_game():
    game = make([PARK["blue"], (133.0, 40.0)], [0.0, 0.0])     # red 1 within 7 m of blue's flag
    game.grabs[0, 1] = game.captures[0, 1] = 2                 # two earlier grabs and captures
    act(game, NOOP, NOOP)
    assert game.has_flag[0, 1] and list(game.grabs[0]) == [0, 3]
    assert list(game.grabbed[0]) == [False, True]
    game.pos[0, 1] = game.prev_pos[0, 1] = (70.0, 40.0)        # carried home across the line
    act(game, NOOP, NOOP)
    assert game.captured[0, 1] and list(game.captures[0]) == [0, 3]
    assert not game.grabbed.any()                               # event flags are per step


def test_captures_in_two_games_in_one_step_go_to_each_games_own_carrier():
    game = CTFGame(CTFConfig(), n_games=2)
    pos = np.array([[(100.0, 20.0), (100.0, 60.0), PARK["red"], (10.0, 20.0)]] * 2)
    game.reset(pos=pos, heading=[[0.0] * 4] * 2)
    game.has_flag[0, 0] = game.has_flag[1, 1] = game.flag_taken[:, 1] = True
    act(game, *[NOOP] * 4)
    assert list(game.captured[0]) == [True, False, False, False]
    assert list(game.captured[1]) == [False, True, False, False]
    assert not game.has_flag.any() and (game.captures == [1, 0]).all()


def test_a_tagged_agent_exactly_at_the_catch_radius_of_home_stays_tagged():
    # forced home at cruise, 0.15 m an update: 30.15 -> exactly 30.0, 10 m from home (20, 40)
    game = make([PARK["blue"], (30.15, 40.0)], [0.0, -90.0], [0.0, 1.5])
    game.tagged[0, 1] = True
    act(game, NOOP, NOOP)
    assert game.pos[0, 1, 0] == 30.0 and game.pos[0, 1, 1] == 40.0 and game.tagged[0, 1]
    act(game, NOOP, NOOP)
    assert not game.tagged[0, 1]


def test_an_agent_reset_on_the_scrimmage_line_is_on_its_side_for_both_teams():
    game = make([(80.0, 20.0), (80.0, 60.0)], [0.0, 0.0])
    assert game.on_side[0].all()
