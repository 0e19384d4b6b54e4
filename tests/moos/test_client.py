"""The real client against real bytes: a scripted peer plays the spec's captured server traffic,
and (once it exists) the real MOOSDB serves connect, mail, wildcards, Poison and reconnects."""
import socket
import threading
import time

import pytest

from moos_missions.moos import codec, moostime
from moos_missions.moos.client import AsyncClient
from moos_missions.moos.codec import MOOSMsg, PacketReader
from moos_missions.moos.db import MOOSDB
from tests.moos.test_codec import PUSHED, WELCOME


@pytest.fixture(autouse=True)
def clean_clock():
    """Warp and skew are process-wide, as in MOOS: every test starts from real time."""
    moostime.set_time_warp(1.0)
    moostime.set_skew(0.0)
    yield
    moostime.set_time_warp(1.0)
    moostime.set_skew(0.0)


@pytest.fixture
def db():
    """A real MOOSDB (ours) on a free loopback port; yields the port."""
    server = MOOSDB(port=0, community="probe")
    with server.running_in_thread() as port:
        yield port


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


def _payload(i: int) -> bytes:
    return bytes([i % 256]) * 2 ** 20


def test_full_outbox_refuses_or_blocks_and_never_drops(peer_client):
    peer, client = peer_client()  # the peer stops reading after the handshake
    assert client.wait_until_connected(2.0)
    client.outbox_limit = 4
    accepted, deadline = 0, time.monotonic() + 5
    while time.monotonic() < deadline:  # 1 MB each: the socket buffers fill, then the outbox
        if client.post(MOOSMsg("N", "B", key="BIG", string=_payload(accepted))):
            accepted += 1
        else:
            time.sleep(0.2)
            if client.unsent == 4:  # still full: the writer is stuck in send
                break
    else:
        pytest.fail("the outbox never filled")
    t0 = time.monotonic()
    assert client.post(MOOSMsg("N", "D", key="LATE", double=1.0)) is False  # "reject": at once
    assert time.monotonic() - t0 < 0.1
    client.outbox_policy, client.outbox_block_timeout = "block", 0.3
    t0 = time.monotonic()
    assert client.post(MOOSMsg("N", "D", key="LATE", double=1.0)) is False
    assert time.monotonic() - t0 >= 0.3
    # the peer reads again: every accepted message arrives, in order, intact
    client.outbox_block_timeout = 5.0
    drain = threading.Thread(target=peer.read_until, args=(
        lambda p: any(m.key == "AFTER" for m in p), 10.0))
    drain.start()
    assert client.post(MOOSMsg("N", "D", key="AFTER", double=2.0)) is True  # blocks, then fits
    drain.join()
    big = [m for p in peer.packets for m in p if m.key == "BIG"]
    assert [m.id for m in big] == list(range(accepted))
    assert all(m.string == _payload(m.id) for m in big)
    assert client.dropped_outbox == 0 and "LATE" not in [m.key for p in peer.packets for m in p]


def _engine(port: int, name: str, register=()) -> AsyncClient:
    """A connected client whose registrations the DB has already handled (no sleep-and-hope)."""
    client = AsyncClient()
    registered = threading.Event()

    def on_connect() -> bool:
        ok = all(client.post(MOOSMsg("R", "D", key=k, double=0.0)) for k in register)
        registered.set()
        return ok

    client.on_connect = on_connect
    client.run("127.0.0.1", port, name)
    assert client.wait_until_connected(2.0)
    if register:
        assert registered.wait(3.0)  # on-connect runs on the writer thread, after "connected"
        _wait_registered(client, name)
    return client


def _wait_registered(client: AsyncClient, name: str, timeout: float = 3.0) -> None:
    """Until an echo of our own comes back: the DB handles one connection's messages in order, so
    the registrations posted before it are in force. The echo is fetched away, no other mail is."""
    probe = "READY_" + name
    assert client.post(MOOSMsg("R", "D", key=probe, double=0.0))
    assert client.post(MOOSMsg("N", "D", key=probe, double=1.0))
    deadline, mail = time.monotonic() + timeout, []
    while not any(m.key == probe for m in mail):
        assert time.monotonic() < deadline, f"{name}: the DB never echoed {probe}"
        time.sleep(0.005)
        mail += client.fetch()
    assert all(m.key == probe for m in mail), "mail arrived before the test published any"


def test_nice_close_flushes_the_outbox(db):
    sub = _engine(db, "sub", register=["FLUSH"])
    pub = _engine(db, "pub")
    try:
        for i in range(300):
            assert pub.post(MOOSMsg("N", "D", key="FLUSH", double=float(i)))
        pub.close(nice=True)
        deadline, got = time.monotonic() + 3, []
        while len(got) < 300 and time.monotonic() < deadline:
            got += sub.fetch()
            time.sleep(0.01)
        assert [m.double for m in got] == [float(i) for i in range(300)]
    finally:
        sub.close()
        pub.close()


def test_overfull_inbox_keeps_the_newest_and_says_so(db, caplog):
    sub = _engine(db, "sub", register=["FLOOD"])
    sub.inbox_limit = 10
    pub = _engine(db, "pub")
    try:
        for i in range(30):  # one at a time, so each arrives in its own packet
            pub.post(MOOSMsg("N", "D", key="FLOOD", double=float(i)))
            deadline = time.monotonic() + 2
            while sub.unread + sub.dropped_inbox <= i and time.monotonic() < deadline:
                time.sleep(0.001)
        assert sub.unread == 10 and sub.dropped_inbox == 20
        assert [m.double for m in sub.fetch()] == [float(i) for i in range(20, 30)]
        assert "discarded the 1 oldest" in caplog.text

    finally:
        sub.close()
        pub.close()


def test_a_packet_bigger_than_the_inbox_is_kept_whole(peer_client):
    peer, client = peer_client()
    client.inbox_limit = 2
    assert client.wait_until_connected(2.0)
    peer.conn.sendall(codec.encode_packet([MOOSMsg("N", "D", key="OLD", double=-1.0)]))
    deadline = time.monotonic() + 2
    while client.unread < 1 and time.monotonic() < deadline:
        time.sleep(0.01)
    peer.conn.sendall(codec.encode_packet(
        [MOOSMsg("N", "D", key="NEW", double=float(i)) for i in range(5)]))
    while client.dropped_inbox < 1 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert [m.double for m in client.fetch()] == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert client.dropped_inbox == 1


def test_mail_survives_a_lost_link_and_the_client_reconnects(db):
    sub = _engine(db, "sub", register=["KEEP"])
    pub = _engine(db, "pub")
    try:
        pub.post(MOOSMsg("N", "D", key="KEEP", double=1.0))
        deadline = time.monotonic() + 3
        while not sub.unread and time.monotonic() < deadline:
            time.sleep(0.01)
        sub._sock.shutdown(socket.SHUT_RDWR)  # the link dies under the client
        while sub.connected and time.monotonic() < deadline:
            time.sleep(0.01)
        assert [m.double for m in sub.fetch()] == [1.0]
        assert sub.wait_until_connected(3.0)  # and it comes back by itself
    finally:
        sub.close()
        pub.close()


def test_a_message_that_cannot_be_encoded_is_refused_at_post(peer_client):
    peer, client = peer_client()
    assert client.wait_until_connected(2.0)
    with pytest.raises(codec.ProtocolError, match="msg_type"):
        client.post(MOOSMsg("NN", "D", key="BAD"))
    assert client.unsent == 0
    assert client.post(MOOSMsg("N", "D", key="GOOD", double=1.0))  # the writer lives on
    packets = peer.read_until(lambda p: any(m.key == "GOOD" for m in p))
    assert [m.id for p in packets for m in p if m.key == "GOOD"] == [0]


def test_posts_from_many_threads_all_arrive_in_id_order(peer_client):
    peer, client = peer_client()
    assert client.wait_until_connected(2.0)
    client.outbox_policy, client.outbox_block_timeout = "block", 5.0

    def publish(thread: int) -> None:
        for i in range(500):
            assert client.post(MOOSMsg("N", "D", key=f"T{thread}", double=float(i)))

    threads = [threading.Thread(target=publish, args=(t,)) for t in range(4)]
    for t in threads:
        t.start()
    packets = peer.read_until(lambda _: sum(m.key.startswith("T") for q in peer.packets
                                            for m in q) >= 2000, timeout=10.0)
    for t in threads:
        t.join()
    sent = [m for p in packets for m in p if m.key.startswith("T")]
    assert [m.id for m in sent] == list(range(2000))
    for thread in range(4):
        assert [m.double for m in sent if m.key == f"T{thread}"] == [float(i) for i in range(500)]
    assert client.unsent == 0


def test_a_silent_link_is_declared_dead_and_the_client_reconnects():
    """A DB that stops answering (a link dropped without a FIN) must not look connected forever:
    after ``link_timeout`` s without a byte the client hangs up and connects again."""
    peer = ScriptedPeer(WELCOME)
    client = AsyncClient()
    client.link_timeout = 0.5
    client.run("127.0.0.1", peer.port, "probe_a")
    try:
        peer.accept()  # handshake answered, then silence: no timing echo, ever
        assert client.wait_until_connected(2.0)
        first = peer.conn
        deadline = time.monotonic() + 3.0
        while client.connected and time.monotonic() < deadline:
            time.sleep(0.02)
        assert not client.connected
        peer.accept()  # the client came back on a new connection and handshook again
        assert peer.conn is not first and client.wait_until_connected(2.0)
    finally:
        client.close(nice=False)
        peer.close()


def test_a_db_that_echoes_timing_keeps_the_link_alive(db):
    client = AsyncClient()
    client.link_timeout = 3.0  # a few timing periods (1-1.33 s each)
    hang_ups = []
    client.on_disconnect = lambda: hang_ups.append(time.monotonic())
    client.run("127.0.0.1", db, "keeper")
    try:
        assert client.wait_until_connected(2.0)
        time.sleep(4.0)  # longer than the timeout: only the DB's timing echoes keep the link up
        assert client.connected and hang_ups == []
    finally:
        client.close(nice=False)


def test_pymoos_set_link_timeout_checks_its_argument():
    from moos_missions.moos import pymoos

    comms = pymoos.comms()
    assert comms.set_link_timeout(2.5) and comms._client.link_timeout == 2.5
    assert comms.set_link_timeout(None) and comms._client.link_timeout is None
    assert not comms.set_link_timeout(0) and not comms.set_link_timeout(float("nan"))
    assert comms._client.link_timeout is None


class _RecordingSocket(socket.socket):
    """A real socket that remembers the buffers it read into and refuses plain recv()."""

    def __init__(self, sock: socket.socket) -> None:
        timeout = sock.gettimeout()
        super().__init__(sock.family, sock.type, sock.proto, fileno=sock.detach())
        self.settimeout(timeout)
        self.buffers: list = []

    def recv_into(self, buffer, nbytes: int = 0, flags: int = 0) -> int:
        self.buffers.append(buffer)
        return super().recv_into(buffer, nbytes, flags)

    def recv(self, *args):
        raise AssertionError("recv() allocates a fresh buffer per call")


def test_the_reader_reads_every_packet_into_one_buffer_per_connection(db, monkeypatch):
    """A fresh RECV_SIZE buffer per recv(), shrunk to what came, fragmented the heap of a process
    with many reader threads: 45 MB in the 10-minute soak (issue 14)."""
    from moos_missions.moos import client as client_module
    made = []
    connect = socket.create_connection

    def recording(*args, **kwargs):
        made.append(_RecordingSocket(connect(*args, **kwargs)))
        return made[-1]

    monkeypatch.setattr(client_module.socket, "create_connection", recording)
    sub, pub = AsyncClient(), AsyncClient()
    got = []
    sub.on_connect = lambda: sub.post(MOOSMsg(codec.REGISTER, codec.DOUBLE, key="RX", double=0.0))
    sub.on_mail = lambda: got.extend(m.double for m in sub.fetch() if m.key == "RX")
    pub.on_connect = lambda: True
    try:
        sub.run("127.0.0.1", db, "rx_sub")
        pub.run("127.0.0.1", db, "rx_pub")
        assert sub.wait_until_connected(5.0) and pub.wait_until_connected(5.0)
        time.sleep(0.3)  # the registration in force
        for i in range(200):
            assert pub.post(MOOSMsg(codec.NOTIFY, codec.DOUBLE, key="RX", double=float(i)))
            if i % 20 == 19:
                time.sleep(0.02)  # several packets, several reads
        deadline = time.monotonic() + 5.0
        while len(got) < 200 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert got == [float(i) for i in range(200)]
        reads = made[0].buffers
        assert len(reads) >= 3
        assert all(b is reads[0] for b in reads) and len(reads[0]) == client_module.RECV_SIZE
    finally:
        sub.close(nice=False)
        pub.close(nice=False)
