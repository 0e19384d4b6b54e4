"""How fast do we read a big alog into typed columns? (issue 3: the alog read-speed figure)

Writes a synthetic pLogger alog (default 200 MB) in a temp dir with the mix a vehicle log has:
NAV_* doubles from uSimMarineV22, DESIRED_* from the helm with ``pHelmIvP:<iter>:<bhv>``
sources, NODE_REPORT_LOCAL strings with commas, helm BHV_IPF blobs, APPCAST with spaces, and
some duplicated, out-of-order lines as wildcard logging makes them. Then it reads it these ways
and prints MB/s and lines/s for each, with ratios against the baseline measured in this run:

* baseline: a naive per-line Python loop into the same typed columns;
* iter_records: our streaming record reader (one ALogRecord per line);
* read_columns: our numpy chunk reader (string values left as byte ranges until asked for);
* + all strings: read_columns, then every string value decoded (what the baseline builds);
* --compare FILE: another version of ``alog_columns.py`` (e.g. a copy of the previous one).

Goal: read_columns >= 80 MB/s, the speed of MOOS-IvP's C++ alogscan on this machine.
Run: ``.venv/bin/python benchmarks/alog_read.py [--mb 200] [--compare OLD_alog_columns.py]``.
"""
import argparse
import importlib.util
import os
import random
import tempfile
import time
from typing import Callable, Dict, List, Tuple

import numpy as np

from moos_missions.moos.alog import iter_records
from moos_missions.moos.alog_columns import read_columns

HEADER = (
    "%" * 59 + "\n"
    "%% LOG FILE:       ./logs/BENCH_1_1_2026_____00_00_00/BENCH_1_1_2026_____00_00_00.alog\n"
    "%% FILE OPENED ON  Thu Jan  1 00:00:00 1970\n"
    "%% LOGSTART           17971659820.11429\n" + "%" * 59 + "\n"
)


def _line(t: float, var: str, src: str, value: str) -> str:
    return f"{t:<15.5f} {var:<20} {src:<15} {value}\n"


def _double(x: float) -> str:
    return f"{x:<12.5f} "


def write_alog(path: str, target_mb: float, seed: int = 0) -> int:
    """Write about ``target_mb`` MB of alog; returns the number of data lines."""
    rng = random.Random(seed)
    target = int(target_mb * 1e6)
    written, lines, t, it = len(HEADER), 0, 0.0, 0
    ipf = "waypt_survey,1,13,3:0,359,360,0:0,50,51,{" + ",".join(str(rng.randint(0, 99)) for _ in range(120)) + "}"
    with open(path, "w") as out:
        out.write(HEADER)
        while written < target:
            block: List[str] = []
            x, y = rng.uniform(0, 160), rng.uniform(0, 80)
            for _ in range(4):  # 4 Hz navigation
                t += 0.25
                for var in ("NAV_X", "NAV_Y", "NAV_HEADING", "NAV_SPEED", "NAV_DEPTH"):
                    block.append(_line(t, var, "uSimMarineV22", _double(rng.uniform(-200, 360))))
                it += 1
                helm = f"pHelmIvP:{it}:waypt_survey"
                block.append(_line(t, "DESIRED_HEADING", "pHelmIvP", _double(rng.uniform(0, 360))))
                block.append(_line(t, "DESIRED_SPEED", "pHelmIvP", _double(2.0)))
                block.append(_line(t, "WPT_INDEX", helm, _double(rng.randint(0, 5))))
                block.append(_line(t, "DESIRED_RUDDER", "pMarinePIDV22", _double(rng.uniform(-40, 40))))
            report = (f"NAME=blue_one,X={x:.2f},Y={y:.2f},SPD=2.05,HDG=247.03,DEP=0,LAT=41.35509755,"
                      f"LON=-74.0534331,TYPE=kayak,COLOR=blue,GROUP=blue,MODE=MODE@ACTIVE:ATTACKING_EASY:"
                      f"UNTAGGED,ALLSTOP=clear,INDEX={it},YAW=-2.7406116,TIME={17971659820 + t:.2f},LENGTH=4 ")
            block.append(_line(t, "NODE_REPORT_LOCAL", "pNodeReporter", report))
            block.append(_line(t, "BHV_IPF", helm, ipf + " "))
            block.append(_line(t, "APPCAST", "pHelmIvP", f"proc=pHelmIvP!@#iter={it}!@#messages=Helm Mode: DRIVE, speed 2 "))
            block.append(_line(t, "IVPHELM_BHV_ACTIVE", "pHelmIvP", " "))
            if rng.random() < 0.05:  # wildcard re-registration: old lines reappear later
                block.extend(rng.sample(block, 5))
            text = "".join(block)
            out.write(text)
            written += len(text)
            lines += len(block)
    return lines


def naive_columns(path: str) -> Tuple[np.ndarray, np.ndarray, np.ndarray, List[str]]:
    """The obvious per-line loop: split, convert, append. The baseline."""
    times: List[float] = []
    codes: List[int] = []
    doubles: List[float] = []
    strings: List[str] = []
    names: Dict[str, int] = {}
    with open(path, encoding="utf-8", errors="surrogateescape") as f:
        for line in f:
            if line.startswith("%"):
                continue
            parts = line.rstrip("\n").split(None, 3)
            if len(parts) < 3:
                continue
            value = parts[3] if len(parts) == 4 else ""
            times.append(float(parts[0]))
            codes.append(names.setdefault(parts[1], len(names)))
            try:
                doubles.append(float(value))
            except ValueError:
                doubles.append(float("nan"))
                strings.append(value[:-1] if value.endswith(" ") else value)
    return np.array(times), np.array(codes, dtype=np.int32), np.array(doubles), strings


def count_records(path: str) -> int:
    return sum(1 for _ in iter_records(path))


def with_strings(path: str) -> int:
    return len(list(read_columns(path).strings))


def other_reader(module_file: str) -> Callable[[str], object]:
    """``read_columns`` of another copy of alog_columns.py (imported inside our package)."""
    spec = importlib.util.spec_from_file_location("moos_missions.moos._compared_alog_columns", module_file)
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module.read_columns


def measure(label: str, fn: Callable[[str], object], path: str, size: int, lines: int,
            base: float) -> float:
    """Run once; print wall-clock MB/s and lines/s, and CPU MB/s (the machine is shared)."""
    wall, cpu = time.perf_counter(), time.process_time()
    fn(path)
    seconds, cpu = time.perf_counter() - wall, time.process_time() - cpu
    ratio = f"{base / seconds:5.2f}x baseline" if base else "  (baseline)"
    print(f"{label:<14} {seconds:7.2f} s  {size / seconds / 1e6:7.1f} MB/s  "
          f"{lines / seconds / 1e6:5.2f} M lines/s  (CPU {size / cpu / 1e6:6.1f} MB/s)  {ratio}")
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mb", type=float, default=200.0, help="size of the generated alog (MB)")
    parser.add_argument("--alog", help="measure this (plain) alog instead of a generated one")
    parser.add_argument("--compare", metavar="FILE", help="also measure this copy of alog_columns.py")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = args.alog or os.path.join(tmp, "bench.alog")
        lines = write_alog(path, args.mb) if not args.alog else count_records(path)
        size = os.path.getsize(path)
        print(f"alog: {size / 1e6:.0f} MB, {lines:,} lines, {size / lines:.0f} bytes/line")
        base = measure("baseline", naive_columns, path, size, lines, 0.0)
        measure("iter_records", count_records, path, size, lines, base)
        if args.compare:
            measure("compared", other_reader(args.compare), path, size, lines, base)
        fast = measure("read_columns", read_columns, path, size, lines, base)
        measure("+ all strings", with_strings, path, size, lines, base)
        goal = size / 80e6
        print(f"goal 80 MB/s: {'met' if fast <= goal else 'NOT met'} ({size / fast / 1e6:.0f} MB/s)")


if __name__ == "__main__":
    main()
