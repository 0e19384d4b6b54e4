"""The events of the real game agree with its README and shoreside_events.txt, line by line."""
import json

from field_tools.cli import field
from tests.data import REAL_CTF_GAME
from tests.field.conftest import reference_events
from tests.moos.test_alogscan import _runner

TOL = 0.006  # shoreside_events.txt prints times with 2 decimals


def _close(a, b):
    return abs(a - b) <= TOL


def _matches(ours, expected):
    """Every expected (time, key) has exactly one of ours at the same time and key, and vice versa."""
    left = list(ours)
    for t, key in expected:
        hit = [o for o in left if o[1] == key and _close(o[0], t)]
        assert len(hit) == 1, f"expected {key} at {t}, found {hit}"
        left.remove(hit[0])
    assert left == [], f"events not in shoreside_events.txt: {left}"


def _of(game, kind):
    return [e for e in game.events if e.kind == kind]


def test_tags_match_tag_results(real_game):
    expected = []
    for t, var, _, value in reference_events():
        if var.startswith("TAG_RESULT_") and "tagged=" in value:
            pairs = dict(p.split("=") for p in value.split(","))
            expected.append((t, (pairs["src"], pairs["tagged"])))
    assert len(expected) == 18
    ours = [(e.time, (e.role, e.detail.split(" tagged ")[1])) for e in _of(real_game, "tag")]
    _matches(ours, expected)
    assert _of(real_game, "boundary_tag") == []


def test_grabs_denials_and_captures(real_game):
    ref = reference_events()
    grabs = [(t, var[len("HAS_FLAG_"):].lower()) for t, var, _, v in ref if var.startswith("HAS_FLAG_") and v == "true"]
    assert len(grabs) == 5
    _matches([(e.time, e.role) for e in _of(real_game, "grab")], grabs)
    denied = [(t, "no one in range") for t, var, _, v in ref if var == "FLAG_GRAB_REPORT" and v.startswith("Nothing")]
    _matches([(e.time, e.detail.split(": ")[1]) for e in _of(real_game, "denied_grab")], denied)
    assert [e.role for e in _of(real_game, "denied_grab")] == ["blue_one"]  # the request just before it
    goals = [(t, "blue_one") for t, var, _, v in ref if var == "CTF_GOAL"]
    _matches([(e.time, e.role) for e in _of(real_game, "capture")], goals)
    assert [round(e.time) for e in _of(real_game, "capture")] == [478, 579]


def test_untags_and_flag_resets(real_game):
    ref = reference_events()
    untags, state = [], {}
    for t, var, _, v in ref:  # TAGGED_<V>=false really comes twice: one untag
        if var.startswith("TAGGED_"):
            role = var[len("TAGGED_"):].lower()
            if v == "false" and state.get(role):
                untags.append((t, role))
            state[role] = v == "true"
    _matches([(e.time, e.role) for e in _of(real_game, "untag")], untags)
    resets = [(t, (v.split("=")[1], src)) for t, var, src, v in ref if var == "FLAG_RESET"]
    _matches([(e.time, (e.role, e.detail.split(" by ")[1])) for e in _of(real_game, "flag_reset")], resets)


def test_states_follow_the_events(real_game):
    import numpy as np
    t = np.array([100.1, 104.0, 105.0, 478.0])
    assert real_game.has_flag.value_at("blue_two", t).tolist() == [True, True, False, False]
    assert real_game.tagged.value_at("red_two", np.array([75.0, 76.0, 104.0])).tolist() == [False, True, False]


def test_events_json_cli():
    result = _runner().invoke(field, ["events", str(REAL_CTF_GAME), "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert out["captures"] == {"blue": 2, "red": 0}
    assert sum(out["grabs"].values()) == 5 and out["grabs"] == {"blue": 3, "red": 2}
    assert out["tags"] == {"blue": 8, "red": 10}  # by the tagger's team
    assert out["boundary_tags"] == {"blue": 0, "red": 0} and out["denied_grabs"] == {"blue": 1, "red": 0}
    assert out["roles"] == {"red_one": "gus", "red_two": "luke", "blue_one": "kirk", "blue_two": "jing"}
    assert {"time", "kind", "role", "detail"} <= set(out["events"][0])
    assert result.stderr == ""
