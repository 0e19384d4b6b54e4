"""A fleet's traffic against one MOOSDB for a long time: nothing lost, latency and memory flat (issue 14).

On 127.0.0.1 only. The DB runs in its own process, as do the publishers, the subscribers and our
pLogger, all through our pymoos drop-in (what every app of ours uses). 50 clients:

* 25 publishers, one variable each, doubles, NODE_REPORT-sized strings (~250 B) and binary, at
  rates from 1 Hz to 1 kHz (~3,050 msg/s in all, the field.md A.3 figure for a shoreside and
  4-6 vehicles); each value carries that variable's sequence number;
* 24 subscribers: one ``*`` wildcard, three wildcards by type (``SOAK_D_*``, ``SOAK_S_*``,
  ``SOAK_B_*``) and 20 plain ones registered for two variables each;
* one client that reconnects every 2 s (close, run, register, post), so that memory held per
  reconnect would show as growth;
* plus our pLogger logging everything (``--no-logger`` to leave it out); its .alog is counted
  against the sequence numbers at the end.

Per subscriber and variable a message is delivered (first time), duplicated (seen before),
reordered (arrived after a later one) or lost (accepted by ``notify`` but never delivered).
Latency is the mail's MOOSTime stamp against the clock at delivery (one host, so no skew), kept
in histograms of 2 % bins per time window (p50/p99 are bin upper edges; max is exact).
Memory (VmRSS) of the DB and of each client process is sampled over time; growth is the end
value minus the value after warm-up (10 % of the run, 5-60 s).

Run: ``.venv/bin/python benchmarks/moos_soak.py [--duration 600] [--json]``; ``--json`` prints
one object with ``sent``, ``delivered``, ``lost``, ``duplicated``, ``reordered``, ``p99_ms``,
``db_rss_growth_mb`` and the timelines.
"""
import argparse
import json
import math
import multiprocessing
import os
import struct
import sys
import tempfile
import threading
import time
from typing import Dict, List, Tuple

import numpy as np

from moos_missions.moos import pymoos
from moos_missions.moos.db import MOOSDB
from moos_missions.moos.wildcard import wildcard_match

HOST = "127.0.0.1"
# (rate Hz, type) of the 25 publishers: D double, S NODE_REPORT-sized string, B binary
PUBLISHERS = ([(1000, "D"), (500, "S"), (300, "B"), (200, "D"), (200, "S")]
              + [(100, t) for t in "DSBDS"] + [(50, t) for t in "DSBDS"]
              + [(20, t) for t in "DSBDS"] + [(1, t) for t in "DSBDS"])
WILDCARDS = ["*", "SOAK_D_*", "SOAK_S_*", "SOAK_B_*"]
PLAIN_SUBSCRIBERS = 20
TICK = 0.005  # publishers post what fell due every 5 ms
DRAIN = 3.0  # seconds after the last post before the counts are taken
_NODE_REPORT = ("NAME=abe,X=-12.31,Y=-44.20,SPD=1.42,HDG=271.5,DEP=0,LAT=42.3584,LON=-71.0876,"
                "TYPE=heron,MODE=MODE@ACTIVE:DEPLOYED:ATTACKING,ALLSTOP=clear,INDEX=%d,"
                "YAW=271.5,TIME=%.3f,LENGTH=1.4,COLOR=red,GROUP=red,INDEX_B=%d,THRUST_L=40.0,"
                "THRUST_R=41.0,SEQ=%d")


def var_names() -> List[str]:
    return ["SOAK_%s_%02d" % (kind, i) for i, (_, kind) in enumerate(PUBLISHERS)]


def plain_vars(i: int) -> List[str]:
    names = var_names()
    return sorted({names[i % len(names)], names[(i * 7 + 3) % len(names)]})


def subscriptions() -> Dict[str, List[str]]:
    """Subscriber name -> the variables it must receive."""
    names = var_names()
    subs = {"soak_w%d" % i: [v for v in names if wildcard_match(p, v)]
            for i, p in enumerate(WILDCARDS)}
    subs.update({"soak_p%02d" % i: plain_vars(i) for i in range(PLAIN_SUBSCRIBERS)})
    return subs


def rss_mb(pid: int) -> float:
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def seq_of(msg) -> int:
    if msg.is_double():
        return int(msg.double())
    if msg.is_binary():
        return struct.unpack_from("<q", msg.binary_data())[0]
    text = msg.string()
    return int(text[text.rindex("=") + 1:])


# ---- the DB ------------------------------------------------------------------------------------
def _serve_db(port_out, stop) -> None:
    db = MOOSDB(port=0, community="soak", host=HOST)
    with db.running_in_thread() as port:
        port_out.put(port)
        stop.wait()
    port_out.put(list(db.drops))


# ---- subscribers -------------------------------------------------------------------------------
class _Tally:
    """Per-variable sequence accounting, streaming: memory does not grow with the message count."""

    __slots__ = ("last", "missing", "delivered", "duplicated", "reordered")

    def __init__(self) -> None:
        self.last = -1
        self.missing: set = set()
        self.delivered = self.duplicated = self.reordered = 0

    def add(self, seq: int) -> None:
        if seq == self.last + 1:
            self.last = seq
        elif seq > self.last + 1:
            self.missing.update(range(self.last + 1, seq))
            self.last = seq
        elif seq in self.missing:
            self.missing.discard(seq)
            self.reordered += 1
        else:
            self.duplicated += 1
            return
        self.delivered += 1


# latency histogram bins, 1 us to 100 s, 2 % wide: percentiles in constant memory
_LAT_MIN, _LAT_BINS = 1e-6, 930
_BINS = np.geomspace(_LAT_MIN, 100.0, _LAT_BINS)
_LOG_STEP = math.log(100.0 / _LAT_MIN) / (_LAT_BINS - 1)


def _percentile_ms(counts: np.ndarray, q: float) -> float:
    """The q-th percentile of a histogram over ``_BINS``, in ms (upper bin edge)."""
    cum = np.cumsum(counts)
    if cum[-1] == 0:
        return float("nan")
    i = int(np.searchsorted(cum, q / 100.0 * cum[-1]))
    return float(_BINS[min(i, len(_BINS) - 1)]) * 1e3


class _Latency:
    """Latency histograms per time window and for the whole run, and the exact maximum: constant
    work and memory per message, so the subscribers' RSS measures the client library, not this."""

    def __init__(self) -> None:
        self.window = -1
        self.counts = [0] * (_LAT_BINS + 1)  # this window; bin i holds (_BINS[i-1], _BINS[i]]
        self.window_max = 0.0
        self.windows: Dict[int, Tuple[float, float, float, int]] = {}
        self.hist = np.zeros(_LAT_BINS + 1, dtype=np.int64)
        self.worst = 0.0

    def add(self, window: int, latency: float) -> None:
        if window > self.window:  # mail stamped in an earlier window counts in the current one
            self.close_window()
            self.window = window
        i = math.ceil(math.log(latency / _LAT_MIN) / _LOG_STEP) if latency > _LAT_MIN else 0
        self.counts[min(i, _LAT_BINS)] += 1
        if latency > self.window_max:
            self.window_max = latency

    def close_window(self) -> None:
        counts = np.array(self.counts, dtype=np.int64)
        n = int(counts.sum())
        if n:
            self.windows[self.window] = (_percentile_ms(counts, 50), _percentile_ms(counts, 99),
                                         self.window_max * 1e3, n)
            self.hist += counts
            self.worst = max(self.worst, self.window_max)
        self.counts = [0] * (_LAT_BINS + 1)
        self.window_max = 0.0

    def percentile(self, q: float) -> float:
        """Over the whole run, in ms (upper bin edge)."""
        return _percentile_ms(self.hist, q)


def _run_subscribers(port: int, ready, stop, t0_box, window: float, out) -> None:
    subs = subscriptions()
    tallies: Dict[Tuple[str, str], _Tally] = {}
    lock = threading.Lock()
    lat = _Latency()
    clients = []
    for name, wanted in subs.items():
        comms = pymoos.comms()
        for var in wanted:
            tallies[(name, var)] = _Tally()

        def on_connect(comms=comms, name=name) -> bool:
            if name.startswith("soak_w"):
                comms.register(WILDCARDS[int(name[6:])], "*", 0.0)
            else:
                for var in subs[name]:
                    comms.register(var, 0.0)
            return True

        def on_mail(comms=comms, name=name) -> bool:
            now = time.time()
            t0 = t0_box.value
            with lock:
                for msg in comms.fetch():
                    tally = tallies.get((name, msg.key()))
                    if tally is None:
                        continue
                    tally.add(seq_of(msg))
                    if t0 > 0:
                        lat.add(int((now - t0) / window), now - msg.time())
            return True

        comms.set_on_connect_callback(on_connect)
        comms.set_on_mail_callback(on_mail)
        comms.run(HOST, port, name)
        clients.append(comms)
    for comms in clients:
        comms.wait_until_connected(10000)
    time.sleep(1.0)  # registrations in force before anything is published
    ready.set()
    stop.wait()
    with lock:
        lat.close_window()
        result = {"tallies": {"%s|%s" % k: (t.delivered, t.duplicated, t.reordered, t.last,
                                            len(t.missing)) for k, t in tallies.items()},
                  "windows": lat.windows,
                  "p50_ms": lat.percentile(50), "p99_ms": lat.percentile(99),
                  "max_ms": lat.worst * 1e3,
                  "dropped": sum(c.get_number_of_dropped_messages() for c in clients)}
    for comms in clients:
        comms.close(False)
    out.put(result)


# ---- publishers and the reconnecting client ----------------------------------------------------
def _publish(comms, var: str, rate: float, kind: str, start: float, stop, counts, index) -> None:
    seq = 0
    refused = 0
    pad = b"\0" * 56
    while not stop.is_set():
        due = int((time.monotonic() - start) * rate) + 1
        while seq < due:
            if kind == "D":
                ok = comms.notify(var, float(seq), -1)
            elif kind == "S":
                ok = comms.notify(var, _NODE_REPORT % (seq % 7, time.time(), index, seq), -1)
            else:
                ok = comms.notify_binary(var, struct.pack("<q", seq) + pad, -1)
            if ok:
                seq += 1
            else:  # refused, so the caller knows; retried next tick, the sequence stays whole
                refused += 1
                break
        time.sleep(TICK)
    counts[var] = (seq, refused)


def _churn(port: int, stop, counts) -> None:
    """Reconnect every 2 s: any per-connection memory left behind in the DB would pile up."""
    cycles = 0
    while not stop.is_set():
        comms = pymoos.comms()
        comms.set_on_connect_callback(lambda c=comms: c.register("SOAK_D_00", 0.5))
        comms.run(HOST, port, "soak_churn")
        if comms.wait_until_connected(5000):
            comms.notify("SOAK_CHURN", float(cycles), -1)
            cycles += 1
        stop.wait(2.0)
        comms.close(True)
    counts["cycles"] = cycles


def _run_publishers(port: int, go, stop, out) -> None:
    counts: Dict[str, object] = {}
    clients, threads = [], []
    for i, (var, (rate, kind)) in enumerate(zip(var_names(), PUBLISHERS)):
        comms = pymoos.comms()
        comms.set_on_connect_callback(lambda: True)
        comms.run(HOST, port, "soak_pub%02d" % i)
        clients.append(comms)
    for comms in clients:
        comms.wait_until_connected(10000)
    go.wait()
    start = time.monotonic()
    for i, (var, (rate, kind)) in enumerate(zip(var_names(), PUBLISHERS)):
        threads.append(threading.Thread(target=_publish, args=(clients[i], var, rate, kind, start,
                                                               stop, counts, i), daemon=True))
    threads.append(threading.Thread(target=_churn, args=(port, stop, counts), daemon=True))
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    time.sleep(0.5)
    counts["unconfirmed"] = sum(c.get_number_of_unconfirmed_messages() for c in clients)
    counts["dropped"] = sum(c.get_number_of_dropped_messages() for c in clients)
    for comms in clients:
        comms.close(True)
    out.put(counts)


# ---- the logger --------------------------------------------------------------------------------
def _run_logger(port: int, path: str, stop, out) -> None:
    from moos_missions.moos.logger import Logger
    from moos_missions.moos.mission import MissionFile
    mission = MissionFile.read("ServerHost = %s\nServerPort = %d\nCommunity = soak\n\n"
                               "ProcessConfig = pLogger\n{\n  AppTick = 10\n  Path = %s\n"
                               "  File = SOAK\n  FileTimeStamp = false\n  WildCardLogging = true\n"
                               "}\n" % (HOST, port, path))
    app = Logger(mission, pymoos=pymoos)
    thread = threading.Thread(target=app.run, daemon=True)
    thread.start()
    backlog = 0
    while not stop.wait(0.5):
        backlog = max(backlog, len(app._inbox))
    app.stop()
    thread.join(10)
    out.put({"directory": app.directory, "max_backlog": backlog})


def count_alog(directory: str) -> Dict[str, Tuple[int, int, int]]:
    """Per soak variable in the logger's .alog: (lines, distinct sequence numbers, highest + 1),
    tallied as the subscribers do, in memory that grows with the gaps, not the lines."""
    from moos_missions.moos.alog import BinaryRef, iter_records
    path = os.path.join(directory, os.path.basename(directory) + ".alog")
    tallies: Dict[str, _Tally] = {}
    blog = open(path[:-5] + ".blog", "rb")
    problems: list = []  # the DB's multi-line DB_VARSUMMARY values; no soak variable has any
    for rec in iter_records(path, problems):
        if not rec.var.startswith("SOAK_") or rec.var == "SOAK_CHURN":
            continue
        value = rec.value
        if isinstance(value, BinaryRef):
            blog.seek(value.offset)
            seq = struct.unpack("<q", blog.read(8))[0]
        elif isinstance(value, float):
            seq = int(value)
        else:
            seq = int(value[value.rindex("=") + 1:])
        tally = tallies.get(rec.var)
        if tally is None:
            tally = tallies[rec.var] = _Tally()
        tally.add(seq)
    blog.close()
    return {v: (t.delivered + t.duplicated, t.delivered, t.last + 1) for v, t in tallies.items()}


# ---- the run -----------------------------------------------------------------------------------
def soak(duration: float, logger: bool = True, progress: bool = True, keep_log: str = "") -> dict:
    ctx = multiprocessing.get_context("spawn")
    port_q, db_stop = ctx.Queue(), ctx.Event()
    db_proc = ctx.Process(target=_serve_db, args=(port_q, db_stop), daemon=True)
    db_proc.start()
    port = port_q.get(timeout=30)
    window = max(1.0, duration / 30.0)
    ready, go, stop, log_stop = ctx.Event(), ctx.Event(), ctx.Event(), ctx.Event()  # log_stop: drained
    t0_box = ctx.Value("d", 0.0)
    sub_q, pub_q, log_q = ctx.Queue(), ctx.Queue(), ctx.Queue()
    tmp = tempfile.TemporaryDirectory(prefix="moos_soak_")
    log_path = os.path.abspath(keep_log) if keep_log else tmp.name
    procs = {"subscribers": ctx.Process(target=_run_subscribers,
                                        args=(port, ready, log_stop, t0_box, window, sub_q), daemon=True),
             "publishers": ctx.Process(target=_run_publishers, args=(port, go, stop, pub_q),
                                       daemon=True)}
    if logger:
        procs["logger"] = ctx.Process(target=_run_logger, args=(port, log_path, log_stop, log_q),
                                      daemon=True)
    try:
        for p in procs.values():
            p.start()
        if not ready.wait(60):
            raise RuntimeError("the subscribers did not connect within 60 s")
        time.sleep(1.5)  # the logger's registration too
        t0 = time.time()
        t0_box.value = t0
        go.set()
        warmup = min(60.0, max(5.0, 0.1 * duration))
        memory: List[dict] = []
        next_sample = 0.0
        while True:
            elapsed = time.time() - t0
            if elapsed >= next_sample:
                sample = {"t": round(elapsed, 1), "db_mb": rss_mb(db_proc.pid)}
                for name, p in procs.items():
                    sample[name + "_mb"] = rss_mb(p.pid)
                memory.append(sample)
                if progress:
                    print("  t=%6.1f s  DB %.1f MB  subs %.1f MB  pubs %.1f MB" % (
                        elapsed, sample["db_mb"], sample["subscribers_mb"],
                        sample["publishers_mb"]), file=sys.stderr, flush=True)
                next_sample += window
            if elapsed >= duration:
                break
            time.sleep(min(0.5, max(0.0, next_sample - elapsed)))
        end_sample = {"t": round(time.time() - t0, 1), "db_mb": rss_mb(db_proc.pid)}
        for name, p in procs.items():
            end_sample[name + "_mb"] = rss_mb(p.pid)
        # publishers stop; the drain lets the last mail arrive before anyone counts
        stop.set()
        pubs = pub_q.get(timeout=60)
        time.sleep(DRAIN)
        log_stop.set()  # subscribers and logger count now
        subs = sub_q.get(timeout=60)
        logged = log_q.get(timeout=60) if logger else None
    finally:
        stop.set()
        log_stop.set()
        for p in procs.values():
            p.join(10)
            if p.is_alive():
                p.kill()
        db_stop.set()
        db_proc.join(10)
        if db_proc.is_alive():
            db_proc.kill()
    after_warmup = next((m for m in memory if m["t"] >= warmup), memory[-1])
    sent = {v: pubs[v][0] for v in var_names()}
    refused = sum(pubs[v][1] for v in var_names())
    delivered = duplicated = reordered = lost = 0
    expected = 0
    worst: Dict[str, int] = {}
    for key, (n, dup, reo, last, _missing) in subs["tallies"].items():
        name, var = key.split("|")
        delivered += n
        duplicated += dup
        reordered += reo
        expected += sent[var]
        lost_here = sent[var] - n
        lost += lost_here
        if lost_here:
            worst[key] = lost_here
    result = {
        "duration_s": duration, "clients": len(PUBLISHERS) + len(subscriptions()) + 1,
        "publish_rate_hz": sum(r for r, _ in PUBLISHERS),
        "sent": sum(sent.values()), "refused_at_notify": refused, "expected_deliveries": expected,
        "delivered": delivered, "lost": lost, "duplicated": duplicated, "reordered": reordered,
        "lost_by_subscriber": worst,
        "p50_ms": subs["p50_ms"], "p99_ms": subs["p99_ms"], "max_ms": subs["max_ms"],
        "latency_windows": [{"t": k * window, "p50_ms": v[0], "p99_ms": v[1], "max_ms": v[2],
                             "n": v[3]} for k, v in sorted(subs["windows"].items())],
        "reconnects": pubs["cycles"],
        "client_dropped": subs["dropped"] + pubs["dropped"], "unconfirmed": pubs["unconfirmed"],
        "warmup_s": warmup,
        "db_rss_mb": [after_warmup["db_mb"], end_sample["db_mb"]],
        "db_rss_growth_mb": end_sample["db_mb"] - after_warmup["db_mb"],
        "client_rss_growth_mb": {n: end_sample[n + "_mb"] - after_warmup[n + "_mb"]
                                 for n in procs},
        "memory": memory + [end_sample],
    }
    if logged is not None:
        counts = count_alog(logged["directory"])
        lines = sum(c[0] for c in counts.values())
        missing = sum(sent[v] - counts.get(v, (0, 0, 0))[1] for v in var_names())
        result["logger"] = {"lines": lines, "missing": missing,
                            "duplicated": lines - sum(c[1] for c in counts.values()),
                            "max_backlog_msgs": logged["max_backlog"]}
    tmp.cleanup()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=600.0, help="seconds (default 600)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--no-logger", action="store_true", help="leave our pLogger out")
    parser.add_argument("--keep-log", metavar="DIR", help="write the logger's files under DIR and keep them")
    args = parser.parse_args()
    if args.duration <= 0:
        parser.error("--duration must be positive")
    result = soak(args.duration, logger=not args.no_logger, progress=not args.json,
                  keep_log=args.keep_log or "")
    if args.json:
        print(json.dumps(result))
        return
    print("%d clients, %d msg/s published, %.0f s" % (result["clients"],
                                                       result["publish_rate_hz"], args.duration))
    print("sent %d (refused at notify %d), deliveries expected %d" % (
        result["sent"], result["refused_at_notify"], result["expected_deliveries"]))
    print("delivered %d, lost %d, duplicated %d, reordered %d" % (
        result["delivered"], result["lost"], result["duplicated"], result["reordered"]))
    if result["lost_by_subscriber"]:
        print("  lost by subscriber|variable:", result["lost_by_subscriber"])
    print("latency p50 %.2f ms, p99 %.2f ms, max %.1f ms" % (
        result["p50_ms"], result["p99_ms"], result["max_ms"]))
    for w in result["latency_windows"]:
        print("  t=%6.0f s  p50 %.2f  p99 %.2f  max %.1f ms  (%d)" % (
            w["t"], w["p50_ms"], w["p99_ms"], w["max_ms"], w["n"]))
    print("DB RSS %.1f -> %.1f MB after warm-up (%.0f s): growth %.2f MB; clients %s; "
          "%d reconnects" % (result["db_rss_mb"][0], result["db_rss_mb"][1], result["warmup_s"],
                             result["db_rss_growth_mb"],
                             {k: round(v, 2) for k, v in result["client_rss_growth_mb"].items()},
                             result["reconnects"]))
    if "logger" in result:
        lg = result["logger"]
        print("logger: %d lines, %d sequence numbers missing, %d duplicated, max backlog %d msgs"
              % (lg["lines"], lg["missing"], lg["duplicated"], lg["max_backlog_msgs"]))


if __name__ == "__main__":
    main()
