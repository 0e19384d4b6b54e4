"""The engine and the heuristics against pyquaticus 2024 itself, step by step (tests/data/pyquaticus_traces).

Each trace is a headless 2v2 game recorded from the original (README in that folder). Replaying the
recorded actions must reproduce every agent's position (1e-4 m), heading (1e-3 deg), speed (1e-5 m/s),
tagged and has-flag state and the running scores at every step; where the players were heuristics,
our heuristics must choose the recorded action at every step. Where the engine does not yet match,
the full-trace test is a strict xfail that names the measured first divergence (issue 6), and the
prefix before it is still checked.
"""
from functools import lru_cache
from pathlib import Path

import pytest

from splash.ctf.policy import make_policy
from splash.ctf.reference import REFERENCE_CONFIG, load_trace, replay

TRACES = Path(__file__).resolve().parents[1] / "data" / "pyquaticus_traces"

PLAYERS = {
    "heasy_vs_heasy": ["heuristic:easy"] * 4,
    "heasy_vs_atteasy_defeasy": ["heuristic:easy"] * 2 + ["attacker:easy", "defender:easy"],
    "atteasy_vs_defeasy": ["attacker:easy"] * 2 + ["defender:easy"] * 2,
    "hhard_vs_heasy": ["heuristic:hard"] * 2 + ["heuristic:easy"] * 2,
}
# first step at which the engine leaves the trace today (issue 6 is open for these)
DIVERGES_AT = {"heasy_vs_atteasy_defeasy": 191, "atteasy_vs_defeasy": 191, "hhard_vs_heasy": 332,
               "random_actions": 25}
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


def _full(name):
    if name in DIVERGES_AT:
        return pytest.param(name, marks=pytest.mark.xfail(
            strict=True, reason=f"engine leaves the pyquaticus trace at step {DIVERGES_AT[name]} (issue 6)"))
    return name


@pytest.mark.parametrize("name", sorted(FINAL))
def test_trace_file_holds_the_readme_game(name):
    t = trace(name)
    assert t.steps == 6000 and t.state["time"][-1] == pytest.approx(600.0)
    assert tuple(t.scores[-1]) == FINAL[name]


@pytest.mark.parametrize("name", [_full(n) for n in sorted(FINAL)])
def test_recorded_actions_reproduce_the_whole_trace(name):
    found = replay(trace(name))
    assert found is None, f"{name}: {found}"


@pytest.mark.parametrize("name", sorted(DIVERGES_AT))
def test_engine_matches_the_trace_up_to_the_known_divergence(name):
    """Ratchet, not a goal: the engine must keep matching at least as far as it does today."""
    found = replay(trace(name))
    assert found is not None and found.step >= DIVERGES_AT[name], f"{name}: {found}"


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(PLAYERS))
def test_heuristics_choose_the_recorded_actions(name):
    """Our heuristics, fed the engine's observations, pick pyquaticus's action at every step for as
    long as the engine's state matches (to the end of the mirror; to the known state divergence in
    the other games, where the first difference found is a state field, never an action)."""
    found = replay(trace(name), _policies(name))
    if name in DIVERGES_AT:
        assert found is not None and found.step >= DIVERGES_AT[name]
        assert not any(f.startswith("action") for f in found.fields), str(found)
    else:
        assert found is None, str(found)
