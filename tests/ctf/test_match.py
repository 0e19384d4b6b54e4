"""Matches: policy specs per side, vectorized games that don't leak into each other, totals, traces."""
import json

import numpy as np
import pytest

from splash.ctf import CTFConfig
from splash.ctf.match import MatchResult, format_result, outcome, run_match, side_specs, team_policies
from splash.ctf.trace import FIELDS, Trace, trace_events


def test_one_spec_serves_the_whole_team():
    assert side_specs("heuristic:hard", 3) == ["heuristic:hard"] * 3


def test_specs_per_agent_are_kept_in_order():
    assert side_specs("attacker:easy, defender:easy", 2, "red") == ["attacker:easy", "defender:easy"]


@pytest.mark.parametrize("text, words", [
    ("attacker:easy,defender:easy,noop", ["red", "3 policies", "team of 2"]),
    ("attacker:easy,,noop", ["red", "empty policy entry"]),
])
def test_wrong_spec_lists_are_refused_with_the_side_named(text, words):
    with pytest.raises(ValueError) as err:
        side_specs(text, 2, "red")
    for word in words:
        assert word in str(err.value)


def test_unknown_policy_names_side_entry_and_agent():
    cfg = CTFConfig()
    with pytest.raises(ValueError) as err:
        team_policies(cfg, 1, ["attacker:easy", "defender:brutal"], 1, 0)
    msg = str(err.value)
    assert "red" in msg and "'defender:brutal'" in msg and "agent 3" in msg


def _short(max_time=40.0, **kw):
    return CTFConfig(max_time=max_time, **kw)


def test_summary_totals_and_table_means_by_hand():
    # three games: blue won at max_score, red won on time with more captures, a level draw
    cfg = CTFConfig(max_time=40.0, max_score=3)
    res = MatchResult(cfg, ("heuristic:hard",) * 2, ("attacker:easy", "defender:easy"), 7,
                      winner=outcome(np.array([0, -1, -1]), np.array([[3, 1], [0, 2], [1, 1]])),
                      captures=np.array([[3, 1], [0, 2], [1, 1]]), grabs=np.array([[4, 2], [1, 3], [2, 2]]),
                      tags=np.array([[0, 5], [2, 2], [1, 0]]), end_time=np.array([12.3, 40.0, 40.0]))
    summary = json.loads(json.dumps(res.summary()))
    assert (summary["games"], summary["wins"], summary["losses"], summary["draws"]) == (3, 1, 1, 1)
    assert {k: summary["blue"][k] for k in ("captures", "grabs", "tags")} == {"captures": 4, "grabs": 7, "tags": 3}
    assert {k: summary["red"][k] for k in ("captures", "grabs", "tags")} == {"captures": 4, "grabs": 7, "tags": 7}
    assert summary["red"]["policies"] == ["attacker:easy", "defender:easy"]
    assert summary["settings"]["seed"] == 7 and summary["settings"]["max_score"] == 3
    rows = format_result(res).splitlines()
    # blue: 1 win, captures 4/3, grabs 7/3, tags 3/3 per game; red: 1 win, 4/3, 7/3, 7/3
    assert rows[2].split()[:5] == ["blue", "1", "1.33", "2.33", "1.00"]
    assert rows[3].split()[:5] == ["red", "1", "1.33", "2.33", "2.33"]
    assert rows[4].split()[:2] == ["draws", "1"]


def test_a_short_match_ends_every_game_on_the_clock():
    res = run_match(_short(), ["heuristic:hard"] * 2, ["heuristic:medium"] * 2, n_games=6, seed=3)
    assert res.games == 6 and res.winner.shape == (6,)
    np.testing.assert_allclose(res.end_time, 40.0)
    assert (res.captures < 10).all()                    # nobody reached max_score in 40 s


def test_same_seed_same_match_other_seed_other_randomness():
    args = (_short(25.0), ["random"] * 2, ["heuristic:medium"] * 2)
    a = run_match(*args, n_games=4, seed=11)
    b = run_match(*args, n_games=4, seed=11)
    for key in ("captures", "grabs", "tags", "winner"):
        assert np.array_equal(getattr(a, key), getattr(b, key))
    a_tr = run_match(*args, n_games=2, seed=11, trace_game=0).trace
    c_tr = run_match(*args, n_games=2, seed=12, trace_game=0).trace
    assert not np.array_equal(a_tr.pos, c_tr.pos)


def test_games_of_a_batch_do_not_influence_each_other():
    # deterministic policies: every game of the batch must equal the same game played alone
    cfg = _short(60.0)
    blue, red = ["attacker:easy"] * 2, ["defender:easy"] * 2
    batch = run_match(cfg, blue, red, n_games=3, seed=0, trace_game=2)
    alone = run_match(cfg, blue, red, n_games=1, seed=0, trace_game=0)
    assert np.array_equal(batch.trace.pos, alone.trace.pos)
    assert np.array_equal(batch.captures[2], alone.captures[0])


def test_max_score_ends_a_game_early_and_the_trace_shows_it():
    # hard attackers steer round an idle red team: the first capture wins at max_score 1
    cfg = CTFConfig(max_time=200.0, max_score=1)
    res = run_match(cfg, ["attacker:hard"] * 2, ["noop"] * 2, n_games=2, seed=0, trace_game=1)
    assert res.wins == 2 and res.losses == 0
    assert np.array_equal(res.captures[:, 0], [1, 1])
    assert (res.end_time < 200.0).all()
    tr = res.trace
    end = tr.length(0)
    assert tr.done[end - 1, 0] and not tr.done[end - 2, 0]
    assert tr.time[end - 1, 0] == pytest.approx(res.end_time[1])
    kinds = [e["kind"] for e in trace_events(tr)]
    assert kinds.count("grab") == res.grabs[1, 0] and kinds.count("capture") == 1
    cap = [e for e in trace_events(tr) if e["kind"] == "capture"][0]
    grab = [e for e in trace_events(tr) if e["kind"] == "grab"][-1]
    assert cap["agent"] == grab["agent"] and cap["team"] == 0
    # the capture happens on crossing the scrimmage line (pre-move side, ctf.md §1.8)
    assert abs(cap["x"] - cfg.scrimmage_x) < 1.0


def test_bad_match_arguments_are_named():
    with pytest.raises(ValueError, match="n_games"):
        run_match(_short(), ["noop"] * 2, ["noop"] * 2, n_games=0)
    with pytest.raises(ValueError, match="trace_game"):
        run_match(_short(), ["noop"] * 2, ["noop"] * 2, n_games=2, trace_game=2)
    with pytest.raises(ValueError, match="CTFGame: seed"):
        run_match(_short(), ["random"] * 2, ["noop"] * 2, seed=-1)


# ---- trace files ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def trace():
    res = run_match(CTFConfig(max_time=30.0), ["heuristic:hard"] * 2, ["attacker:medium"] * 2,
                    n_games=2, seed=5, trace_game=0)
    return res.trace


def test_trace_has_one_snapshot_at_reset_and_one_per_step(trace):
    assert trace.n_steps == 301 and trace.n_games == 1
    assert trace.time[0, 0] == 0.0 and trace.time[-1, 0] == pytest.approx(30.0)
    assert trace.pos.shape == (301, 1, 4, 2)


def test_trace_file_round_trip_is_exact(tmp_path, trace):
    path = tmp_path / "game.npz"
    trace.save(str(path))
    back = Trace.load(str(path))
    assert back.config == trace.config
    for name in FIELDS:
        assert np.array_equal(back.arrays[name], trace.arrays[name]), name
    with np.load(path, allow_pickle=False) as data:   # plain arrays only
        assert all(data[k].dtype != object for k in data.files)


def test_trace_file_errors_name_file_and_field(tmp_path, trace):
    path = tmp_path / "bad.npz"
    arrays = dict(trace.arrays)
    arrays["pos"] = arrays["pos"][:, :, :3]
    meta = json.dumps({"trace_version": 1, "config": {"team_size": 2}})
    np.savez(path, meta=np.array(meta), games=trace.games, **arrays)
    with pytest.raises(ValueError) as err:
        Trace.load(str(path))
    assert str(path) in str(err.value) and "'pos'" in str(err.value)

    np.savez(path, meta=np.array(json.dumps({"trace_version": 99})), games=trace.games, **trace.arrays)
    with pytest.raises(ValueError, match="trace_version 99"):
        Trace.load(str(path))
    del arrays["done"]
    np.savez(path, meta=np.array(meta), games=trace.games, **arrays)
    with pytest.raises(ValueError, match="missing field"):
        Trace.load(str(path))
    np.savez(path, x=np.zeros(2))
    with pytest.raises(ValueError, match="not a trace file"):
        Trace.load(str(path))
    for meta, words in ((json.dumps([1, 2]), "expected a JSON object"),
                        (json.dumps({"trace_version": 1}), "field 'config'"),
                        (json.dumps({"trace_version": 1, "config": {"team_size": 0}}), "CTFConfig.team_size")):
        np.savez(path, meta=np.array(meta), games=trace.games, **trace.arrays)
        with pytest.raises(ValueError, match=words):
            Trace.load(str(path))
    np.savez(path, meta=np.array(json.dumps({"trace_version": 1, "config": {}})), games=np.arange(3),
             **trace.arrays)
    with pytest.raises(ValueError, match="'games'"):
        Trace.load(str(path))


def test_damaged_trace_files_are_named_not_tracebacks(tmp_path, trace):
    good = tmp_path / "good.npz"
    trace.save(str(good))
    data = good.read_bytes()
    cut, flipped, npy = tmp_path / "cut.npz", tmp_path / "flipped.npz", tmp_path / "one.npy"
    cut.write_bytes(data[: len(data) // 2])
    middle = len(data) // 3
    flipped.write_bytes(data[:middle] + bytes(b ^ 0xFF for b in data[middle:middle + 64]) + data[middle + 64:])
    np.save(npy, np.zeros(3))
    for path in (cut, flipped, npy):
        with pytest.raises(ValueError) as err:
            Trace.load(str(path))
        assert str(err.value).startswith(str(path)), err.value
    with pytest.raises(FileNotFoundError):
        Trace.load(str(tmp_path / "missing.npz"))


def test_trace_saves_to_exactly_the_path_given(tmp_path, trace):
    path = tmp_path / "new" / "folder" / "game.trace"      # no .npz appended, folders created
    trace.save(str(path))
    assert sorted(p.name for p in path.parent.iterdir()) == ["game.trace"]
    assert Trace.load(str(path)).n_steps == trace.n_steps


def test_outcome_goes_to_max_score_else_to_more_captures_else_draw():
    engine = np.array([0, 1, -1, -1, -1])
    captures = np.array([[10, 3], [2, 10], [2, 1], [0, 4], [5, 5]])
    assert outcome(engine, captures).tolist() == [0, 1, 0, 1, -1]
