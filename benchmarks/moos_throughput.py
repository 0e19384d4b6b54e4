"""MOOS throughput and notify-to-mail latency through our MOOSDB, on 127.0.0.1 only (issue 3).

The DB runs in its own process, as on a vehicle; pymoos subscribers run in a third. Three layers are
measured in the same run, so each is judged against the one below it:

* the floor: a plain asyncio byte relay (no MOOS parsing at all) between a raw publisher and a raw
  subscriber, what Python asyncio moves on this loopback;
* the DB alone (the baseline for the client): raw-socket clients send pre-encoded packets and read
  mail with numpy, so that our MOOSDB is the bottleneck;
* the full stack: our pymoos drop-in (``moos_missions.moos.pymoos``) at both ends. Every value is
  a sequence number, so "lossless" means each one arrived exactly once and in order; latency is
  the mail's MOOSTime stamp (set by ``notify``) against ``pymoos.time()`` at delivery (one host
  clock, and no skew correction between clients on the DB's host). Their rows also give the CPU
  each pymoos process spends per message, which the machine's other load does not change the
  way it changes rates.

Scenarios, each bounded in count and seconds: one pair flat out (the publisher posts as fast as a
blocking outbox takes it), one pair paced at ``--rate`` Hz, and 10 pairs at 1 kHz each. Anchors on
the real C++ MOOSDB with real pymoos: ~150,000 msg/s lossless for one paced pair; 10 pairs at 1 kHz
p99 16 ms. Goals: >= 50,000 msg/s lossless and p99 < 16 ms for 10 pairs at 1 kHz.

Run: ``.venv/bin/python benchmarks/moos_throughput.py [--messages 200000] [--seconds 2]``
(about 20 s; ``--skip-pymoos`` for the floor and the DB alone).
"""
import argparse
import asyncio
import multiprocessing
import os
import socket
import struct
import threading
import time
from typing import Callable, List, NamedTuple, Optional, Tuple

import numpy as np

from moos_missions.moos import pymoos
from moos_missions.moos.codec import BANNER, MOOSMsg, PacketReader, encode_message, encode_packet
from moos_missions.moos.db import MOOSDB

HOST = "127.0.0.1"
BATCH = 64  # messages per raw packet when flat out


class Result(NamedTuple):
    rate: float  # messages delivered per second
    lost: int  # sent but never delivered
    latency_ms: np.ndarray
    in_order: bool = True  # each delivered exactly once, in sending order (checked for pymoos)
    cpu_us: Optional[Tuple[float, float]] = None  # CPU per message: publishing, subscribing process


# ---- servers, each in its own process -------------------------------------------------------------
def _serve_db(port_out, stop) -> None:
    db = MOOSDB(port=0, community="bench", host=HOST)
    with db.running_in_thread() as port:
        port_out.put(port)
        stop.wait()


def _serve_relay(port_out, stop) -> None:
    """Forward every byte from the second connection (publisher) to the first (subscriber)."""

    async def main() -> None:
        peers: List[asyncio.StreamWriter] = []

        async def handle(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
            peers.append(writer)
            if len(peers) == 1:  # the subscriber only receives
                await reader.read()
                return
            while True:
                data = await reader.read(1 << 18)
                if not data:
                    break
                peers[0].write(data)
                await peers[0].drain()

        server = await asyncio.start_server(handle, HOST, 0)
        port_out.put(server.sockets[0].getsockname()[1])
        while not stop.is_set():
            await asyncio.sleep(0.05)
        server.close()

    asyncio.run(main())


class Server:
    def __init__(self, target: Callable) -> None:
        ctx = multiprocessing.get_context("spawn")
        queue, self.stop = ctx.Queue(), ctx.Event()
        self.proc = ctx.Process(target=target, args=(queue, self.stop), daemon=True)
        self.proc.start()
        self.port = queue.get(timeout=30)

    def close(self) -> None:
        self.stop.set()
        self.proc.join(5)


# ---- raw-socket clients ---------------------------------------------------------------------------
def _raw_connect(port: int, name: Optional[str]) -> socket.socket:
    sock = socket.create_connection((HOST, port))
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    if name is not None:
        sock.sendall(BANNER)
        sock.sendall(encode_packet([MOOSMsg("i", "S", "asynchronous", string=name,
                                            time=time.time())]))
        reader = PacketReader()
        while not reader.feed(sock.recv(4096)):
            pass
    return sock


class RawSubscriber(threading.Thread):
    """Reads mail packets and takes the double of every message with numpy (no per-message Python).

    All benchmark messages of one variable have the same size, so a packet of n of them is a strided
    array; anything else (a timing echo) is skipped.
    """

    def __init__(self, sock: socket.socket, expected: int, key: str, limit: float) -> None:
        super().__init__(daemon=True)
        self.sock, self.expected, self.limit = sock, expected, limit
        self.msg_size = len(encode_message(MOOSMsg("N", "D", key, src="pub", community="bench")))
        self.values: List[np.ndarray] = []
        self.last_arrival = 0.0
        self.count = 0

    def run(self) -> None:
        buf = bytearray()
        deadline = time.perf_counter() + self.limit
        self.sock.settimeout(0.2)
        while self.count < self.expected and time.perf_counter() < deadline:
            try:
                data = self.sock.recv(1 << 20)
            except socket.timeout:
                continue
            if not data:
                break
            now = time.time()
            buf += data
            pos = 0
            while len(buf) - pos >= 9:
                length, n = struct.unpack_from("<ii", buf, pos)
                if len(buf) - pos < length:
                    break
                if length == 9 + n * self.msg_size:
                    values = np.ndarray((n,), "<f8", buf, pos + 9 + self.msg_size - 20,
                                        (self.msg_size,)).copy()
                    self.values.append(now - values)
                    self.count += n
                pos += length
            del buf[:pos]
            self.last_arrival = time.perf_counter()

    def latencies_ms(self) -> np.ndarray:
        return np.concatenate(self.values) * 1000.0 if self.values else np.zeros(0)


def _stamp_packet(template: bytearray, n: int, size: int) -> bytes:
    """The template packet of n NOTIFYs with every double set to now."""
    np.ndarray((n,), "<f8", template, 9 + size - 20, (size,))[:] = time.time()
    return bytes(template)


def _template(key: str, n: int) -> Tuple[bytearray, int]:
    # community already set, so the DB forwards these bytes unchanged (and the relay's are alike)
    msg = encode_message(MOOSMsg("N", "D", key, double=0.0, src="pub", time=1.0, community="bench"))
    return bytearray(struct.pack("<iiB", 9 + n * len(msg), n, 0) + msg * n), len(msg)


def raw_flat_out(port: int, messages: int, handshake: bool) -> Result:
    sub = _raw_connect(port, "raw_sub" if handshake else None)
    if handshake:
        sub.sendall(encode_packet([MOOSMsg("R", "D", "FLAT", double=0.0, src="raw_sub")]))
    pub = _raw_connect(port, "raw_pub" if handshake else None)
    time.sleep(0.2)
    reader = RawSubscriber(sub, messages, "FLAT", 30.0)
    reader.start()
    template, size = _template("FLAT", BATCH)
    t0 = time.perf_counter()
    for _ in range(messages // BATCH):
        pub.sendall(_stamp_packet(template, BATCH, size))
    reader.join()
    elapsed = reader.last_arrival - t0 if reader.count else float("inf")
    sub.close()
    pub.close()
    sent = (messages // BATCH) * BATCH
    return Result(reader.count / elapsed, sent - reader.count, reader.latencies_ms())


def raw_paced(port: int, pairs: int, rate: float, seconds: float) -> Result:
    """``pairs`` raw publishers at ``rate`` Hz each, from one pacing thread ticking at most at 1 kHz.

    Each tick a publisher sends what fell due since the last one as one packet, as an async client's
    writer does with whatever was posted while it slept.
    """
    tag = f"{pairs}x{rate:g}"
    tick_rate = min(rate, 1000.0)
    per_tick = max(1, int(round(rate / tick_rate)))
    ticks = int(tick_rate * seconds)
    subs, pubs, templates = [], [], []
    for i in range(pairs):
        key = f"P_{tag}_{i}"
        sock = _raw_connect(port, f"rsub{i}_{tag}")
        sock.sendall(encode_packet([MOOSMsg("R", "D", key, double=0.0, src=f"rsub{i}_{tag}")]))
        subs.append(RawSubscriber(sock, ticks * per_tick, key, seconds + 10))
        pubs.append(_raw_connect(port, f"rpub{i}_{tag}"))
        templates.append(_template(key, per_tick))
    time.sleep(0.2)
    for s in subs:
        s.start()
    start = time.perf_counter()
    for k in range(ticks):
        for pub, (template, size) in zip(pubs, templates):
            pub.sendall(_stamp_packet(template, per_tick, size))
        lag = start + (k + 1) / tick_rate - time.perf_counter()
        if lag > 0:
            time.sleep(lag)
    for s in subs:
        s.join()
    elapsed = max(s.last_arrival for s in subs) - start
    for sock in pubs + [s.sock for s in subs]:
        sock.close()
    got = sum(s.count for s in subs)
    return Result(got / elapsed, ticks * per_tick * pairs - got,
                  np.concatenate([s.latencies_ms() for s in subs]))


# ---- our pymoos drop-in ---------------------------------------------------------------------------
class PyMOOSSubscriber:
    """A pymoos comms recording every value it fetches and its notify-to-mail latency."""

    def __init__(self, port: int, name: str, key: str) -> None:
        self.comms = pymoos.comms()
        self.values: List[float] = []
        self.lags: List[float] = []
        self.last_arrival = 0.0
        self.comms.set_on_connect_callback(lambda: self.comms.register(key, 0))
        self.comms.set_on_mail_callback(self._on_mail)
        self.comms.run(HOST, port, name)

    def _on_mail(self) -> bool:
        mail = self.comms.fetch()
        now = pymoos.time()  # one clock read per packet
        self.values.extend(m.double() for m in mail)
        self.lags.extend(now - m.time() for m in mail)
        self.last_arrival = time.time()
        return True

    def check(self, expected: int) -> Tuple[int, bool]:
        """(how many of the values 0..expected-1 never arrived, whether those that did arrived
        exactly once and in order)."""
        values = np.asarray(self.values)
        lost = expected - np.intersect1d(values, np.arange(expected)).size
        return lost, bool(np.all(np.diff(values) > 0))


def _await(clients: List["pymoos.comms"]) -> None:
    for c in clients:
        if not c.wait_until_connected(5000):
            raise RuntimeError(f"{c.get_moos_name()} did not connect")
    time.sleep(0.3)  # the on-connect registrations reach the DB


def _pymoos_subscribers(port: int, keys: List[str], per_key: int, pipe) -> None:
    """Child process: subscribe, say ready, collect until all arrived or 2 s without news."""
    subs = [PyMOOSSubscriber(port, f"pmsub_{key}", key) for key in keys]
    _await([s.comms for s in subs])
    pipe.send("ready")
    cpu = time.process_time()
    last, last_change, deadline = -1, time.time(), time.time() + 60
    while time.time() < deadline:
        got = sum(len(s.values) for s in subs)
        if got >= per_key * len(subs):
            break
        if got != last:
            last, last_change = got, time.time()
        elif time.time() - last_change > 2.0:
            break
        time.sleep(0.005)
    lags = np.asarray([x for s in subs for x in s.lags])
    checks = [s.check(per_key) for s in subs]
    pipe.send((sum(len(s.values) for s in subs), sum(lost for lost, _ in checks),
               all(ok for _, ok in checks), max(s.last_arrival for s in subs), lags.tobytes(),
               time.process_time() - cpu))
    for s in subs:
        s.comms.close(True)


def pymoos_run(port: int, pairs: int, rate: Optional[float], messages: int) -> Result:
    """``pairs`` pymoos pairs, subscribers in their own process as separate MOOS apps would be;
    ``rate`` None is flat out."""
    tag = f"{pairs}x{rate or 0:g}"
    keys = [f"PM_{tag}_{i}" for i in range(pairs)]
    per_pub = messages // pairs
    ctx = multiprocessing.get_context("spawn")
    mine, theirs = ctx.Pipe()
    proc = ctx.Process(target=_pymoos_subscribers, args=(port, keys, per_pub, theirs), daemon=True)
    proc.start()
    pubs = []
    for i in range(pairs):
        comms = pymoos.comms()
        comms.set_on_connect_callback(lambda: True)
        comms.set_outbox_policy("block", limit=2048, timeout=5.0)  # never refuse, never drop
        comms.run(HOST, port, f"pmpub{i}_{tag}")
        pubs.append(comms)
    try:
        _await(pubs)
        if not mine.poll(30) or mine.recv() != "ready":
            raise RuntimeError("the subscriber process did not start")
        start, cpu = time.time(), time.process_time()
        for k in range(per_pub):
            value = float(k)
            for pub, key in zip(pubs, keys):
                if not pub.notify(key, value):
                    raise RuntimeError("notify refused a message")
            if rate is not None:
                lag = start + (k + 1) / rate - time.time()
                if lag > 0:
                    time.sleep(lag)
        got, lost, in_order, last_arrival, lags, sub_cpu = mine.recv()
        pub_cpu = time.process_time() - cpu
        proc.join(10)
        return Result(got / (last_arrival - start), lost, np.frombuffer(lags) * 1000.0, in_order,
                      (pub_cpu / got * 1e6, sub_cpu / got * 1e6))
    finally:
        for c in pubs:
            c.close(True)


# ---- report -----------------------------------------------------------------------------------------
def _line(label: str, result: Result, base: Optional[Tuple[str, float]] = None,
          latency: bool = True) -> str:
    lat = result.latency_ms
    p50, p99 = np.percentile(lat, [50, 99]) if lat.size and latency else (float("nan"),) * 2
    ratio = f"  {result.rate / base[1]:.2f}x {base[0]}" if base else ""
    order = "" if result.in_order else "  OUT OF ORDER OR DUPLICATED"
    cpu = f"  CPU/msg pub {result.cpu_us[0]:.1f} us, sub {result.cpu_us[1]:.1f} us" \
        if result.cpu_us else ""
    return (f"{label:<42} {result.rate:>10,.0f} msg/s  lost {result.lost:<6} p50 {p50:6.2f} ms  "
            f"p99 {p99:6.2f} ms{ratio}{order}{cpu}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=200_000, help="flat-out message count")
    parser.add_argument("--seconds", type=float, default=2.0, help="length of each paced run")
    parser.add_argument("--rate", type=float, default=50_000.0,
                        help="paced single-pair rate in Hz (raw clients send it in 1 ms ticks)")
    parser.add_argument("--skip-pymoos", action="store_true", help="the floor and the DB alone")
    args = parser.parse_args()
    print("load average %.2f %.2f %.2f; flat-out latencies are queueing delay, not shown"
          % os.getloadavg())

    relay = Server(_serve_relay)
    try:
        floor = raw_flat_out(relay.port, args.messages, handshake=False)
        print(_line("floor: byte relay, 1 pair flat out", floor, latency=False))
    finally:
        relay.close()
    db = Server(_serve_db)
    try:
        alone = raw_flat_out(db.port, args.messages, handshake=True)
        print(_line("DB alone (raw), 1 pair flat out", alone, ("floor", floor.rate), False))
        alone_paced = raw_paced(db.port, 1, args.rate, args.seconds)
        print(_line(f"DB alone (raw), 1 pair paced {args.rate:,.0f} Hz", alone_paced))
        alone_fleet = raw_paced(db.port, 10, 1000.0, args.seconds)
        print(_line("DB alone (raw), 10 pairs at 1 kHz", alone_fleet))
        if not args.skip_pymoos:
            flat = pymoos_run(db.port, 1, None, args.messages)
            print(_line("pymoos + DB, 1 pair flat out", flat, ("DB alone", alone.rate), False))
            paced = pymoos_run(db.port, 1, args.rate, int(args.rate * args.seconds))
            print(_line(f"pymoos + DB, 1 pair paced {args.rate:,.0f} Hz", paced,
                        ("DB alone", alone_paced.rate)))
            fleet = pymoos_run(db.port, 10, 1000.0, int(10_000 * args.seconds))
            print(_line("pymoos + DB, 10 pairs at 1 kHz", fleet))
    finally:
        db.close()
    print("load average %.2f %.2f %.2f" % os.getloadavg())


if __name__ == "__main__":
    main()
