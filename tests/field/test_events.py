"""The events of the real game agree with its README and shoreside_events.txt, line by line."""
import pytest

from tests.field.conftest import reference_events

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


class _E:
    def __init__(self, d):
        self.__dict__.update(d)


def _of(real, kind):
    return [_E(e) for e in real[0]["events"] if e["kind"] == kind]


def test_tags_match_tag_results(real_events):
    expected = []
    for t, var, _, value in reference_events():
        if var.startswith("TAG_RESULT_") and "tagged=" in value:
            pairs = dict(p.split("=") for p in value.split(","))
            expected.append((t, (pairs["src"], pairs["tagged"])))
    assert len(expected) == 18
    ours = [(e.time, (e.role, e.detail.split(" tagged ")[1])) for e in _of(real_events, "tag")]
    _matches(ours, expected)
    assert _of(real_events, "boundary_tag") == []


def test_grabs_denials_and_captures(real_events):
    ref = reference_events()
    grabs = [(t, var[len("HAS_FLAG_"):].lower()) for t, var, _, v in ref if var.startswith("HAS_FLAG_") and v == "true"]
    assert len(grabs) == 5
    _matches([(e.time, e.role) for e in _of(real_events, "grab")], grabs)
    denied = [(t, "no one in range") for t, var, _, v in ref if var == "FLAG_GRAB_REPORT" and v.startswith("Nothing")]
    _matches([(e.time, e.detail.split(": ")[1]) for e in _of(real_events, "denied_grab")], denied)
    assert [e.role for e in _of(real_events, "denied_grab")] == ["blue_one"]  # the request just before it
    goals = [(t, "blue_one") for t, var, _, v in ref if var == "CTF_GOAL"]
    _matches([(e.time, e.role) for e in _of(real_events, "capture")], goals)
    assert [round(e.time) for e in _of(real_events, "capture")] == [478, 579]


def test_untags_and_flag_resets(real_events):
    ref = reference_events()
    untags, state = [], {}
    for t, var, _, v in ref:  # TAGGED_<V>=false really comes twice: one untag
        if var.startswith("TAGGED_"):
            role = var[len("TAGGED_"):].lower()
            if v == "false" and state.get(role):
                untags.append((t, role))
            state[role] = v == "true"
    _matches([(e.time, e.role) for e in _of(real_events, "untag")], untags)
    resets = [(t, (v.split("=")[1], src)) for t, var, src, v in ref if var == "FLAG_RESET"]
    _matches([(e.time, (e.role, e.detail.split(" by ")[1])) for e in _of(real_events, "flag_reset")], resets)


def test_states_follow_the_events(small_rebuilt):
    import numpy as np
    t = np.array([100.1, 104.0, 105.0, 478.0])
    assert small_rebuilt.has_flag.value_at("blue_two", t).tolist() == [True, True, False, False]
    assert small_rebuilt.tagged.value_at("red_two", np.array([75.0, 76.0, 104.0])).tolist() == [False, True, False]


def test_events_json_cli(real_events):
    out, stderr = real_events
    assert out["captures"] == {"blue": 2, "red": 0}
    assert sum(out["grabs"].values()) == 5 and out["grabs"] == {"blue": 3, "red": 2}
    assert out["tags"] == {"blue": 8, "red": 10}  # by the tagger's team
    assert out["boundary_tags"] == {"blue": 0, "red": 0} and out["denied_grabs"] == {"blue": 1, "red": 0}
    assert out["roles"] == {"red_one": "gus", "red_two": "luke", "blue_one": "kirk", "blue_two": "jing"}
    assert {"time", "kind", "role", "detail"} <= set(out["events"][0])
    assert stderr == ""
    assert out["duration"] == pytest.approx(725.36 - 50.21, abs=0.05)  # first DEPLOY_ALL to the end
