"""`splash reward sweep`: grid, executors, resume, summary. The end-to-end tests run real (tiny)
experiments: on the process pool, killed midway and resumed; and games long enough to score on the
pool and on a local Ray with 2 CPUs (the runs and their rollout shards Ray tasks): both must give
the same trajectories, models and metrics for the same seeds."""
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
from splash.ctf.config import CTFConfig
from splash.executors import PoolExecutor, RayExecutor, init_local_ray
from splash.options import OPTIONS
from splash.reward import sweep as sw
from splash.rollouts import BinSpec, run_rollouts
from splash.runtime import obs_layout, save_model
from splash.trajectory import load_trajectories

TINY = ["--games", "3", "--unseen-games", "1", "--max-time", "12", "--methods", "splash,drex"]
# a capture takes ~100 s (1.5 m/s over the 160 m field): 150 s games against heuristic:hard score
# (eta -1..0 in these seeds), so the metrics are finite; 1v1 halves the cost; 2 shards a run
SCORING = ["--games", "3", "--unseen-games", "2", "--max-time", "150", "--methods", "splash,drex",
           "--opponents", "heuristic:hard", "--team-size", "1", "--rollout-workers", "2", "--demo-games", "3"]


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
    got = {k: (res, err) for k, res, err in PoolExecutor(2).run(math.sqrt, [(4.0,), (-1.0,), (9.0,)])}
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


def _ray_processes(ray) -> list:
    """This process's descendants that are Ray's (GCS, raylet, workers, agents)."""
    import psutil

    root = os.path.dirname(ray.__file__)
    out = []
    for p in psutil.Process().children(recursive=True):
        try:
            if p.name().startswith(("ray::", "gcs_server", "raylet")) or root in " ".join(p.cmdline()):
                out.append(p)
        except psutil.Error:                              # gone meanwhile
            pass
    return out


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray for the module's tests (2 CPUs, loopback, no dashboard); after it, no Ray
    process may be left."""
    ray = pytest.importorskip("ray")
    pytest.importorskip("psutil")
    init_local_ray(num_cpus=2)
    try:
        assert ray.util.get_node_ip_address() == "127.0.0.1"
        yield ray
    finally:
        ray.shutdown()
        deadline = time.time() + 30
        while _ray_processes(ray) and time.time() < deadline:
            time.sleep(0.5)
        assert not _ray_processes(ray)


def _trajectory_files(folder, root=None) -> dict:
    """Every trajectory file of a folder as (meta, arrays as bytes) per trajectory: files of the same
    trajectories compare equal (the .npz bytes themselves carry the zip's write time). ``root`` (the
    sweep folder, in the policy spec of a run's own BC file) is cut from the meta."""
    out = {}
    for name in sorted(os.listdir(folder)):
        if name.endswith(".npz"):
            out[name] = [(json.dumps(t.meta, sort_keys=True).replace(root or "\0", "OUT"), t.obs.tobytes(), t.raw_obs.tobytes(),
                          t.option.tobytes(), t.action.tobytes(), t.time.tobytes())
                         for t in load_trajectories(os.path.join(folder, name))]
    return out


def test_rollout_shards_on_ray_give_the_pool_s_trajectories(tmp_path, local_ray):
    cfg = CTFConfig(max_time=10.0)
    rng = np.random.default_rng(0)
    policy = str(tmp_path / "options.npz")              # a BC policy file: the shards get its bytes
    save_model(policy, "options_policy", [(rng.standard_normal((cfg.obs_dim, 8)), np.zeros(8)),
                                          (rng.standard_normal((8, len(OPTIONS))), np.zeros(len(OPTIONS)))],
               ["tanh"], obs_layout(cfg), {"options": list(OPTIONS)})
    bins = [BinSpec("0.50", 0.5, 2, "train", None), BinSpec("noop", None, 2, "train", None),
            BinSpec("0.00", 0.0, 1, "unseen", None)]
    args = (cfg, f"bc:{policy}", ["heuristic:easy"] * 2, bins)
    pool = run_rollouts(*args, str(tmp_path / "pool"), seed=3, workers=2, progress=False)
    on_ray = run_rollouts(*args, str(tmp_path / "ray"), seed=3, workers=2, progress=False,
                          executor=RayExecutor("auto"))
    assert on_ray == pool
    got = _trajectory_files(tmp_path / "ray")
    assert set(got) == {"0.50.npz", "0.50.fine.npz", "noop.npz", "noop.fine.npz", "0.00.npz"}
    assert got == _trajectory_files(tmp_path / "pool")
    t = load_trajectories(str(tmp_path / "ray" / "0.50.npz"))[0]
    assert t.meta["policy"] == f"bc:{policy}" and t.meta["red"] == ["heuristic:easy"] * 2   # not the shard's copy


def test_a_failed_rollout_shard_is_an_error_naming_it(tmp_path):
    bins = [BinSpec("0.50", 0.5, 1, "train", -5)]            # eta <= -5 never happens: the bin cannot fill
    with pytest.raises(RuntimeError, match=r"rollout shard 1 of 1 \(bins 0.50\) failed on process pool.*"
                                           r"fewer than the asked rollouts"):
        run_rollouts(CTFConfig(max_time=0.5), "option:attack", ["heuristic:easy"] * 2, bins, str(tmp_path),
                     workers=1, progress=False)
    assert not os.listdir(tmp_path)


def _results(out) -> dict:
    """Per run: metrics, every model's SHA-256 (same weights), the rollouts' summaries and trajectories."""
    got = {}
    for name in sorted(os.listdir(os.path.join(out, "runs"))):
        folder = os.path.join(out, "runs", name)
        with open(os.path.join(folder, "done.json")) as f:
            done = json.load(f)
        with open(os.path.join(folder, "training.json")) as f:
            shas = {m: h["sha256"] for m, h in json.load(f).items()}
        with open(os.path.join(folder, "rollouts", "rollouts.json")) as f:
            rollouts = json.load(f)["bins"]
        got[name] = (json.dumps(done["metrics"], sort_keys=True), shas, rollouts,
                     _trajectory_files(os.path.join(folder, "rollouts"), out))
    return got


@pytest.mark.slow
def test_pool_sweep_killed_midway_resumes(tmp_path):
    out = str(tmp_path / "pool")
    args = ["reward", "sweep", "--seeds", "0-1", *TINY, "--demo-games", "2"]
    # 1. one worker, so seed 1 runs after seed 0; kill the whole sweep once seed 0 is done
    proc = subprocess.Popen([sys.executable, "-m", "splash.cli", *args, "--workers", "1", "--out", out],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    first = os.path.join(out, "runs", "small_splash2024_2v2_heuristic-easy_s0", "done.json")
    second = os.path.join(out, "runs", "small_splash2024_2v2_heuristic-easy_s1")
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
    r = CliRunner().invoke(main, [*args, "--workers", "2", "--out", out, "--json"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.output[r.output.index("{"):])
    assert summary["skipped"] == 1 and summary["ran"] == 1 and summary["finished"] == 2
    assert os.stat(first).st_mtime_ns == kept
    assert summary["conditions"]["small_splash2024_2v2_heuristic-easy"]["seeds"] == [0, 1]
    for f in ("summary.md", "summary.json", "kendall_tau.png"):
        assert os.path.getsize(os.path.join(out, f)) > 0


@pytest.mark.slow
def test_sweep_on_ray_with_rollout_shards_as_tasks_gives_the_pool_s_results(tmp_path, local_ray):
    pool_out, ray_out = str(tmp_path / "pool"), str(tmp_path / "ray")
    args = ["reward", "sweep", "--seeds", "0-1", *SCORING]
    r = CliRunner().invoke(main, [*args, "--workers", "2", "--out", pool_out])
    assert r.exit_code == 0, r.output
    # the same sweep on the test's Ray: 2 runs, each waiting for its 2 shard tasks, on 2 CPUs
    r = CliRunner().invoke(main, [*args, "--demos", os.path.join(pool_out, "demos", "splash2024_1v1"),
                                  "--ray", "auto", "--out", ray_out, "--json"])
    assert r.exit_code == 0, r.output
    assert local_ray.is_initialized()                     # the sweep used the test's Ray and left it alone
    pool = _results(pool_out)
    assert _results(ray_out) == pool
    for name, (metrics, *_) in pool.items():              # games that score: finite metrics to compare
        m = json.loads(metrics)
        for method in ("splash", "drex"):
            for split in ("validation", "unseen"):
                assert math.isfinite(m[method][split]["kendall"]), (name, method, split)
            assert math.isfinite(m[method]["event_sign_accuracy"]), (name, method)
    summary = json.loads(r.output[r.output.index("{"):])
    k = summary["conditions"]["small_splash2024_1v1_heuristic-hard"]["metrics"]["splash"]["validation"]["kendall"]
    assert k["n"] == 2 and k["ci95"][0] <= k["mean"] <= k["ci95"][1]
