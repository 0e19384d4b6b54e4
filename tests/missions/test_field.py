"""The field frame: real fields map rigidly onto the simulator's, and a MOOS game state gives the
simulator's own observation vector (axis-aligned and rotated fields)."""
from types import SimpleNamespace

import numpy as np
import pytest

from moos_missions.missions.field import (FIELDS, Field, FieldError, Player, role_sort_key, slot_order,
                                          team_of)
from moos_missions.moos.mission import MissionFile
from splash.ctf import CTFGame
from splash.ctf.observation import compute_obs
from tests.data import REAL_CTF_GAME

ROTATED_AND_ALIGNED = ["popolopen", "charles-2025", "wp-2025", "jervis-2023", "sim"]


def _random_state(cfg, rng, n_games=64):
    """Sim-frame states anywhere in and a little around the field, every flag/tag combination."""
    w, h = cfg.world_size
    A = cfg.n_agents
    pos = np.stack([rng.uniform(-3, w + 3, (n_games, A)), rng.uniform(-3, h + 3, (n_games, A))], -1)
    pos[0, 0] = (w / 2, h / 2)                      # on the scrimmage line
    heading = rng.uniform(-180, 180, (n_games, A))
    team = cfg.team_of
    return SimpleNamespace(
        pos=pos, heading=heading, has_flag=rng.random((n_games, A)) < 0.3,
        on_side=np.where(team == 0, pos[..., 0] >= w / 2, pos[..., 0] <= w / 2),
        tagged=rng.random((n_games, A)) < 0.3, cooldown=rng.uniform(0, cfg.tag_cooldown, (n_games, A)),
        captures=rng.integers(0, 3, (n_games, 2)))


@pytest.mark.parametrize("name", ROTATED_AND_ALIGNED)
def test_observation_equals_the_simulators_for_the_same_state(name):
    field = FIELDS[name]()
    cfg = field.sim_config(team_size=2)
    state = _random_state(cfg, np.random.default_rng(1))
    mx, my = field.to_moos(state.pos[..., 0], state.pos[..., 1])
    got = field.observe(cfg, np.stack([mx, my], -1), field.heading_to_moos(state.heading),
                        state.tagged, state.has_flag, state.cooldown, state.captures)
    want = compute_obs(cfg, state)
    assert got.shape == want.shape == (64, 4, 41)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", ["charles-2025", "wp-2025"])
def test_a_running_simulated_game_seen_through_a_rotated_field(name):
    """Game states of the engine itself (after steps of heuristic play), 3v3 as well as 2v2."""
    from splash.ctf.policy import make_policy
    field = FIELDS[name]()
    for team_size in (2, 3):
        cfg = field.sim_config(team_size=team_size)
        game = CTFGame(cfg, n_games=8, seed=3)
        game.reset(random_init=True)
        pols = [make_policy("heuristic:hard", cfg, a, 8, 0) for a in range(cfg.n_agents)]
        for _ in range(40):
            raw = game.observe(normalized=False)
            game.step(np.stack([p.act(raw[:, a]) for a, p in enumerate(pols)], 1))
        mx, my = field.to_moos(game.pos[..., 0], game.pos[..., 1])
        # the engine's on_side is the pre-move side; the field recomputes it from the position
        state = SimpleNamespace(pos=game.pos, heading=game.heading, has_flag=game.has_flag,
                                tagged=game.tagged, cooldown=game.cooldown, captures=game.captures,
                                on_side=np.where(cfg.team_of == 0, game.pos[..., 0] >= 80, game.pos[..., 0] <= 80))
        got = field.observe(cfg, np.stack([mx, my], -1), field.heading_to_moos(game.heading),
                            game.tagged, game.has_flag, game.cooldown, game.captures)
        np.testing.assert_allclose(got, compute_obs(cfg, state), rtol=0, atol=1e-9)


def test_reset_state_matches_game_observe():
    field = FIELDS["popolopen"]()
    cfg = field.sim_config()
    game = CTFGame(cfg, n_games=1, seed=0)
    players = []
    for a, name in enumerate(["blue_one", "blue_two", "red_one", "red_two"]):
        x, y = field.to_moos(*game.pos[0, a])
        players.append(Player(name, float(x), float(y), float(field.heading_to_moos(game.heading[0, a])),
                              cooldown=float(game.cooldown[0, a])))
    obs, names = field.observe_players(cfg, players[::-1], {"blue": 0, "red": 0})
    assert names == ["blue_one", "blue_two", "red_one", "red_two"]
    np.testing.assert_allclose(obs, game.observe(normalized=False)[0], atol=1e-9)


def test_genop_fields_match_the_published_numbers():
    charles = FIELDS["charles-2025"]()
    assert charles.red_zone == ((60, 10), (93.81, -62.5), (21.31, -96.31), (-12.5, -23.81))
    assert charles.blue_zone == ((-12.5, -23.81), (21.31, -96.31), (-51.2, -130.12), (-85.01, -57.62))
    np.testing.assert_allclose(charles.red_flag, (58.78, -34.70), atol=0.011)   # B.6 says 58.77, A.4.1 58.78
    np.testing.assert_allclose(charles.blue_flag, (-49.98, -85.42), atol=0.011)
    wp = FIELDS["wp-2025"]()
    assert wp.red_zone == ((205, 220), (280.18, 192.64), (252.82, 117.46), (177.64, 144.82))
    np.testing.assert_allclose(wp.red_flag, (235.75, 187.53), atol=0.011)
    np.testing.assert_allclose(wp.blue_flag, (194.71, 74.76), atol=0.011)
    for field in (charles, wp):
        assert field.size == (160.0, 80.0)


@pytest.mark.parametrize("name", ROTATED_AND_ALIGNED)
def test_frames_round_trip_and_flags_land_on_the_sim_homes(name):
    field = FIELDS[name]()
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-500, 500, 100), rng.uniform(-500, 500, 100)
    np.testing.assert_allclose(field.to_moos(*field.to_sim(x, y)), (x, y), atol=1e-9)
    h = rng.uniform(0, 360, 100)
    back = field.heading_to_moos(field.heading_to_sim(h))
    assert ((back >= 0) & (back < 360)).all()
    np.testing.assert_allclose(np.cos(np.radians(back - h)), 1.0, atol=1e-12)
    np.testing.assert_allclose(field.to_sim(*field.red_flag), (20, 40), atol=0.02)
    np.testing.assert_allclose(field.to_sim(*field.blue_flag), (140, 40), atol=0.02)
    assert field.boundary_distance(*field.flag_home("red")) == pytest.approx(20, abs=0.02)


def test_axis_aligned_field_with_blue_on_the_left_is_a_half_turn():
    field = FIELDS["popolopen"]()
    assert field.rotation == -180.0
    np.testing.assert_allclose(field.to_sim(100.0, 10.0), (60.0, 70.0))
    assert field.heading_to_sim(90.0) == -90.0        # east, toward the red end = the sim's west
    assert field.heading_to_moos(-90.0) == 90.0
    assert FIELDS["sim"]().rotation == 0.0


def test_rotated_headings():
    charles = FIELDS["charles-2025"]()
    # compass 245 runs from the red (NW) end to the blue end: the sim's +x, heading 90
    assert float(charles.heading_to_sim(245.0)) == pytest.approx(90.0, abs=0.01)
    assert float(charles.heading_to_moos(0.0)) == pytest.approx(155.0, abs=0.01)


def test_field_from_the_real_shoreside_mission():
    moos = next((REAL_CTF_GAME).glob("C001_LOG_SHORESIDE_*/*._moos"))
    field = Field.from_mission(MissionFile.read(moos))
    ref = FIELDS["popolopen"]()
    assert field.size == ref.size and field.rotation == ref.rotation
    np.testing.assert_allclose(field.to_sim(140, 40), (20, 40))
    np.testing.assert_allclose(field.to_sim(20, 40), (140, 40))


def test_field_from_a_config_block():
    text = ("ProcessConfig = pSplashAgent\n{\n  red_zone = pts={80,0:80,80:160,80:160,0}\n"
            "  blue_zone = pts={ 0,0 : 0,80 : 80,80 : 80,0 }\n  red_flag = x=140,y=40\n  blue_flag = 20,40\n}\n"
            "ProcessConfig = A\n{\n field = charles-2025\n}\nProcessConfig = B\n{\n field_nw = 205,220\n"
            " field_ang = 200\n}\nProcessConfig = C\n{\n field = mars\n}\nProcessConfig = D\n{\n red_zone = 1,2\n}\n")
    mission = MissionFile.read(text)
    assert Field.from_config(mission.process_config("pSplashAgent")).rotation == -180.0
    assert Field.from_config(mission.process_config("A")).red_zone == FIELDS["charles-2025"]().red_zone
    assert Field.from_config(mission.process_config("B")).red_zone == FIELDS["wp-2025"]().red_zone
    with pytest.raises(FieldError, match="field = mars is not one of"):
        Field.from_config(mission.process_config("C"))
    with pytest.raises(FieldError, match="missing blue_zone, red_flag, blue_flag"):
        Field.from_config(mission.process_config("D"))


def test_fields_the_simulator_cannot_play_are_refused_by_name():
    # the 2024 MIT field (field.md A.4.1) is not a rectangle
    with pytest.raises(FieldError, match="not half of a"):
        Field([(-15, -17), (56, 16), (82, -56), (17, -83)], [(-83, -49), (-15, -17), (17, -83), (-53, -114)],
              (50, -24), (-58, -71), name="mit-2024")
    with pytest.raises(FieldError, match="share exactly one edge"):
        Field([(0, 0), (80, 0), (80, 80), (0, 80)], [(90, 0), (170, 0), (170, 80), (90, 80)], (20, 40), (150, 40))
    with pytest.raises(FieldError, match="red flag .* from the simulator's flag home"):
        Field([(0, 0), (80, 0), (80, 80), (0, 80)], [(80, 0), (160, 0), (160, 80), (80, 80)], (30, 40), (140, 40))
    with pytest.raises(FieldError, match="4 finite corners"):
        Field([(0, 0), (80, 0), (80, 80)], [(80, 0), (160, 0), (160, 80), (80, 80)], (20, 40), (140, 40))


def test_policy_config_of_another_field_size_is_refused():
    field = FIELDS["sim"]()
    cfg = field.sim_config().__class__(world_size=(100.0, 50.0))
    with pytest.raises(ValueError, match="policy's field is 100 x 50"):
        field.observe(cfg, np.zeros((4, 2)), np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4), [0, 0])


def test_names_teams_and_slot_order():
    assert slot_order(["red_two", "blue_three", "red_one", "blue_two", "blue_one", "red_three"]) == \
        ["blue_one", "blue_two", "blue_three", "red_one", "red_two", "red_three"]
    assert team_of("BLUE_ONE") == "blue" and team_of("red_2") == "red"
    assert role_sort_key("red_2") < role_sort_key("red_10")
    with pytest.raises(ValueError, match="must contain 'blue' or 'red'"):
        team_of("abe")
    field = FIELDS["sim"]()
    with pytest.raises(ValueError, match="3 blue and 1 red players"):
        field.observe_players(field.sim_config(), [Player(n, 0, 0, 0) for n in
                                                   ("blue_one", "blue_two", "blue_three", "red_one")], {})
