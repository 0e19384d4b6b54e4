"""What pLogger does to a real game's log, and what the events table makes of it (issue 22).

The managers' counts survive a missing first TAG_RESULT_<V> line (the tag still shows in
TAGGED_<V>, TAG_RESULT_VERBOSE and VIEW_COMMS_PULSE), repeated lines, and `tagged=none` results;
a policy app that goes silent while the boat is deployed is an intervention."""
import shutil

from tests.field.test_bad_logs import _alog, _events


def _copy(small_game, tmp_path):
    dest = tmp_path / "game"
    shutil.copytree(small_game, dest)
    return dest


def _drop(path, *needles):
    lines = path.read_bytes().split(b"\n")
    kept = [line for line in lines if not any(n in line for n in needles)]
    assert len(lines) - len(kept) >= len(needles)
    path.write_bytes(b"\n".join(kept))


def _tags(out):
    return [(round(e["time"], 2), e["role"], e["detail"]) for e in out["events"] if e["kind"] == "tag"]


FIRST_TAG = b"event=7,src=blue_two,team=blue,tagged=red_two"


def test_a_missing_tag_result_is_still_a_tag_by_its_tagger(small_game, tmp_path):
    root = _copy(small_game, tmp_path)
    _drop(_alog(root, "shoreside"), FIRST_TAG)
    out, _ = _events(root)
    assert out["tags"] == {"blue": 8, "red": 10} and out["boundary_tags"] == {"blue": 0, "red": 0}
    first = _tags(out)[0]
    assert first[:2] == (75.73, "blue_two") and "from TAG_RESULT_VERBOSE" in first[2]


def test_without_the_verbose_line_the_comms_pulse_names_the_tagger(small_game, tmp_path):
    root = _copy(small_game, tmp_path)
    _drop(_alog(root, "shoreside"), FIRST_TAG, b"event=7,src=blue_two,ranges=red_two")
    out, _ = _events(root)
    assert out["tags"] == {"blue": 8, "red": 10}
    assert _tags(out)[0][1] == "blue_two" and "VIEW_COMMS_PULSE" in _tags(out)[0][2]
    # with no trace of a requester it is the tag manager's own (boundary) tag of red_two
    _drop(_alog(root, "shoreside"), b"label=blue_two2red_two,fill_color=white,time=17971659880.69")
    out, _ = _events(root)
    assert out["tags"] == {"blue": 7, "red": 10} and out["boundary_tags"] == {"blue": 0, "red": 1}


def test_repeated_lines_count_once_and_tagged_none_is_no_tag(small_game, tmp_path):
    root = _copy(small_game, tmp_path)
    shore = _alog(root, "shoreside")
    lines = shore.read_bytes().split(b"\n")
    results = [line for line in lines if b"TAG_RESULT_" in line and b"VERBOSE" not in line]
    assert sum(b"tagged=none" in line for line in results) > 100  # thousands of requests, 18 tags
    shore.write_bytes(b"\n".join(lines + results + [line for line in lines if b"HAS_FLAG_" in line]))
    out, _ = _events(root)
    assert (out["tags"], out["grabs"], out["captures"]) == ({"blue": 8, "red": 10}, {"blue": 3, "red": 2},
                                                            {"blue": 2, "red": 0})


def _policy_lines(times, app="pSplashAgent"):
    return [b"%.5f        POLICY_STATUS        %s state=acting,policy=heuristic:hard " % (t, app.encode())
            for t in times]


def test_a_killed_or_silent_policy_is_an_intervention(small_game, tmp_path):
    root = _copy(small_game, tmp_path)
    kirk = _alog(root, "blue_one")
    lines = kirk.read_bytes().rstrip(b"\n").split(b"\n")
    # blue_one's policy: silent 300-320 s (uProcessWatch notices), then killed at 500 s for good
    times = [t + 0.5 for t in range(60, 300)] + [t + 0.5 for t in range(320, 500)]
    lines += _policy_lines(times) + [b"305.00000       PROC_WATCH_EVENT     uProcessWatch   Process [pSplashAgent] "
                                     b"is missing. "]
    kirk.write_bytes(b"\n".join(lines) + b"\n")
    out, _ = _events(root)
    silent = [e for e in out["events"] if e["kind"] == "intervention" and "silent" in e["detail"]]
    assert len(silent) == 2, silent
    first, last = silent
    assert first["role"] == last["role"] == "blue_one"
    assert round(last["time"] - first["time"], 3) == 200.0  # 299.5 and 499.5 on blue_one's clock
    assert "silent for 21.0 s" in first["detail"] and "Process [pSplashAgent] is missing." in first["detail"]
    assert "the last" in last["detail"]
    assert out["interventions"] == {"blue": 2, "red": 0}


def test_relay_pulses_and_off_field_tags_are_not_request_tags(small_game, tmp_path):
    """uFldNodeComms draws its node-report relays as VIEW_COMMS_PULSE <from>2<to> too (a real-stack
    game showed it), and a boundary tag posts ONFIELD_<V>=false in its tick: neither is a tag by a player."""
    root = _copy(small_game, tmp_path)
    shore = _alog(root, "shoreside")
    _drop(shore, FIRST_TAG, b"event=7,src=blue_two,ranges=red_two",
          b"label=blue_two2red_two,fill_color=white,time=17971659880.69")
    with open(shore, "ab") as f:
        f.write(b"75.72700        VIEW_COMMS_PULSE     uFldNodeComms   sx=1,sy=2,tx=3,ty=4,beam_width=5,ptype=nrep,"
                b"label=blue_two2red_two,fill_color=orange \n")
    out, _ = _events(root)
    assert out["tags"] == {"blue": 7, "red": 10} and out["boundary_tags"] == {"blue": 0, "red": 1}
    # a verbose line naming the target, but the tag manager also says it went off the field: boundary
    root2 = _copy(small_game, tmp_path / "b")
    shore2 = _alog(root2, "shoreside")
    _drop(shore2, FIRST_TAG)
    with open(shore2, "ab") as f:
        f.write(b"75.72633        ONFIELD_RED_TWO      uFldTagManager  false \n")
    out, _ = _events(root2)
    assert out["tags"] == {"blue": 7, "red": 10} and out["boundary_tags"] == {"blue": 0, "red": 1}
