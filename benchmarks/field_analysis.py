"""How long does a full field analysis take? (issue 11: the BENCHMARKS figures)

1. The real game in logs/real_ctf_game (five .alog.gz logs): ``splash field analyze`` end to end, in
   process, with a reward runtime file (a one-weight test reward, the same cost as any linear layer).
2. A generated 15-minute 6-vehicle (3v3) game: a simulated match (heron profile, heuristics) written
   as pLogger logs the way the newer game managers post it: a shoreside with NODE_REPORT and the
   per-recipient relays, TAGGED_<V>, HAS_FLAG_<V>, FLAG_SUMMARY, TAGGED_VEHICLES (4 Hz), TAG_RESULT_*,
   BLUE_SCORES/RED_SCORES, MISSION_HASH; six vehicles with NAV_* (5 Hz), DESIRED_* (4 Hz), RLA_*,
   SPLASH_OPTION, NODE_REPORT_LOCAL (2 Hz) and helm chatter up to the real logs' ~200 lines/s.

Prints wall and CPU seconds per stage (the machine is shared: CPU time is the steadier figure).
Run: ``.venv/bin/python benchmarks/field_analysis.py [--minutes 15] [--team-size 3] [--keep DIR]``.
"""
import argparse
import os
import shutil
import sys
import tempfile
import time
from typing import Dict, List, Tuple

import numpy as np

from field_tools.game import grid
from field_tools.report import write_analysis
from field_tools.scores import load_reward, score
from field_tools.cli import load_game
from moos_missions.missions import gamevars
from moos_missions.missions.field import FIELDS
from moos_missions.moos.alog import format_header, format_line
from splash.ctf.match import run_match

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from tests.field.conftest import has_flag_reward  # noqa: E402  (the tests' one-weight reward file)
NUMBERS = ("one", "two", "three", "four", "five")
LOGSTART = 17971659804.96039
MHASH = "261217-1200B-BENCH-GAME"


def _stage(times: Dict[str, Tuple[float, float]], name: str, fn, *args):  # noqa: ANN001, ANN202
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn(*args)
    times[name] = (time.perf_counter() - wall, time.process_time() - cpu)
    return out


def analyze(logdir: str, reward: str, out: str) -> Dict[str, Tuple[float, float]]:
    times: Dict[str, Tuple[float, float]] = {}
    model = load_reward(reward)
    game = _stage(times, "read + rebuild", lambda: load_game([logdir], quiet=True))
    frame = _stage(times, "10 Hz grid", grid, game)
    scores = _stage(times, "scores", score, game, frame, model, reward)
    _stage(times, "write (export, grid, trajectories, report)", write_analysis, game, frame, out, scores)
    times["total"] = (sum(v[0] for v in times.values()), sum(v[1] for v in times.values()))
    return times


def generate(folder: str, minutes: float, team_size: int, seed: int = 0) -> None:
    """A simulated game written as shoreside + vehicle pLogger logs (see the module docstring)."""
    field = FIELDS["popolopen"]()
    cfg = field.sim_config(team_size=team_size, profile="heron", max_time=60.0 * minutes, max_score=1000)
    result = run_match(cfg, ["heuristic:hard"] * team_size, ["heuristic:medium"] * team_size, seed=seed,
                       trace_game=0)
    trace = result.trace
    pos, heading = trace.pos[:, 0], trace.heading[:, 0]                    # (T, A, 2), (T, A)
    speed, tagged, has_flag = trace.speed[:, 0], trace.tagged[:, 0], trace.has_flag[:, 0]
    captures = trace.captures[:, 0]
    T, A = heading.shape
    t = 60.0 + np.arange(T) * cfg.step_dt                                   # deployed at 60 s
    x, y = field.to_moos(pos[..., 0], pos[..., 1])
    hdg = field.heading_to_moos(heading)
    names = [f"{'blue' if a < team_size else 'red'}_{NUMBERS[a % team_size]}" for a in range(A)]
    shore: List[Tuple[float, str, str, object]] = [(0.5, "MISSION_HASH", "pMissionHash", f"mhash={MHASH},utc=1797165980.76"),
                                                   (60.0, "DEPLOY_ALL", "uTimerScript", "true")]
    vehicles: Dict[str, List[Tuple[float, str, str, object]]] = {n: [(0.4, "MISSION_HASH", "pMissionHash",
                                                                     f"mhash={MHASH},utc=1797165980.76")]
                                                                 for n in names}
    flags = [gamevars.FlagSpec("red", *field.red_flag, None, 10.0, {"width": "3"}),
             gamevars.FlagSpec("blue", *field.blue_flag, None, 10.0, {"width": "3"})]
    for k in range(T):
        tk = float(t[k])
        if k % 5 == 0:   # node reports at 2 Hz, relayed to every other vehicle
            for a, n in enumerate(names):
                report = gamevars.format_node_report(n, float(x[k, a]), float(y[k, a]), float(speed[k, a]),
                                                     float(hdg[k, a]), group=n.split("_")[0],
                                                     mode="MODE@ACTIVE:CONTROLLED", time=LOGSTART + tk)
                shore.append((tk, "NODE_REPORT", "pNodeReporter", report))
                vehicles[n].append((tk, "NODE_REPORT_LOCAL", "pNodeReporter", report))
                for r in names:
                    if r != n:
                        shore.append((tk + 0.03, f"NODE_REPORT_{r.upper()}", "uFldNodeComms", report))
        if k % 2 == 0:   # NAV at 5 Hz
            for a, n in enumerate(names):
                for var, value in (("NAV_X", x[k, a]), ("NAV_Y", y[k, a]), ("NAV_HEADING", hdg[k, a]),
                                   ("NAV_SPEED", speed[k, a])):
                    vehicles[n].append((tk, var, "uSimMarineV22", float(value)))
        if k % 3 == 0:   # helm and policy at ~4 Hz, plus the chatter that makes real logs big
            for a, n in enumerate(names):
                v = vehicles[n]
                v += [(tk, "RLA_SPEED", "pSplashAgent", float(speed[k, a])),
                      (tk, "RLA_HEADING", "pSplashAgent", float(hdg[k, a])),
                      (tk, "SPLASH_OPTION", "pSplashAgent", "attack" if has_flag[k, a] else "guard"),
                      (tk, "DESIRED_SPEED", "pHelmIvP", float(speed[k, a])),
                      (tk, "DESIRED_HEADING", "pHelmIvP", float(hdg[k, a]))]
                v += [(tk, f"IVPHELM_CHATTER_{j}", "pHelmIvP", f"iter={k},bhv=waypt_{j},pwt=100,state=running")
                      for j in range(45)]
            shore.append((tk, "TAGGED_VEHICLES", "uFldTagManager",
                          ",".join(sorted(n for a, n in enumerate(names) if tagged[k, a]))))
        for a, n in enumerate(names):
            if k and tagged[k, a] != tagged[k - 1, a]:
                shore.append((tk, f"TAGGED_{n.upper()}", "uFldTagManager", "true" if tagged[k, a] else "false"))
                if tagged[k, a]:
                    opp = [b for b in range(A) if (b < team_size) != (a < team_size)]
                    tagger = names[min(opp, key=lambda b: np.hypot(*(pos[k, b] - pos[k, a])))]
                    shore.append((tk, f"TAG_RESULT_{tagger.upper()}", "uFldTagManager",
                                  f"event={k},src={tagger},team={tagger.split('_')[0]},tagged={n}"))
            if k and has_flag[k, a] != has_flag[k - 1, a]:
                shore.append((tk, f"HAS_FLAG_{n.upper()}", "uFldFlagManager", "true" if has_flag[k, a] else "false"))
                holder = {("red" if a < team_size else "blue"): n for a, n in enumerate(names) if has_flag[k, a]}
                shore.append((tk, "FLAG_SUMMARY", "uFldFlagManager", gamevars.format_flag_summary(
                    [f._replace(owner=holder.get(f.label)) for f in flags])))
        if k and (captures[k] != captures[k - 1]).any():
            shore.append((tk, "BLUE_SCORES", "uFldFlagManager", float(captures[k, 0])))
            shore.append((tk, "RED_SCORES", "uFldFlagManager", float(captures[k, 1])))
    _write(os.path.join(folder, "LOG_SHORESIDE_17_12_2026_____12_00_00"), shore, LOGSTART)
    for n in names:
        _write(os.path.join(folder, f"LOG_B{NUMBERS.index(n.split('_')[1])}{n[0].upper()}_{n.upper()}"
                                    "_17_12_2026_____12_00_01"), vehicles[n], LOGSTART + 1.0)
    shutil.copy(next(os.path.join(d, f) for d, _, fs in os.walk(os.path.join(ROOT, "logs", "real_ctf_game"))
                     for f in fs if f.endswith("._moos") and "SHORESIDE" in f),
                os.path.join(folder, "LOG_SHORESIDE_17_12_2026_____12_00_00", "LOG_SHORESIDE_17_12_2026_____12_00_00._moos"))


def _write(folder: str, rows: List[Tuple[float, str, str, object]], logstart: float) -> None:
    os.makedirs(folder, exist_ok=True)
    base = os.path.basename(folder)
    shift = LOGSTART - logstart
    rows.sort(key=lambda r: r[0])
    with open(os.path.join(folder, base + ".alog"), "w") as fh:
        fh.write(format_header(f"./logs/{base}/{base}.alog", logstart))
        fh.writelines(format_line(tr + shift, var, src, val) for tr, var, src, val in rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--minutes", type=float, default=15.0)
    parser.add_argument("--team-size", type=int, default=3)
    parser.add_argument("--keep", default=None, help="keep the generated logs and reports in this folder")
    args = parser.parse_args()
    work = args.keep or tempfile.mkdtemp(prefix="field_bench_")
    os.makedirs(work, exist_ok=True)
    try:
        real = analyze(os.path.join(ROOT, "logs", "real_ctf_game"), has_flag_reward(os.path.join(work, "r2.npz"), 2),
                       os.path.join(work, "real_report"))
        t = time.perf_counter()
        generate(os.path.join(work, "generated"), args.minutes, args.team_size)
        made = time.perf_counter() - t
        size = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(os.path.join(work, "generated"))
                   for f in fs if f.endswith(".alog"))
        gen = analyze(os.path.join(work, "generated"), has_flag_reward(os.path.join(work, f"r{args.team_size}.npz"),
                                                                   args.team_size), os.path.join(work, "gen_report"))
        print(f"real game (logs/real_ctf_game, 5 .alog.gz logs, 12 min):")
        for name, (wall, cpu) in real.items():
            print(f"  {name:<44} wall {wall:7.2f} s   cpu {cpu:7.2f} s")
        print(f"generated {args.minutes:g}-minute {2 * args.team_size}-vehicle game ({size / 1e6:.0f} MB of plain "
              f".alog, written in {made:.1f} s):")
        for name, (wall, cpu) in gen.items():
            print(f"  {name:<44} wall {wall:7.2f} s   cpu {cpu:7.2f} s")
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
