"""The real client against real bytes: a scripted peer plays the spec's captured server traffic,
and (once it exists) the real MOOSDB serves connect, mail, wildcards, Poison and reconnects."""
import socket
import threading
import time

import pytest

from moos_missions.moos import codec, moostime
from moos_missions.moos.client import AsyncClient
from moos_missions.moos.codec import MOOSMsg, PacketReader
from tests.moos.test_codec import PUSHED, WELCOME


@pytest.fixture(autouse=True)
def clean_clock():
    """Warp and skew are process-wide, as in MOOS: every test starts from real time."""
    moostime.set_time_warp(1.0)
    moostime.set_skew(0.0)
    yield
    moostime.set_time_warp(1.0)
    moostime.set_skew(0.0)


class ScriptedPeer:
    """A listening socket on 127.0.0.1 that reads what the client sends and replies with given bytes."""

    def __init__(self, reply: bytes) -> None:
        self.reply = reply
        self.listener = socket.socket()
        self.listener.bind(("127.0.0.1", 0))
        self.listener.listen(4)
        self.listener.settimeout(5)
        self.port = self.listener.getsockname()[1]
        self.conn = None
        self.banner = b""
        self.hello = b""
        self.reader = PacketReader()
        self.packets = []

    def accept(self) -> None:
        self.conn, _ = self.listener.accept()
        self.conn.settimeout(5)
        while len(self.banner) < 32:
            self.banner += self.conn.recv(32 - len(self.banner))
        while True:
            data = self.conn.recv(4096)
            self.hello += data
            if len(self.hello) >= 4 and len(self.hello) >= int.from_bytes(self.hello[:4], "little"):
                break
        self.conn.sendall(self.reply)

    def read_until(self, predicate, timeout: float = 3.0) -> list:
        deadline = time.monotonic() + timeout
        while not any(predicate(p) for p in self.packets) and time.monotonic() < deadline:
            self.conn.settimeout(max(0.01, deadline - time.monotonic()))
            try:
                data = self.conn.recv(65536)
            except socket.timeout:
                break
            if not data:
                break
            self.packets += self.reader.feed(data)
        return self.packets

    def close(self) -> None:
        if self.conn:
            self.conn.close()
        self.listener.close()


@pytest.fixture
def peer_client():
    made = []

    def make(reply: bytes = WELCOME, name: str = "probe_a", quiet: bool = False):
        peer = ScriptedPeer(reply)
        client = AsyncClient()
        client.quiet = quiet
        client.on_connect = lambda: True
        client.run("127.0.0.1", peer.port, name)
        peer.accept()
        made.append((peer, client))
        return peer, client

    yield make
    for peer, client in made:
        client.close(nice=False)
        peer.close()


def test_handshake_bytes_match_the_capture(peer_client):
    before = moostime.local_time()
    peer, client = peer_client()
    assert peer.banner == codec.BANNER
    assert len(peer.hello) == 82  # the captured size for name "probe_a"
    (hello,) = codec.decode_packet(peer.hello)
    assert (hello.msg_type, hello.data_type, hello.key, hello.text) == ("i", "S", "asynchronous",
                                                                       "probe_a")
    assert (hello.id, hello.double, hello.double2, hello.src, hello.community) == (-1, -1.0, -1.0,
                                                                                 "", "")
    assert before <= hello.time <= moostime.local_time()
    assert client.wait_until_connected(2.0)
    assert client.community == "probecomm" and client.db_hostname == "vm"


def test_quiet_client_takes_the_welcome_skew(peer_client):
    peer, client = peer_client(quiet=True)
    assert client.wait_until_connected(2.0)
    assert moostime.get_skew() == pytest.approx(3.1033, abs=1e-4)
    assert moostime.moos_time() - moostime.local_time() == pytest.approx(3.1033, abs=1e-3)


def test_same_host_welcome_turns_correction_off(peer_client):
    welcome = MOOSMsg("W", "D", double=0.25, string="asynchronous",
                      src_aux=f"hostname={socket.gethostname()}", community="here")
    peer, client = peer_client(codec.encode_packet([welcome]))
    assert client.wait_until_connected(2.0)
    assert moostime.get_skew() == 0.0 and client.community == "here"


def test_timing_first_then_notifies_with_counting_ids(peer_client):
    peer, client = peer_client()
    assert client.wait_until_connected(2.0)
    for value in (1.0, 2.0):
        assert client.post(MOOSMsg("N", "D", key="X", double=value))
    packets = peer.read_until(lambda p: any(m.key == "X" and m.double == 2.0 for m in p))
    first = packets[0][0]
    assert (first.msg_type, first.key, first.src, first.id, first.double, first.double2) == (
        "T", "_async_timing", "", -1, 0.0, -1.0)
    sent = [m for p in packets for m in p if m.key == "X"]
    assert [(m.src, m.id, m.double) for m in sent] == [("probe_a", 0, 1.0), ("probe_a", 1, 2.0)]
    assert all(abs(m.time - moostime.moos_time()) < 1.0 for m in sent)


def test_idle_client_sends_timing_heartbeats(peer_client):
    peer, client = peer_client()
    packets = peer.read_until(lambda p: False, timeout=2.5)
    timings = [p for p in packets if p[0].msg_type == "T"]
    assert len(timings) >= 2 and all(len(p) == 1 for p in timings)


def test_pushed_mail_reaches_fetch_via_the_reader_thread(peer_client):
    peer, client = peer_client()
    got = threading.Event()
    threads = []
    client.on_mail = lambda: (threads.append(threading.current_thread().name), got.set())
    assert client.wait_until_connected(2.0)
    peer.conn.sendall(PUSHED)
    assert got.wait(2.0)
    (mail,) = client.fetch()
    assert (mail.key, mail.double, mail.src, mail.community, mail.id) == ("FOO", 3.25, "probe_b",
                                                                          "probecomm", 0)
    assert threads == ["moos-reader-probe_a"]
    assert client.fetch() == []


def test_timing_echo_updates_the_skew(peer_client):
    peer, client = peer_client(quiet=True)
    assert client.wait_until_connected(2.0)
    start = moostime.get_skew()
    now = moostime.local_time()
    echo = MOOSMsg("T", "D", key="_async_timing", time=now, double=now + 10.0, double2=0.0)
    for _ in range(2):  # the first packet after the Welcome is never used for skew
        peer.conn.sendall(codec.encode_packet([echo]))
    deadline = time.monotonic() + 2
    while moostime.get_skew() == start and time.monotonic() < deadline:
        time.sleep(0.01)
    # one filtered sample of ~10 s on top of the Welcome's 3.1 s skew
    assert moostime.get_skew() == pytest.approx(0.9 * start + 0.1 * 10.0, abs=0.05)


def test_poison_means_no_connection_and_no_retry(peer_client):
    poison = MOOSMsg("K", "S", string='A client of this name ("probe_a") already exists')
    peer, client = peer_client(codec.encode_packet([poison]))
    assert client.wait_until_connected(2000 / 1000) is False
    assert client.running and "already exists" in client.poison_reason
    peer.listener.settimeout(1.3)
    with pytest.raises(socket.timeout):
        peer.listener.accept()


def test_a_raising_callback_is_logged_and_the_client_carries_on(peer_client, caplog):
    peer, client = peer_client()
    calls = []

    def bad():
        calls.append(1)
        raise ZeroDivisionError("user bug")

    client.on_mail = bad
    assert client.wait_until_connected(2.0)
    peer.conn.sendall(PUSHED + PUSHED)
    deadline = time.monotonic() + 2
    while len(calls) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert len(calls) == 2 and "on-mail callback raised" in caplog.text
    assert client.connected and len(client.fetch()) == 2
