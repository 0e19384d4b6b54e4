"""A raw-socket MOOS client for DB tests: it sends exactly the bytes a test asks for and shows every
packet the DB sends back, ids and types included, which a pymoos-style client would hide."""
import contextlib
import socket
import time
from typing import Iterator, List, Optional

from moos_missions.moos.codec import BANNER, MOOSMsg, PacketReader, encode_packet
from moos_missions.moos.db import MOOSDB
from moos_missions.moos.moostime import set_time_warp


class RawClient:
    """One TCP connection to a MOOSDB on 127.0.0.1, optionally handshaken."""

    def __init__(self, port: int, name: Optional[str] = "raw", is_async: bool = True,
                 client_time: Optional[float] = None, banner: bytes = BANNER,
                 banner_split: int = 0, banner_pause: float = 0.0) -> None:
        self.name = name
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=5)
        self.reader = PacketReader()
        self.welcome: Optional[MOOSMsg] = None
        self.closed = False
        self._backlog: List[List[MOOSMsg]] = []  # packets read past a sync() point
        if name is not None:
            if banner_split:  # the banner in two TCP segments, ``banner_pause`` s apart
                self.sock.sendall(banner[:banner_split])
                time.sleep(banner_pause)
                banner = banner[banner_split:]
            self.sock.sendall(banner)
            key = "asynchronous" if is_async else ""
            self.send(MOOSMsg("i", "S", key, string=name,
                              time=time.time() if client_time is None else client_time))
            first = self.packets(count=1, timeout=3)
            assert first and len(first[0]) == 1, f"no handshake reply for {name!r}: {first}"
            self.welcome = first[0][0]

    def __enter__(self) -> "RawClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self.sock.close()

    def send(self, *msgs: MOOSMsg) -> None:
        self.sock.sendall(encode_packet(list(msgs)))

    def send_raw(self, data: bytes) -> None:
        self.sock.sendall(data)

    def notify(self, key: str, value, t: float = -1.0, aux: str = "") -> None:
        t = time.time() if t == -1.0 else t
        if isinstance(value, (bytes, bytearray)):
            msg = MOOSMsg("N", "B", key, string=bytes(value), time=t)
        elif isinstance(value, str):
            msg = MOOSMsg("N", "S", key, string=value, time=t)
        else:
            msg = MOOSMsg("N", "D", key, double=float(value), time=t)
        msg.src, msg.src_aux = self.name, aux
        self.send(msg)

    def register(self, key: str, interval: float = 0.0) -> None:
        self.send(MOOSMsg("R", "D", key, double=interval, src=self.name))

    def wildcard(self, spec: str, kind: str = "*") -> None:
        self.send(MOOSMsg(kind, "S", self.name, string=spec, src=self.name))

    def request(self, key: str) -> None:
        self.send(MOOSMsg("Q", "S", key, id=-2, src=self.name))

    def timing(self, t: Optional[float] = None) -> None:
        self.send(MOOSMsg("T", "D", "_async_timing", double=0.0,
                          time=time.time() if t is None else t))

    def sync(self, timeout: float = 2.0) -> List[MOOSMsg]:
        """Wait until the DB has processed everything sent so far; return the mail that came with it.

        A VAR_SUMMARY request is answered in the reply to its own packet, so its answer marks the
        point where every earlier message of this connection has been handled.
        """
        self.request("VAR_SUMMARY")
        got: List[MOOSMsg] = []
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not self.closed:
            packets = self.packets(count=1, timeout=0.1)
            for i, packet in enumerate(packets):
                for msg in packet:
                    if msg.key == "VAR_SUMMARY" and msg.id == -2:
                        self._backlog = packets[i + 1:] + self._backlog
                        return got
                    got.append(msg)
        raise AssertionError(f"{self.name}: no VAR_SUMMARY answer within {timeout} s")

    def packets(self, count: Optional[int] = None, timeout: float = 0.3) -> List[List[MOOSMsg]]:
        """Packets received until ``count`` arrived, the socket closed, or ``timeout`` s of quiet."""
        out, self._backlog = self._backlog, []
        self.sock.settimeout(timeout)
        while count is None or len(out) < count:
            try:
                data = self.sock.recv(1 << 20)
            except socket.timeout:
                break
            except ConnectionResetError:
                data = b""
            if not data:
                self.closed = True
                break
            out.extend(self.reader.feed(data))
        return out

    def mail(self, count: Optional[int] = None, timeout: float = 0.3) -> List[MOOSMsg]:
        """Messages of the next packets, flattened."""
        return [m for p in self.packets(count, timeout) for m in p]

    def is_closed_by_peer(self, timeout: float = 2.0) -> bool:
        """True once the DB has closed this socket (any data before the close is discarded)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not self.closed:
            self.packets(timeout=0.05)
        return self.closed


def round_trip(port: int, tag: str) -> float:
    """A fresh publisher and subscriber exchange one value; returns it (the DB still works)."""
    with RawClient(port, f"rt_sub_{tag}") as sub, RawClient(port, f"rt_pub_{tag}") as pub:
        sub.register(f"RT_{tag}")
        sub.sync()
        pub.notify(f"RT_{tag}", 42.0)
        pub.sync()
        got = [m for m in sub.sync() if m.key == f"RT_{tag}"]
        assert got, "the DB did not deliver a fresh round trip"
        return got[-1].double


@contextlib.contextmanager
def running_db(community: str) -> Iterator[int]:
    """A real MOOSDB on a free 127.0.0.1 port for one test; the time warp is reset afterwards."""
    db = MOOSDB(port=0, community=community)
    with db.running_in_thread() as port:
        yield port
    set_time_warp(1.0)
