"""`splash reward sweep`: grid, executors, resume, summary. The end-to-end tests run real (tiny)
experiments: on the process pool, killed midway and resumed, then on a local Ray with 2 CPUs; both
must give the same results for the same seeds."""
import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from click.testing import CliRunner

from splash.cli import main
from splash.reward import sweep as sw

TINY = ["--games", "3", "--unseen-games", "1", "--max-time", "12", "--methods", "splash,drex"]


def test_seeds_and_grid():
    assert sw.parse_seeds("0-3,7,2") == [0, 1, 2, 3, 7]
    with pytest.raises(ValueError, match="'x'"):
        sw.parse_seeds("0,x")
    with pytest.raises(ValueError, match="backwards"):
        sw.parse_seeds("5-2")
    specs = sw.expand("small", [0, 1], ["splash"], ["heuristic:easy", "heuristic:hard"], [2, 3], ["splash2024"])
    assert len(specs) == 8 and len({s.name for s in specs}) == 8 and len({s.condition for s in specs}) == 4
    with pytest.raises(ValueError, match="unknown"):
        sw.expand("small", [0], ["nope"], ["heuristic:easy"], [2], ["splash2024"])


def test_interval_is_the_student_t_interval():
    v = sw.interval([0.1, 0.3, 0.2, float("nan")])
    assert v["n"] == 3 and math.isclose(v["mean"], 0.2) and math.isclose(v["std"], 0.1)
    half = 4.302652729911275 * 0.1 / math.sqrt(3)          # t(0.975, 2)
    assert np.allclose(v["ci95"], [0.2 - half, 0.2 + half])
    assert sw.interval([0.5])["std"] is None and sw.interval([])["mean"] is None


def test_pool_executor_reports_a_failed_job_and_runs_the_others():
    got = {k: (res, err) for k, res, err in sw.PoolExecutor(2).run(math.sqrt, [(4.0,), (-1.0,), (9.0,)])}
    assert got[0] == (2.0, None) and got[2] == (3.0, None)
    assert got[1][0] is None and "ValueError: math domain error" in got[1][1]


def test_summary_tables_and_plot_from_results(tmp_path):
    specs = sw.expand("small", [0, 1, 2], ["splash", "drex"], ["heuristic:easy"], [2], ["splash2024"])
    def split(k):
        return {"pearson": 0.1 * k, "spearman": 0.2, "kendall": 0.3 + 0.1 * k, "pair_accuracy": 0.6, "n": 5}

    results = {s.name: {"metrics": {m: {"validation": split(s.seed), "unseen": split(s.seed),
                                         "event_sign_accuracy": 0.5, "score_diff_correlation": 0.4}
                                     for m in ("splash", "drex")}} for s in specs[:2]}
    summary = sw.summarize(specs, results, {specs[2].name: "ValueError: boom\ntrace"})
    c = summary["conditions"][specs[0].condition]
    assert c["seeds"] == [0, 1] and c["failed"] == {"2": "ValueError: boom"}
    k = c["metrics"]["splash"]["validation"]["kendall"]
    assert k["n"] == 2 and math.isclose(k["mean"], 0.35) and k["ci95"][0] < 0.35 < k["ci95"][1]
    assert "demos" not in c["metrics"]["splash"]
    md = sw.summary_markdown(summary)
    assert "seed 2 FAILED: ValueError: boom" in md and "| splash | validation |" in md
    sw.kendall_plot(str(tmp_path / "k.png"), summary)
    assert (tmp_path / "k.png").stat().st_size > 1000


def test_bad_grid_is_a_usage_error(tmp_path):
    r = CliRunner().invoke(main, ["reward", "sweep", "--seeds", "0", "--team-size", "4", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "team sizes are 1, 2 or 3" in r.output
    r = CliRunner().invoke(main, ["reward", "sweep", "--seeds", "0", "--profile", "x", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "unknown ['x']" in r.output


def _results(out) -> dict:
    """Per run: metrics (NaN-safe text; NaN at this size: no captures in 12 s games), every model's
    SHA-256 (the real check: same weights) and the rollouts' summaries."""
    got = {}
    for name in sorted(os.listdir(os.path.join(out, "runs"))):
        with open(os.path.join(out, "runs", name, "done.json")) as f:
            done = json.load(f)
        with open(os.path.join(out, "runs", name, "training.json")) as f:
            shas = {m: h["sha256"] for m, h in json.load(f).items()}
        with open(os.path.join(out, "runs", name, "rollouts", "rollouts.json")) as f:
            rollouts = json.load(f)["bins"]
        got[name] = (json.dumps(done["metrics"], sort_keys=True), shas, rollouts)
    return got


@pytest.mark.slow
def test_pool_sweep_killed_midway_resumes_and_ray_gives_the_same_results(tmp_path):
    ray = pytest.importorskip("ray")
    import psutil

    pool_out, ray_out = str(tmp_path / "pool"), str(tmp_path / "ray")
    args = ["reward", "sweep", "--seeds", "0-1", *TINY, "--demo-games", "2"]
    # 1. one worker, so seed 1 runs after seed 0; kill the whole sweep once seed 0 is done
    proc = subprocess.Popen([sys.executable, "-m", "splash.cli", *args, "--workers", "1", "--out", pool_out],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    first = os.path.join(pool_out, "runs", "small_splash2024_2v2_heuristic-easy_s0", "done.json")
    second = os.path.join(pool_out, "runs", "small_splash2024_2v2_heuristic-easy_s1")
    try:
        deadline = time.time() + 300
        while not os.path.exists(first) and proc.poll() is None and time.time() < deadline:
            time.sleep(0.02)
        assert os.path.exists(first), "the first run did not finish"
        # seed 1 is next on the one worker: kill as soon as its folder exists (it is under way); a tiny
        # run takes seconds on an idle machine, so a fixed sleep here could let it finish first
        deadline = time.time() + 5
        while not os.path.isdir(second) and proc.poll() is None and time.time() < deadline:
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert not os.path.exists(os.path.join(second, "done.json"))
    kept = os.stat(first).st_mtime_ns
    # 2. resume: seed 0 skipped (untouched), seed 1 run again from scratch
    r = CliRunner().invoke(main, [*args, "--workers", "2", "--out", pool_out, "--json"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.output[r.output.index("{"):])
    assert summary["skipped"] == 1 and summary["ran"] == 1 and summary["finished"] == 2
    assert os.stat(first).st_mtime_ns == kept
    assert summary["conditions"]["small_splash2024_2v2_heuristic-easy"]["seeds"] == [0, 1]
    for f in ("summary.md", "summary.json", "kendall_tau.png"):
        assert os.path.getsize(os.path.join(pool_out, f)) > 0
    # 3. the same sweep on a local Ray started here (2 CPUs, loopback, no dashboard), same demonstrations
    before = {p.pid for p in psutil.Process().children(recursive=True)}   # e.g. multiprocessing's resource tracker
    sw.init_local_ray(num_cpus=2)
    assert ray.util.get_node_ip_address() == "127.0.0.1"
    try:
        r = CliRunner().invoke(main, [*args, "--demos", os.path.join(pool_out, "demos", "splash2024_2v2"),
                                      "--ray", "auto", "--out", ray_out])
        assert r.exit_code == 0, r.output
        assert ray.is_initialized()                       # the sweep used the test's Ray and left it alone
    finally:
        ray.shutdown()
    assert _results(ray_out) == _results(pool_out)
    def left():                                           # no raylet, GCS or worker outlives the shutdown
        return [p for p in psutil.Process().children(recursive=True) if p.pid not in before]

    deadline = time.time() + 30
    while left() and time.time() < deadline:
        time.sleep(0.5)
    assert not left()
