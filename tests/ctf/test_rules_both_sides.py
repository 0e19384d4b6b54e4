"""The rules of ctf.md §1 played from both sides and beyond 2v2, against values worked out by hand.

test_rules.py pins each rule mostly from blue's side in 2v2, where a rule applied to the wrong team or
the wrong index (a transposed distance matrix, an agent tagged twice, a team's own score counted for
the other) can pass unnoticed. Here every scenario is written once for the acting team "us" and run
twice: as blue, and as red in the field mirrored about the scrimmage line (x -> W - x, heading -> -h,
blue home (140, 40) <-> red home (20, 40)). Expected ids, teams and positions are mirrored the same
way; none is taken from the engine's own output. Agents at rest given NOOP stay exactly where they are;
one "at cruise" was reset with speed 1.5 m/s and keeps 0.15 m per step on the straight action.
"""
from typing import List, Sequence, Tuple

import numpy as np
import pytest

from splash.ctf import NOOP, CTFConfig, CTFGame

STRAIGHT = 4
W = 160.0
SIDES = ("blue", "red")
PARK_US, PARK_THEM = (150.0, 10.0), (10.0, 70.0)   # far from everything, each on its own side (blue view)


class Scene:
    """A game seen as blue ("us" = blue) or mirrored so that "us" = red. Positions/headings are given
    and read in blue's view; ``us(k)``/``them(k)`` are the agent ids of each team's k-th agent."""

    def __init__(self, side: str, ours: Sequence[Tuple[float, float]], theirs: Sequence[Tuple[float, float]],
                 speed_ours: Sequence[float] = (), heading_ours: Sequence[float] = (), **cfg) -> None:
        assert len(ours) == len(theirs)
        self.side, self.n = side, len(ours)
        n = self.n
        heading_ours = list(heading_ours) + [0.0] * (n - len(heading_ours))
        speed_ours = list(speed_ours) + [0.0] * (n - len(speed_ours))
        pos = [self.xy(p) for p in ours] + [self.xy(p) for p in theirs]
        heading = [self.h(h) for h in heading_ours] + [0.0] * n
        speed = speed_ours + [0.0] * n
        if side == "red":   # red's block comes second in the engine's agent order
            pos, heading, speed = pos[n:] + pos[:n], heading[n:] + heading[:n], speed[n:] + speed[:n]
        self.game = CTFGame(CTFConfig(team_size=n, **cfg))
        self.game.reset(pos=[pos], heading=[heading], speed=[speed])

    def xy(self, p: Tuple[float, float]) -> Tuple[float, float]:
        return (p[0], p[1]) if self.side == "blue" else (W - p[0], p[1])

    def h(self, heading: float) -> float:
        return heading if self.side == "blue" else -heading

    @property
    def t_us(self) -> int:
        return 0 if self.side == "blue" else 1

    def us(self, k: int) -> int:
        return k if self.side == "blue" else self.n + k

    def them(self, k: int) -> int:
        return self.n + k if self.side == "blue" else k

    def pair(self, ours: int, theirs: int) -> List[int]:
        """A per-team count (blue, red) from our and their count."""
        return [ours, theirs] if self.side == "blue" else [theirs, ours]

    def step(self, ours: Sequence[int] = (), n_steps: int = 1) -> None:
        ours = list(ours) + [NOOP] * (self.n - len(ours))
        actions = ours + [NOOP] * self.n if self.side == "blue" else [NOOP] * self.n + ours
        for _ in range(n_steps):
            self.game.step(np.array([actions], dtype=np.int64))

    def give_flag(self, agent: int) -> None:
        """Agent ``agent`` holds the opponent's flag (placed on it)."""
        g = self.game
        flag = 1 - int(agent >= self.n)
        g.has_flag[0, agent] = g.flag_taken[0, flag] = True
        g.flag_pos[0, flag] = g.pos[0, agent]

    def made(self) -> List[int]:
        return list(self.game.made_tag[0])


def _made(scene: Scene, tagger_to_target: dict) -> List[int]:
    made = [-1] * (2 * scene.n)
    for tagger, target in tagger_to_target.items():
        made[tagger] = target
    return made


# ---- tags ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("side", SIDES)
def test_a_tagger_tags_the_opponent_in_its_half_with_the_matching_distance(side):
    # our second agent guards 4 m from their first agent, which is in our half; our first agent and
    # their second are parked far away. The tagger reads its own row of the distance matrix: with
    # the rows of the other team it would see our first agent's (empty) neighbourhood instead.
    s = Scene(side, [PARK_US, (100.0, 40.0)], [(104.0, 40.0), PARK_THEM])
    s.step()
    assert s.made() == _made(s, {s.us(1): s.them(0)})
    assert list(s.game.tags[0]) == s.pair(1, 0)
    assert s.game.tagged[0, s.them(0)] and s.game.tagged[0].sum() == 1
    assert s.game.cooldown[0, s.us(1)] == 0.0 and s.game.cooldown[0, s.us(0)] == 30.0


@pytest.mark.parametrize("side", SIDES)
def test_only_an_on_side_tagger_tags_and_only_an_off_side_target(side):
    # 6 m apart, each in its own half (x = 79 is their half): nobody can be tagged
    s = Scene(side, [(85.0, 40.0)], [(79.0, 40.0)])
    s.step()
    assert not s.game.tagged.any() and list(s.game.tags[0]) == [0, 0]
    # both in their half: we are off our side and cannot tag, they are on theirs and tag us
    s = Scene(side, [(79.0, 40.0)], [(75.0, 40.0)])
    s.step()
    assert s.made() == _made(s, {s.them(0): s.us(0)})
    assert list(s.game.tags[0]) == s.pair(0, 1)


@pytest.mark.parametrize("side", SIDES)
def test_a_tagged_agent_is_not_tagged_again_on_later_steps(side):
    # both our agents within 10 m of their agent 0 in our half: the first tags it, the second must
    # not re-tag it while it is tagged and driving home (still well inside its 10 m)
    s = Scene(side, [(95.0, 40.0), (105.0, 40.0)], [(100.0, 40.0), PARK_THEM])
    s.step()
    assert s.made() == _made(s, {s.us(0): s.them(0)})
    for _ in range(5):
        s.step()
        assert s.made() == [-1] * 4
        assert list(s.game.tags[0]) == s.pair(1, 0)
        assert s.game.tagged[0, s.them(0)]
    assert s.game.cooldown[0, s.us(1)] == 30.0
    assert np.hypot(*(s.game.pos[0, s.them(0)] - s.game.pos[0, s.us(1)])) < 7.0


@pytest.mark.parametrize("side", SIDES)
def test_three_taggers_on_one_target_in_3v3(side):
    ours = [(100.0, 40.0), (100.0, 44.0), (100.0, 36.0)]
    s = Scene(side, ours, [(104.0, 40.0), (10.0, 10.0), (10.0, 70.0)])
    s.step()
    assert s.made() == _made(s, {s.us(0): s.them(0)})           # the first tagger in id order
    assert list(s.game.tags[0]) == s.pair(1, 0)
    np.testing.assert_array_equal(s.game.cooldown[0, [s.us(0), s.us(1), s.us(2)]], [0.0, 30.0, 30.0])
    s.step(n_steps=3)
    assert list(s.game.tags[0]) == s.pair(1, 0)                # nobody re-tags the tagged target


@pytest.mark.parametrize("side", SIDES)
def test_one_tagger_with_three_targets_in_3v3_tags_the_first_id_not_the_nearest(side):
    # their agents 8, 1 and 2 m from our only active tagger; ours 1 and 2 parked in our half
    theirs = [(108.0, 40.0), (101.0, 40.0), (100.0, 42.0)]
    s = Scene(side, [(100.0, 40.0), (150.0, 10.0), (150.0, 70.0)], theirs)
    s.step()
    assert s.made() == _made(s, {s.us(0): s.them(0)})
    assert [bool(s.game.tagged[0, s.them(k)]) for k in range(3)] == [True, False, False]
    s.step(n_steps=3)                                              # recharging: no further tags
    assert list(s.game.tags[0]) == s.pair(1, 0) and s.game.tagged[0].sum() == 1


@pytest.mark.parametrize("side", SIDES)
def test_3v3_greedy_resolution_over_an_uneven_distance_matrix(side):
    # on the line y = 40 (blue view): ours at x = 100, 95, 113; theirs at 104, 109.5, 121.
    # distances < 10 m: us0 - them0 (4), them1 (9.5); us1 - them0 (9); us2 - them0 (9), them1 (3.5),
    # them2 (8). In id order: us0 takes them0; us1 has nobody left; us2 takes them1 (them0 taken).
    s = Scene(side, [(100.0, 40.0), (95.0, 40.0), (113.0, 40.0)], [(104.0, 40.0), (109.5, 40.0), (121.0, 40.0)])
    s.step()
    assert s.made() == _made(s, {s.us(0): s.them(0), s.us(2): s.them(1)})
    assert list(s.game.tags[0]) == s.pair(2, 0)
    assert not s.game.tagged[0, s.them(2)] and s.game.cooldown[0, s.us(1)] == 30.0


def test_both_teams_tag_in_the_same_step_in_3v3():
    # blue 1 tags red 4 in blue's half; red 5 tags blue 2 in red's half; the others are parked
    pos = [(150.0, 10.0), (100.0, 40.0), (60.0, 20.0), (10.0, 10.0), (106.0, 40.0), (55.0, 20.0)]
    game = CTFGame(CTFConfig(team_size=3))
    game.reset(pos=[pos], heading=[[0.0] * 6])
    game.step(np.full((1, 6), NOOP))
    assert list(game.made_tag[0]) == [-1, 4, -1, -1, -1, 2]
    assert list(game.tags[0]) == [1, 1]
    assert list(game.tagged[0]) == [False, False, True, False, True, False]


@pytest.mark.parametrize("side", SIDES)
def test_a_tagged_carrier_drops_the_flag_home(side):
    # their agent 0 carries our flag in our half, 6 m from our agent 0
    s = Scene(side, [(100.0, 40.0), PARK_US], [(106.0, 40.0), PARK_THEM])
    s.give_flag(s.them(0))
    s.step()
    g, ours = s.game, s.t_us
    assert g.tagged[0, s.them(0)] and not g.has_flag.any() and not g.flag_taken.any()
    np.testing.assert_allclose(g.flag_pos[0, ours], s.xy((140.0, 40.0)))
    # a tagged agent cannot grab: back next to our flag home it still does not pick it up
    g.pos[0, s.them(0)] = g.prev_pos[0, s.them(0)] = s.xy((133.0, 40.0))
    s.step()
    assert not g.has_flag.any() and list(g.grabs[0]) == [0, 0]


# ---- walls ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("side", SIDES)
@pytest.mark.parametrize("wall_tag", [False, True])
def test_a_wall_hit_counts_as_an_opponent_tag_and_drops_the_flag(side, wall_tag):
    # our agent 1 carries their flag south in their half at cruise from y = 2.05; the south margin is y = 2: it is
    # out of bounds (pre-move y = 1.90) on the second step and bounces back to y = 2.05
    s = Scene(side, [PARK_US, (60.0, 2.05)], [PARK_THEM, (10.0, 40.0)], speed_ours=[0.0, 1.5],
              heading_ours=[0.0, 180.0], tag_on_wall_collision=wall_tag)
    s.give_flag(s.us(1))
    s.step([NOOP, STRAIGHT])
    g = s.game
    assert g.pos[0, s.us(1), 1] == pytest.approx(1.90) and not g.oob.any() and g.has_flag[0, s.us(1)]
    s.step([NOOP, STRAIGHT])
    assert list(np.nonzero(g.oob[0])[0]) == [s.us(1)]
    np.testing.assert_allclose(g.pos[0, s.us(1)], s.xy((60.0, 2.05)))
    assert g.speed[0, s.us(1)] == 0.0 and g.heading[0, s.us(1)] == 0.0
    assert list(g.tags[0]) == s.pair(0, 1)               # a tag for the other team
    assert not g.has_flag.any() and not g.flag_taken.any()
    np.testing.assert_allclose(g.flag_pos[0, 1 - s.t_us], s.xy((20.0, 40.0)))
    assert list(np.nonzero(g.tagged[0])[0]) == ([s.us(1)] if wall_tag else [])


# ---- grabs ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("side", SIDES)
def test_grab_of_the_opponent_flag_strictly_inside_the_catch_radius(side):
    # their flag home is (20, 40) in blue view; x = 30 is exactly 10 m: no grab
    s = Scene(side, [(30.0, 40.0), PARK_US], [PARK_THEM, (10.0, 10.0)])
    s.step()
    assert not s.game.has_flag.any() and list(s.game.grabs[0]) == [0, 0]
    s = Scene(side, [(29.9, 40.0), PARK_US], [PARK_THEM, (10.0, 10.0)])
    s.step()
    g = s.game
    assert list(np.nonzero(g.has_flag[0])[0]) == [s.us(0)] and g.grabbed[0, s.us(0)]
    assert list(g.grabs[0]) == s.pair(1, 0)
    assert g.flag_taken[0, 1 - s.t_us] and not g.flag_taken[0, s.t_us]


@pytest.mark.parametrize("side", SIDES)
def test_grab_goes_to_the_first_untagged_agent_in_3v3(side):
    # all three of ours within 10 m of their flag (20, 40); our agent 0 is tagged, so agent 1 grabs
    s = Scene(side, [(25.0, 40.0), (28.0, 44.0), (22.0, 35.0)], [(10.0, 10.0), (10.0, 70.0), (60.0, 10.0)])
    s.game.tagged[0, s.us(0)] = True
    s.step()
    g = s.game
    assert list(np.nonzero(g.has_flag[0])[0]) == [s.us(1)]
    assert list(g.grabs[0]) == s.pair(1, 0)
    s.step(n_steps=2)                                     # the flag is taken: nobody else grabs it
    assert g.has_flag[0].sum() == 1 and list(g.grabs[0]) == s.pair(1, 0)


def test_both_teams_grab_in_the_same_step_in_3v3():
    pos = [(150.0, 10.0), (150.0, 70.0), (25.0, 40.0), (10.0, 10.0), (133.0, 40.0), (10.0, 70.0)]
    game = CTFGame(CTFConfig(team_size=3))
    game.reset(pos=[pos], heading=[[0.0] * 6])
    game.step(np.full((1, 6), NOOP))
    assert list(game.has_flag[0]) == [False, False, True, False, True, False]
    assert list(game.grabs[0]) == [1, 1] and game.flag_taken[0].all()
    game.step(np.full((1, 6), NOOP))          # the flags ride with their carriers from the next update
    np.testing.assert_allclose(game.flag_pos[0], [[133.0, 40.0], [25.0, 40.0]])
    assert list(game.grabs[0]) == [1, 1] and not game.captures.any()


# ---- captures -------------------------------------------------------------------------------------

@pytest.mark.parametrize("side", SIDES)
def test_a_carrier_captures_on_the_step_after_it_crosses_home(side):
    # our agent 2 (3v3) carries their flag east at cruise from x = 79.9 (their half)
    s = Scene(side, [PARK_US, (150.0, 70.0), (79.9, 40.0)], [PARK_THEM, (10.0, 10.0), (10.0, 40.0)],
              speed_ours=[0.0, 0.0, 1.5], heading_ours=[0.0, 0.0, 90.0])
    s.give_flag(s.us(2))
    s.step([NOOP, NOOP, STRAIGHT])
    g = s.game
    np.testing.assert_allclose(g.flag_pos[0, 1 - s.t_us], s.xy((80.05, 40.0)))   # carried along
    assert not g.captured.any() and list(g.captures[0]) == [0, 0]   # on-side decided at x = 79.9
    s.step([NOOP, NOOP, STRAIGHT])
    assert list(np.nonzero(g.captured[0])[0]) == [s.us(2)]
    assert list(g.captures[0]) == s.pair(1, 0)
    assert not g.has_flag.any() and not g.flag_taken.any()
    np.testing.assert_allclose(g.flag_pos[0, 1 - s.t_us], s.xy((20.0, 40.0)))


@pytest.mark.parametrize("side", SIDES)
def test_a_capture_ends_the_game_with_the_capturing_team_as_winner(side):
    s = Scene(side, [(100.0, 40.0)], [(10.0, 10.0)], max_score=1)
    s.give_flag(s.us(0))
    s.step()
    assert s.game.done[0] and s.game.winner[0] == s.t_us and list(s.game.captures[0]) == s.pair(1, 0)


# ---- untags ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("side", SIDES)
def test_a_tagged_agent_is_untagged_within_catch_radius_of_its_own_home(side):
    # our agent 2 (3v3), tagged, driven home east along y = 40 at cruise from x = 129.8; home (140, 40)
    s = Scene(side, [PARK_US, (150.0, 70.0), (129.8, 40.0)], [PARK_THEM, (10.0, 10.0), (40.0, 40.0)],
              speed_ours=[0.0, 0.0, 1.5], heading_ours=[0.0, 0.0, 90.0])
    g = s.game
    g.tagged[0, s.us(2)] = True
    g.tagged[0, s.them(2)] = True      # 20 m from its home (20, 40): stays tagged
    s.step()
    assert g.pos[0, s.us(2), 0] == pytest.approx(s.xy((129.95, 40.0))[0])     # 10.05 m from home
    assert g.tagged[0, s.us(2)]
    s.step()                                                                   # 9.90 m
    assert not g.tagged[0, s.us(2)] and g.tagged[0, s.them(2)]
    assert list(np.nonzero(g.tagged[0])[0]) == [s.them(2)]


@pytest.mark.parametrize("side", SIDES)
def test_near_the_opponent_home_is_no_untag(side):
    # a tagged agent 5 m from the opponent's flag home stays tagged (only its own home counts)
    s = Scene(side, [(25.0, 40.0)], [(10.0, 10.0)])
    s.game.tagged[0, s.us(0)] = True
    s.step()
    assert s.game.tagged[0, s.us(0)]
