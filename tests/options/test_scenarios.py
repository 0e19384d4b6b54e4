"""Each option does what its name says, shown on small batches of scenario games (splash.md §2).

Blue agent 0 runs the option under test; the other agents are idle (noop) and parked out of the
way unless the scenario needs an opponent, which then runs a reference heuristic.
"""
import numpy as np
import pytest

from splash.ctf import CTFConfig, CTFGame
from splash.ctf.actions import action_map, joint_actions
from splash.ctf.match import run_match
from splash.ctf.policy import make_policy
from splash.options.geometry import FLANK_LANE

CFG = CTFConfig()
PARK_BLUE, PARK_RED = (155.0, 75.0), (5.0, 5.0)     # far corners, out of everyone's way


def play(specs, pos, steps, cfg=CFG, heading=(-90.0, -90.0, 90.0, 90.0)):
    """Step len(pos) games with one policy spec per agent; history of pos/tagged/has_flag/captures/grabs."""
    pos = np.asarray(pos, dtype=float)
    game = CTFGame(cfg, n_games=len(pos), seed=0)
    game.reset(pos=pos, heading=np.broadcast_to(heading, pos.shape[:2]))
    policies = [make_policy(spec, cfg, agent, len(pos), 0) for agent, spec in enumerate(specs)]
    table = action_map(cfg)
    hist = {name: [] for name in ("pos", "tagged", "has_flag", "captures", "grabs")}
    for _ in range(steps):
        raw = game.observe(normalized=False)
        game.step(joint_actions(table, [p.act(raw[:, i]) for i, p in enumerate(policies)]))
        for name in hist:
            hist[name].append(np.array(getattr(game, name)))
    return {name: np.stack(v) for name, v in hist.items()}


def first(mask):
    """First step index where ``mask`` (steps, games) holds, per game; -1 where it never does."""
    return np.where(mask.any(0), mask.argmax(0), -1)


def _lone_attacker_starts(n=4):
    ys = np.linspace(15.0, 65.0, n)
    return [[(120.0, y), PARK_BLUE, PARK_RED, (5.0, 75.0)] for y in ys]


@pytest.mark.parametrize("option", ["attack", "flank"])
def test_attacker_grabs_an_undefended_flag_and_brings_it_home(option):
    h = play([f"option:{option}", "noop", "noop", "noop"], _lone_attacker_starts(), 1500)
    grab, capture = first(h["has_flag"][:, :, 0]), first(h["captures"][:, :, 0] > 0)
    assert (grab >= 0).all() and (capture > grab).all()
    assert not h["tagged"][:, :, 0].any()
    if option == "flank":   # on the way in it keeps to the lane along the nearer side wall
        x, y = h["pos"][..., 0, 0], h["pos"][..., 0, 1]
        for g in range(x.shape[1]):
            before = np.arange(len(x)) < grab[g]
            deep = before & (x[:, g] > 35.0) & (x[:, g] < 65.0)
            assert deep.any()
            assert np.minimum(y[deep, g], 80.0 - y[deep, g]).max() <= FLANK_LANE + 4.0


def _chased_starts(n, gap, seed, behind=False):
    """Blue agent 0 deep on red's side, a red agent ``gap`` m away in a random direction (``behind``:
    within ±80° of due west of it, i.e. not between it and the scrimmage line)."""
    rng = np.random.default_rng(seed)
    starts = []
    for _ in range(n):
        b = np.array([rng.uniform(50.0, 70.0), rng.uniform(20.0, 60.0)])
        a = rng.uniform(-1.4, 1.4) if behind else rng.uniform(0.0, 2.0 * np.pi)
        r = np.clip(b - gap * np.array([np.cos(a), np.sin(a)]), [5.0, 5.0], [75.0, 75.0])
        starts.append([tuple(b), PARK_BLUE, tuple(r), PARK_RED])
    return starts


def test_retreat_crosses_back_and_is_never_tagged():
    # chased from behind or the side while cruising along the line (heading north)
    starts = _chased_starts(20, 22.0, seed=1, behind=True)
    heading = (0.0, -90.0, 90.0, 90.0)
    h = play(["option:retreat", "noop", "defender:hard", "noop"], starts, 300, heading=heading)
    assert not h["tagged"][:, :, 0].any()
    assert (h["pos"][-1, :, 0, 0] >= CFG.scrimmage_x).all()
    idle = play(["noop", "noop", "defender:hard", "noop"], starts, 300, heading=heading)
    assert (first(idle["tagged"][:, :, 0]) >= 0).sum() >= 15      # the chaser is a real threat


def test_avoid_keeps_its_distance_from_a_chaser():
    starts = _chased_starts(12, 25.0, seed=2)
    steps = 500
    tagged = {}
    for option in ("avoid", "noop"):
        h = play([f"option:{option}", "noop", "defender:hard", "noop"], starts, steps)
        t = first(h["tagged"][:, :, 0])
        tagged[option] = np.where(t < 0, steps, t)
    assert tagged["avoid"].min() >= 150                      # nobody caught in its first 15 s
    assert np.median(tagged["avoid"]) >= 3 * np.median(tagged["noop"])


def test_tagger_closes_on_and_tags_an_intruder_before_it_grabs():
    rng = np.random.default_rng(3)
    starts = [[(120.0, rng.uniform(10, 70)), PARK_BLUE, (rng.uniform(85, 100), rng.uniform(10, 70)), PARK_RED]
              for _ in range(8)]
    results = {}
    for option in ("tag", "noop"):
        h = play([f"option:{option}", "noop", "attacker:hard", "noop"], starts, 450)
        tag, grab = first(h["tagged"][:, :, 2]), first(h["grabs"][:, :, 1] > 0)
        results[option] = (tag >= 0) & ((grab < 0) | (tag < grab))
    assert results["tag"].all() and not results["noop"].any()


@pytest.mark.slow
def test_guard_keeps_an_attacker_from_the_flag_far_more_often_than_noop():
    cfg = CTFConfig(max_time=90.0, varied_start=True)
    grabbed = {}
    for option in ("guard", "noop"):
        result = run_match(cfg, [f"option:{option}", "noop"], ["attacker:hard", "noop"], n_games=30, seed=0)
        grabbed[option] = int((result.grabs[:, 1] > 0).sum())
    assert grabbed["guard"] <= 1 and grabbed["noop"] >= 15


def _carrier_behind_a_runner(n=6):
    """Blue agent 0 holds red's flag at x = 40 heading east (home); red agent 2 stands 20-24 m ahead
    on its path, off by at most 4 m to either side, and runs the same way at half speed
    (attacker:easy heads for the blue flag at (140, 40)): the carrier catches up with it."""
    ys = np.linspace(36.0, 44.0, n)
    return [[(40.0, y), PARK_BLUE, (40.0 + 20.0 + k % 3 * 2.0, 40.0 + (k % 2 * 2 - 1) * 2.0), PARK_RED]
            for k, y in enumerate(ys)]


def _carry_home(option, steps=400):
    starts = np.asarray(_carrier_behind_a_runner(), dtype=float)
    game = CTFGame(CFG, n_games=len(starts), seed=0)
    game.reset(pos=starts, heading=np.broadcast_to((90.0, -90.0, 90.0, 90.0), starts.shape[:2]))
    game.has_flag[:, 0] = True            # the carrier has just grabbed red's flag
    game.flag_taken[:, 1] = True
    game.flag_pos[:, 1] = starts[:, 0]
    policies = [make_policy(s, CFG, a, len(starts), 0)
                for a, s in enumerate([f"option:{option}", "noop", "attacker:easy", "noop"])]
    table = action_map(CFG)
    tagged = np.zeros(len(starts), dtype=bool)
    for _ in range(steps):
        raw = game.observe(normalized=False)
        game.step(joint_actions(table, [p.act(raw[:, i]) for i, p in enumerate(policies)]))
        tagged |= game.tagged[:, 0]
    return tagged, game.captures[:, 0]


@pytest.mark.parametrize("option", ["retreat", "attack"])
def test_carrier_goes_around_a_tagger_ahead(option, monkeypatch):
    tagged, captures = _carry_home(option)
    assert not tagged.any() and (captures == 1).all()
    # without the way around (PASS_RANGE 0) the same carriers run the tagger down from behind
    monkeypatch.setattr("splash.options.geometry.PASS_RANGE", 0.0)
    tagged, captures = _carry_home(option)
    assert tagged.sum() >= 4 and (captures == 0).sum() >= 4
