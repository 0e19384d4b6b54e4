"""The engine and the heuristics against pyquaticus 2024 itself, step by step (tests/data/pyquaticus_traces).

Each trace is a headless 2v2 game recorded from the original (README in that folder). Replaying the
recorded actions must reproduce every agent's position (1e-4 m), heading (1e-3 deg), speed (1e-5 m/s),
tagged and has-flag state and the running scores at every step; where the players were heuristics,
our heuristics must choose the recorded action at every step (issue 6).
"""
from functools import lru_cache
from pathlib import Path

import pytest

from splash.ctf.policy import make_policy
from splash.ctf.reference import REFERENCE_CONFIG, load_trace, replay, replay_all

TRACES = Path(__file__).resolve().parents[1] / "data" / "pyquaticus_traces"

PLAYERS = {
    "heasy_vs_heasy": ["heuristic:easy"] * 4,
    "heasy_vs_atteasy_defeasy": ["heuristic:easy"] * 2 + ["attacker:easy", "defender:easy"],
    "atteasy_vs_defeasy": ["attacker:easy"] * 2 + ["defender:easy"] * 2,
    "hhard_vs_heasy": ["heuristic:hard"] * 2 + ["heuristic:easy"] * 2,
}
FINAL = {  # README: final blue:red captures / tags / grabs
    "heasy_vs_heasy": (0, 0, 0, 0, 0, 0), "heasy_vs_atteasy_defeasy": (2, 1, 4, 3, 3, 1),
    "atteasy_vs_defeasy": (2, 0, 4, 3, 2, 0), "hhard_vs_heasy": (4, 0, 4, 3, 6, 2),
    "random_actions": (0, 0, 12, 13, 2, 2),
}


@lru_cache(maxsize=None)
def trace(name):
    return load_trace(str(TRACES / f"{name}.csv.gz"))


def _policies(name):
    return [make_policy(spec, REFERENCE_CONFIG, i, 1, 0) for i, spec in enumerate(PLAYERS[name])]


@pytest.mark.parametrize("name", sorted(FINAL))
def test_trace_file_holds_the_readme_game(name):
    t = trace(name)
    assert t.steps == 6000 and t.state["time"][-1] == pytest.approx(600.0)
    assert tuple(t.scores[-1]) == FINAL[name]


def test_recorded_actions_reproduce_every_trace_to_the_end():
    """All five traces in one batch (one game each): every agent's state at every one of the
    6000 steps, and the running scores."""
    names = sorted(FINAL)
    found = replay_all([trace(n) for n in names])
    assert [f"{n}: {f}" for n, f in zip(names, found) if f is not None] == []


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(PLAYERS))
def test_heuristics_choose_the_recorded_actions(name):
    """Our heuristics, fed the engine's observations, pick pyquaticus's action at every step, and
    the game they play is pyquaticus's to the end."""
    found = replay(trace(name), _policies(name))
    assert found is None, str(found)
