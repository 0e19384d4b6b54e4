"""Our MOOSDB survives every hostile or broken client of moos_protocol.md Appendix B.6.

The real DB aborts on three of these and stops accepting clients on two; ours drops only the
offender. Each case runs on a fresh DB with a bystander publisher and subscriber connected, and
afterwards checks that the bystanders still exchange mail, that a stored value is unchanged and that
a brand-new pub/sub pair still works.
"""
import contextlib
import socket
import struct
import time

import pytest

from moos_missions.moos.codec import BANNER, MOOSMsg, encode_message, encode_packet
from moos_missions.moos.db import MOOSDB

from .db_helpers import RawClient, round_trip

TIMEOUT = 0.5  # handshake or silence timeout of the DB under attack


class Bystanders:
    """An async publisher and subscriber that were connected before the attack."""

    def __init__(self, port: int) -> None:
        self.pub = RawClient(port, "by_pub")
        self.sub = RawClient(port, "by_sub")
        self.sub.register("BY_VALUE")
        self.sub.sync()
        self.pub.notify("BY_VALUE", 17.25)
        self.pub.notify("BY_KEEP", "stored before the attack")
        self.pub.sync()
        assert [m.double for m in self.sub.sync() if m.key == "BY_VALUE"] == [17.25]

    def keep_alive(self) -> None:
        self.pub.timing()
        self.sub.timing()

    def check(self, port: int, tag: str) -> None:
        self.pub.notify("BY_VALUE", 18.5)
        self.pub.sync()
        assert [m.double for m in self.sub.sync() if m.key == "BY_VALUE"] == [18.5]
        with RawClient(port, f"check_{tag}") as c:
            c.register("BY_KEEP")
            (kept,) = [m for m in c.sync() if m.key == "BY_KEEP"]
            assert kept.string == b"stored before the attack" and kept.src == "by_pub"
        assert round_trip(port, tag) == 42.0


@contextlib.contextmanager
def _arena(**timeouts):
    server = MOOSDB(port=0, community="arena", **timeouts)
    with server.running_in_thread() as port:
        bystanders = Bystanders(port)
        yield server, bystanders
        bystanders.check(port, "after")
        bystanders.pub.close()
        bystanders.sub.close()


@pytest.fixture
def arena():
    """A DB with short handshake deadline; bystanders idle safely (5 s ClientTimeout)."""
    with _arena(handshake_timeout=TIMEOUT) as pair:
        yield pair


def _raw(port: int) -> socket.socket:
    return socket.create_connection(("127.0.0.1", port), timeout=5)


def _closed_within(sock: socket.socket, seconds: float) -> bytes:
    """Everything the DB sent before closing ``sock``; fails if it is still open after ``seconds``."""
    sock.settimeout(seconds)
    got = b""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            data = sock.recv(65536)
        except ConnectionResetError:
            return got
        except socket.timeout:
            break
        if not data:
            return got
        got += data
    raise AssertionError(f"the DB kept the socket open for more than {seconds} s")


def _handshaken(port: int, name: str) -> socket.socket:
    sock = _raw(port)
    sock.sendall(BANNER)
    sock.sendall(encode_packet([MOOSMsg("i", "S", "asynchronous", string=name, time=time.time())]))
    sock.settimeout(2)
    assert sock.recv(4096)  # the Welcome
    return sock


def _dropped(server: MOOSDB, name: str, seconds: float = 2.0) -> str:
    """The logged reason ``name`` was dropped, waiting for it."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        for who, reason in list(server.drops):
            if who.startswith(repr(name)):
                return reason
        time.sleep(0.01)
    raise AssertionError(f"{name!r} was not dropped; drops: {list(server.drops)}")


def test_garbage_banner_is_closed_without_poison(arena):
    server, _ = arena
    sock = _raw(server.port)
    sock.sendall(b"GET / HTTP/1.0\r\nHost: x\r\n\r\n".ljust(32, b"x"))
    assert _closed_within(sock, 1.0) == b""
    assert "incompatible wire protocol" in server.drops[-1][1]


def test_short_wrong_banner_held_open_is_closed_at_once(arena):
    server, _ = arena
    sock = _raw(server.port)
    sock.sendall(b"HELLO")
    start = time.monotonic()
    assert _closed_within(sock, 1.0) == b""
    assert time.monotonic() - start < TIMEOUT  # no need to wait for 32 bytes


def test_banner_in_two_segments_is_accepted(arena):
    server, _ = arena
    with RawClient(server.port, "split", banner_split=10, banner_pause=0.3) as c:
        assert c.welcome.msg_type == "W"


def test_lower_case_banner_is_accepted(arena):
    server, _ = arena
    with RawClient(server.port, "lower", banner=BANNER.lower()) as c:
        assert c.welcome.msg_type == "W"


def test_silent_connection_does_not_block_others(arena):
    server, bystanders = arena
    sock = _raw(server.port)
    start = time.monotonic()
    with RawClient(server.port, "while_held") as c:  # the real DB stalls here for as long as held
        assert c.welcome.msg_type == "W"
    assert time.monotonic() - start < 0.5
    assert _closed_within(sock, TIMEOUT + 1.0) == b""
    assert "no protocol banner" in server.drops[-1][1]


def test_banner_without_handshake_times_out_with_poison(arena):
    server, _ = arena
    sock = _raw(server.port)
    sock.sendall(BANNER)
    with RawClient(server.port, "meanwhile") as c:
        assert c.welcome.msg_type == "W"
    sent = _closed_within(sock, TIMEOUT + 1.0)
    assert b"Failed to read receive client's name" in sent


def test_partial_handshake_times_out(arena):
    server, _ = arena
    sock = _raw(server.port)
    sock.sendall(BANNER)
    packet = encode_packet([MOOSMsg("i", "S", "asynchronous", string="half", time=time.time())])
    sock.sendall(packet[:20])
    assert b"Failed to read receive client's name" in _closed_within(sock, TIMEOUT + 1.0)
    assert "half" not in server.clients


def test_client_stuck_mid_packet_is_dropped_after_client_timeout():
    with _arena(client_timeout=TIMEOUT) as (server, bystanders):
        _stuck_mid_packet(server, bystanders)


def _stuck_mid_packet(server: MOOSDB, bystanders: Bystanders) -> None:
    sock = _handshaken(server.port, "stuck")
    packet = encode_packet([MOOSMsg("N", "D", "STUCK", double=1.0, src="stuck")])
    sock.sendall(packet[:30])
    for _ in range(int(TIMEOUT / 0.1) + 5):
        time.sleep(0.1)
        bystanders.keep_alive()
    assert "stuck" not in server.clients
    assert "silence" in _dropped(server, "stuck")
    _closed_within(sock, 1.0)


def test_client_closing_mid_packet_is_removed_cleanly(arena):
    server, bystanders = arena
    bystanders.sub.register("DB_EVENT")
    bystanders.sub.sync()
    sock = _handshaken(server.port, "quitter")
    sock.sendall(encode_packet([MOOSMsg("N", "D", "Q_VAR", double=1.0, src="quitter")])[:30])
    sock.close()
    bystanders.pub.notify("NUDGE", 1.0)
    bystanders.pub.sync()
    events = [m.string for m in bystanders.sub.sync() if m.key == "DB_EVENT"]
    assert b"disconnected=quitter" in events and "quitter" not in server.clients


def test_empty_packet_gets_no_reply_and_client_stays(arena):
    server, _ = arena
    with RawClient(server.port, "empty") as c:
        c.send_raw(struct.pack("<iiB", 9, 0, 0))
        assert c.packets(timeout=0.3) == []
        assert "empty" in server.clients
        c.notify("EMPTY_OK", 1.0)
        c.register("EMPTY_OK")
        assert [m.double for m in c.sync() if m.key == "EMPTY_OK"] == [1.0]


def test_packet_claiming_more_messages_than_it_holds(arena):
    server, bystanders = arena
    with RawClient(server.port, "liar") as c:
        body = encode_message(MOOSMsg("N", "D", "LIAR_VALUE", double=3.0, src="liar", time=1.0))
        c.send_raw(struct.pack("<iiB", 9 + len(body), 3, 0) + body)
        assert c.is_closed_by_peer()
    assert "message 2 of 3" in _dropped(server, "liar")
    with RawClient(server.port, "reader") as r:  # the one good message was kept, as the real DB does
        r.register("LIAR_VALUE")
        assert [m.double for m in r.sync() if m.key == "LIAR_VALUE"] == [3.0]


def _packet_with_string_length(length: int) -> bytes:
    msg = bytearray(encode_message(MOOSMsg("N", "S", "BOGUS", string=b"abcd", src="x")))
    struct.pack_into("<i", msg, len(msg) - 8, length)  # the string value's length prefix
    return struct.pack("<iiB", 9 + len(msg), 1, 0) + bytes(msg)


@pytest.mark.parametrize("length", [0x7FFFFFF0, -1], ids=["huge", "minus_one"])
def test_bogus_string_length_drops_only_the_sender(arena, length):
    server, _ = arena
    sock = _handshaken(server.port, f"bogus_{length}")
    sock.sendall(_packet_with_string_length(length))
    _closed_within(sock, 1.0)
    assert "string value length" in _dropped(server, f"bogus_{length}")


@pytest.mark.parametrize("length, tail", [(0, 64), (-100, 256)], ids=["zero", "minus_100"])
def test_bogus_packet_length_drops_only_the_sender(arena, length, tail):
    server, _ = arena
    sock = _handshaken(server.port, f"len_{length}")
    sock.sendall(struct.pack("<i", length) + bytes(range(256))[:tail])
    _closed_within(sock, 1.0)
    assert "below the 9-byte header" in _dropped(server, f"len_{length}")


def test_gigabyte_packet_length_is_refused_before_allocating(arena):
    server, _ = arena
    sock = _handshaken(server.port, "giga")
    sock.sendall(struct.pack("<iiB", 2 ** 30, 1, 0) + b"\0" * 1024)
    _closed_within(sock, 1.0)
    assert "exceeds" in _dropped(server, "giga")


def test_client_that_stops_reading_is_dropped_and_others_go_on():
    with _arena(send_timeout=0.5, send_queue_limit=4 * 2 ** 20) as (server, bystanders):
        port = server.port
        lazy = socket.create_connection(("127.0.0.1", port))
        lazy.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        lazy.sendall(BANNER)
        lazy.sendall(encode_packet([MOOSMsg("i", "S", "asynchronous", string="lazy",
                                            time=time.time())]))
        lazy.sendall(encode_packet([MOOSMsg("R", "D", "FLOOD", double=0.0, src="lazy")]))
        blob = b"\xab" * 200_000
        start = time.monotonic()
        with RawClient(port, "flooder") as f:
            while "lazy" in server.clients and time.monotonic() - start < 5:
                f.notify("FLOOD", blob)
                bystanders.keep_alive()
                time.sleep(0.005)
        assert "lazy" not in server.clients
        assert "reading" in _dropped(server, "lazy")
        lazy.close()
