"""Throughput and latency through our MOOSDB with our pymoos drop-in (issue 3, the client figures).

Three processes, as on a vehicle: the DB, the publishers (this one) and the subscribers, all
``pymoos.comms`` objects talking over 127.0.0.1 (latency uses the shared host clock). Scenarios, each bounded in count and time:

* codec ceiling (the baseline): encode + decode of the same NOTIFY packets in one thread, no sockets;
* one pair flat out: the publisher posts as fast as the outbox takes it (policy "block", so nothing
  is refused or lost), the subscriber counts; messages/s end to end, lossless or not;
* one pair paced at a fixed rate, and 10 pairs at 1 kHz each: p50/p99 notify-to-mail latency from
  the message's own MOOSTime stamp (one process, one clock).

Anchors on the real C++ MOOSDB with real pymoos: ~150,000 msg/s lossless for one paced pair; 10 pairs
at 1 kHz with p99 16 ms. Goals: >= 50,000 msg/s lossless, p99 < 16 ms for 10 pairs at 1 kHz.
Run: ``.venv/bin/python benchmarks/moos_pubsub.py [--messages 100000] [--seconds 2]``.
"""
import argparse
import multiprocessing
import threading
import time
from typing import List, Tuple

import numpy as np

from moos_missions.moos import codec, pymoos
from moos_missions.moos.db import MOOSDB


def _serve(port_out: "multiprocessing.Queue", stop: "multiprocessing.Event") -> None:
    db = MOOSDB(port=0, community="bench")
    with db.running_in_thread() as port:
        port_out.put(port)
        stop.wait()


class Subscriber:
    """A comms object that records, for every message it fetches, its value and its latency."""

    def __init__(self, port: int, name: str, var: str) -> None:
        self.comms = pymoos.comms()
        self.lock = threading.Lock()
        self.values: List[float] = []
        self.latency: List[float] = []
        self.comms.set_on_connect_callback(lambda: self.comms.register(var, 0))
        self.comms.set_on_mail_callback(self._on_mail)
        self.comms.run("127.0.0.1", port, name)

    def _on_mail(self) -> bool:
        mail = self.comms.fetch()
        now = pymoos.time()
        with self.lock:
            self.values.extend(m.double() for m in mail)
            self.latency.extend(now - m.time() for m in mail)
        return True

    def count(self) -> int:
        with self.lock:
            return len(self.values)


def _subscribe(port: int, tag: str, pairs: int, expected: int, ready, out) -> None:
    """Subscriber process: one comms per pair; reports (count, latencies in s, first/last rx)."""
    subs = [Subscriber(port, f"sub{i}_{tag}", f"VAR_{tag}_{i}") for i in range(pairs)]
    for s in subs:
        s.comms.wait_until_connected(5000)
    time.sleep(0.3)  # registrations reach the DB
    ready.set()
    deadline = time.monotonic() + 60
    while sum(s.count() for s in subs) < expected and time.monotonic() < deadline:
        time.sleep(0.002)
    done = time.time()
    out.put((sum(s.count() for s in subs), np.concatenate([s.latency for s in subs]), done))
    for s in subs:
        s.comms.close(True)


def _publisher(port: int, name: str) -> "pymoos.comms":
    comms = pymoos.comms()
    comms.set_on_connect_callback(lambda: True)
    comms.set_outbox_policy("block", limit=8192, timeout=5.0)
    comms.run("127.0.0.1", port, name)
    return comms


class Run:
    """Publishers here, subscribers in a child process, the DB in another."""

    def __init__(self, ctx, port: int, tag: str, pairs: int, expected: int) -> None:
        self.ready, self.out = ctx.Event(), ctx.Queue()
        self.proc = ctx.Process(target=_subscribe, daemon=True,
                                args=(port, tag, pairs, expected, self.ready, self.out))
        self.proc.start()
        self.pubs = [_publisher(port, f"pub{i}_{tag}") for i in range(pairs)]
        self.vars = [f"VAR_{tag}_{i}" for i in range(pairs)]
        for c in self.pubs:
            if not c.wait_until_connected(5000):
                raise RuntimeError(f"{c.get_moos_name()} did not connect")
        if not self.ready.wait(20):
            raise RuntimeError("subscribers did not connect")

    def result(self) -> Tuple[int, np.ndarray, float]:
        got = self.out.get(timeout=90)
        for c in self.pubs:
            c.close(True)
        self.proc.join(5)
        return got


def codec_ceiling(messages: int) -> float:
    """Messages/s for encode + decode alone, in the packet sizes the writer actually sends."""
    batch = [codec.MOOSMsg("N", "D", key="BENCH", double=float(i), src="pub", time=1.0e9, id=i)
             for i in range(64)]
    reader = codec.PacketReader()
    t0 = time.perf_counter()
    done = 0
    while done < messages:
        got = reader.feed(codec.encode_packet(batch))
        done += len(got[0])
    return done / (time.perf_counter() - t0)


def flat_out(ctx, port: int, messages: int) -> Tuple[float, int]:
    run = Run(ctx, port, "flat", 1, messages)
    pub, var = run.pubs[0], run.vars[0]
    t0 = time.time()
    for i in range(messages):
        pub.notify(var, float(i))
    count, _, done = run.result()
    return count / (done - t0), messages - count


def paced(ctx, port: int, pairs: int, rate: float, seconds: float) -> Tuple[float, float, int, float]:
    """``pairs`` publishers at ``rate`` Hz each; returns p50 ms, p99 ms, lost, achieved msg/s."""
    ticks = int(rate * seconds)
    run = Run(ctx, port, f"{pairs}x{rate:g}", pairs, ticks * pairs)
    start = time.perf_counter()
    for k in range(ticks):
        for pub, var in zip(run.pubs, run.vars):
            pub.notify(var, float(k))
        lag = start + (k + 1) / rate - time.perf_counter()
        if lag > 0:
            time.sleep(lag)
    elapsed = time.perf_counter() - start
    count, lat, _ = run.result()
    p50, p99 = np.percentile(lat * 1000.0, [50, 99]) if lat.size else (float("nan"),) * 2
    return float(p50), float(p99), ticks * pairs - count, ticks * pairs / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=100_000, help="flat-out message count")
    parser.add_argument("--seconds", type=float, default=2.0, help="length of each paced run")
    parser.add_argument("--rate", type=float, default=10_000.0, help="paced single-pair rate (Hz)")
    args = parser.parse_args()

    ctx = multiprocessing.get_context("spawn")
    port_q, stop = ctx.Queue(), ctx.Event()
    server = ctx.Process(target=_serve, args=(port_q, stop), daemon=True)
    server.start()
    port = port_q.get(timeout=20)
    try:
        ceiling = codec_ceiling(args.messages)
        print(f"codec ceiling (encode+decode, 1 thread): {ceiling:,.0f} msg/s  [baseline]")
        rate, lost = flat_out(ctx, port, args.messages)
        print(f"1 pair flat out: {rate:,.0f} msg/s delivered, {lost} lost "
              f"({rate / ceiling:.2f}x codec ceiling)")
        p50, p99, lost, achieved = paced(ctx, port, 1, args.rate, args.seconds)
        print(f"1 pair paced at {args.rate:,.0f} Hz: {achieved:,.0f} msg/s, p50 {p50:.2f} ms, "
              f"p99 {p99:.2f} ms, {lost} lost")
        p50, p99, lost, achieved = paced(ctx, port, 10, 1000.0, args.seconds)
        print(f"10 pairs at 1 kHz each: {achieved:,.0f} msg/s, p50 {p50:.2f} ms, p99 {p99:.2f} ms, "
              f"{lost} lost")
    finally:
        stop.set()
        server.join(5)


if __name__ == "__main__":
    main()
