"""Our MOOSDB and client under the faults of a field day, each run bounded (issue 14).

Slow readers, SIGKILLed clients, a DB killed and restarted under 20 clients, a WiFi link gone
silent (a 127.0.0.1 proxy that stops reading both ways) shorter and longer than link_timeout,
clock skew beyond MOOS's limits, and 200 clients connecting at once. The promises checked here are
written down in docs/MOOS_GUARANTEES.md.
"""
import subprocess
import sys
import threading
import time

import pytest

from moos_missions.moos import moostime, pymoos
from moos_missions.moos.codec import MOOSMsg
from tests.moos.db_helpers import RawClient
from tests.moos.fault_helpers import (DBProcess, Proxy, Publisher, Subscriber, in_order_once,
                                      rss_mb, wait_until)


def _closed_by_peer(raw: RawClient, timeout: float) -> bool:
    """Read (and throw away) until the DB closes the socket; False if it is still open at timeout."""
    raw.sock.settimeout(0.2)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if not raw.sock.recv(1 << 20):
                return True
        except TimeoutError:
            continue
        except OSError:
            return True
    return False


def _proc_names(comms) -> str:
    replies = comms.server_request("PROC_SUMMARY", 3.0)
    assert replies is not None, "no PROC_SUMMARY reply"
    return " ".join(m.string() for m in replies)


class _Strings(Subscriber):
    """A subscriber whose values are "seq,..." strings."""

    def _on_mail(self) -> bool:
        with self._lock:
            for msg in self.comms.fetch():
                if msg.key() in self.got:
                    self.got[msg.key()].append(int(msg.string().split(",")[0]))
        return True


@pytest.mark.slow
def test_a_subscriber_that_stops_reading_is_dropped_and_nobody_else_notices():
    with DBProcess(send_queue_limit=1 << 20, send_timeout=2.0) as db:
        slow = RawClient(db.port, name="slow")
        slow.register("BIG")
        good = _Strings(db.port, "good", ["BIG"])
        wait_until(lambda: good.connects, 5, "the good subscriber connects")
        time.sleep(0.3)
        base = rss_mb(db.pid)
        pub = pymoos.comms()
        pub.set_on_connect_callback(lambda: True)
        pub.run("127.0.0.1", db.port, "pub")
        assert pub.wait_until_connected(3000)
        pad = "x" * 8000
        sent = 0
        try:
            # ~20 MB over a few s, which a reading client takes easily, for one that reads
            # nothing: far past its 1 MiB queue and the socket buffers
            while sent < 2500:
                if pub.notify("BIG", "%d,%s" % (sent, pad), -1):
                    sent += 1
                time.sleep(0.001)
            dropped = _closed_by_peer(slow, timeout=8.0)
            wait_until(lambda: len(good.got["BIG"]) >= sent, 10, "the good subscriber has all")
            names = _proc_names(pub)
            growth = rss_mb(db.pid) - base
        finally:
            pub.close(True)
            good.close()
            slow.close()
    assert dropped, "the DB kept a client that reads nothing"
    assert "slow" not in names and "good" in names
    assert good.seqs("BIG") == list(range(sent))
    assert growth < 40, "the DB grew %.1f MB for a client that reads nothing" % growth


_PUB_CHILD = """
import sys, time
from moos_missions.moos import pymoos
comms = pymoos.comms()
comms.set_on_connect_callback(lambda: True)
comms.run("127.0.0.1", int(sys.argv[1]), "victim")
assert comms.wait_until_connected(5000)
seq = 0
while True:
    if comms.notify("STREAM", float(seq), -1):
        seq += 1
    time.sleep(0.0005)
"""


def test_a_sigkilled_client_leaves_only_whole_messages_and_its_name_free():
    with DBProcess() as db:
        sub = Subscriber(db.port, "watcher", ["STREAM", "OTHER"])
        other = Publisher(db.port, "bystander", "OTHER", rate=200)
        wait_until(lambda: sub.connects and other.connects, 5, "connected")
        time.sleep(0.3)
        other.start()
        child = subprocess.Popen([sys.executable, "-c", _PUB_CHILD, str(db.port)])
        try:
            sub.wait_for("STREAM", 500, timeout=20)
            child.kill()  # SIGKILL, mid-stream
            child.wait(5)
            time.sleep(0.3)
            got = sub.seqs("STREAM")
            before = len(sub.seqs("OTHER"))
            # the DB has forgotten the dead client: its name can be taken again at once
            again = pymoos.comms()
            again.run("127.0.0.1", db.port, "victim")
            assert again.wait_until_connected(3000), "the dead client's name is still held"
            names = _proc_names(again)
            again.close(True)
            wait_until(lambda: len(sub.seqs("OTHER")) > before + 50, 5, "the bystander goes on")
        finally:
            if child.poll() is None:
                child.kill()
                child.wait(5)
            other.close()
            sub.close()
    assert got == list(range(len(got))), "a killed client's stream must be a gapless prefix"
    assert names.count("victim") == 1
    seqs = sub.seqs("OTHER")
    assert seqs == list(range(len(seqs)))


@pytest.mark.slow
def test_db_killed_and_restarted_under_20_clients():
    """10 publishers and 10 subscribers: all reconnect and re-register, and every value accepted
    by notify reaches every subscriber unless the publisher counted it as unconfirmed."""
    db = DBProcess(client_timeout=5.0)
    pubs, subs = [], []
    try:
        pubs = [Publisher(db.port, "pub%d" % i, "V%d" % i, rate=50) for i in range(10)]
        subs = [Subscriber(db.port, "sub%d" % i, ["V%d" % j for j in range(10)]) for i in range(10)]
        wait_until(lambda: all(c.connects for c in pubs + subs), 10, "20 clients connect")
        time.sleep(0.5)
        for p in pubs:
            p.start()
        time.sleep(1.5)
        killed_at = time.time()
        db.kill()
        time.sleep(1.0)
        db.start()  # same port
        wait_until(lambda: all(len(c.connects) == 2 for c in pubs + subs), 10,
                   "all 20 reconnect (on_connect called again)")
        settled = max(c.connects[1] for c in subs) + 0.5  # re-registrations in force
        time.sleep(2.0)
        for p in pubs:
            p.stop()
        time.sleep(1.0)
    finally:
        for c in pubs + subs:
            c.close()
        db.kill()
    for p in pubs:
        before = [s for s, t in p.accepted if t < killed_at - 0.05]
        after = [s for s, t in p.accepted if t > settled]
        assert after, "%s posted nothing after the restart" % p.var
        assert p.refused > 0  # notify said no while the DB was down: those were never sent
        for s in subs:
            got = s.seqs(p.var)
            assert in_order_once(got), (s.variables, p.var)
            missing = set(before) - set(got)
            assert len(missing) <= p.unconfirmed, (p.var, len(missing), p.unconfirmed)
            assert set(after) <= set(got), "%s: lost after the restart" % p.var
        print("%s: %d accepted, %d refused while down, %d unconfirmed at the kill"
              % (p.var, len(p.accepted), p.refused, p.unconfirmed))


def _link_case(hold: float, link_timeout: float, client_timeout: float, after: float):
    with DBProcess(client_timeout=client_timeout) as db, Proxy(db.port) as proxy:
        sub = Subscriber(db.port, "shore", ["NAV"])  # direct: only the boat's link fails
        boat = Publisher(proxy.port, "boat", "NAV", rate=50, link_timeout=link_timeout)
        try:
            wait_until(lambda: sub.connects and boat.connects, 5, "connected")
            time.sleep(0.3)
            boat.start()
            time.sleep(0.5)
            proxy.hold = True
            held_at = time.time()
            time.sleep(hold)
            proxy.hold = False
            resumed_at = time.time()
            time.sleep(after)
            boat.stop()
            time.sleep(1.0)
            got = sub.seqs("NAV")
        finally:
            boat.close()
            sub.close()
    return boat, got, held_at, resumed_at


def test_a_link_silent_for_less_than_link_timeout_loses_nothing():
    boat, got, _, _ = _link_case(hold=1.0, link_timeout=2.5, client_timeout=4.0, after=1.0)
    assert len(boat.connects) == 1, "the client must not give up on a short silence"
    assert got == [s for s, _ in boat.accepted], "delayed, never lost, duplicated or reordered"
    assert boat.refused == 0


@pytest.mark.slow
def test_a_link_silent_for_longer_than_link_timeout_reconnects_and_says_what_may_be_lost():
    boat, got, held_at, resumed_at = _link_case(hold=4.0, link_timeout=1.5, client_timeout=2.5,
                                                   after=2.5)
    assert len(boat.connects) == 2, "the client declares the link dead and reconnects"
    assert in_order_once(got)
    accepted = [s for s, _ in boat.accepted]
    missing = set(accepted) - set(got)
    # whatever was accepted but never arrived was counted, never silently lost
    assert len(missing) <= boat.unconfirmed, (len(missing), boat.unconfirmed)
    print("silent %.1f s: %d accepted, %d delivered, %d missing, %d unconfirmed, %d refused"
          % (resumed_at - held_at, len(accepted), len(got), len(missing), boat.unconfirmed,
             boat.refused))
    assert boat.refused > 0  # while reconnecting notify said no
    later = [s for s, t in boat.accepted if t > boat.connects[1] + 0.2]
    assert later and set(later) <= set(got)


def _mail(raw: RawClient, key: str, timeout: float = 5.0) -> MOOSMsg:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for packet in raw.packets(timeout=0.2):
            for msg in packet:
                if msg.key == key:
                    return msg
    raise AssertionError("no %s within %g s" % (key, timeout))


@pytest.fixture
def skewed_clock(monkeypatch):
    """This process's clock an hour fast (the DB, a child process, keeps the true one)."""

    class Clock:
        @staticmethod
        def time():
            return time.time() + 3600.0

    monkeypatch.setattr(moostime, "_time", Clock)
    yield
    moostime.set_skew(0.0)


def test_clock_skew_beyond_moos_limits_is_corrected_or_flagged(skewed_clock):
    with DBProcess() as db:
        raw = RawClient(db.port, name="truth")  # the DB's own clock
        raw.register("SKEWED")
        raw.register("RAW")
        raw.sync()
        corrected = pymoos.comms()
        corrected.set_quiet(True)  # a boat is not on the DB's host: it takes the Welcome skew
        corrected.run("127.0.0.1", db.port, "boat")
        try:
            assert corrected.wait_until_connected(3000)
            skew = moostime.get_skew()
            assert abs(skew + 3600.0) < 1.0, skew
            assert corrected.notify("SKEWED", 1.0, -1)
            stamp = _mail(raw, "SKEWED").time
            assert not moostime.is_skewed(stamp, time.time()), stamp - time.time()
            time.sleep(2.5)  # timing exchanges with an hour-off clock keep the link and the skew
            assert corrected.is_connected() and abs(moostime.get_skew() + 3600.0) < 1.0
            # without correction (as a non-quiet client on the DB's host) the stamp is an hour
            # off: the DB delivers it all the same and the receiver can tell (IsSkewed)
            assert corrected.notify("RAW", 2.0, moostime.local_time())
            stamp = _mail(raw, "RAW").time
            assert moostime.is_skewed(stamp, time.time()) and stamp - time.time() > 3500
        finally:
            corrected.close(True)
            raw.close()


@pytest.mark.slow
def test_200_clients_connecting_at_once():
    with DBProcess() as db:
        watcher = Subscriber(db.port, "watcher", ["HELLO"])
        wait_until(lambda: watcher.connects, 5, "watcher")
        clients = [pymoos.comms() for _ in range(200)]
        started = threading.Barrier(201)

        def go(i):
            started.wait()
            clients[i].run("127.0.0.1", db.port, "c%03d" % i)

        threads = [threading.Thread(target=go, args=(i,)) for i in range(200)]
        for t in threads:
            t.start()
        started.wait()
        t0 = time.monotonic()
        try:
            wait_until(lambda: all(c.is_connected() for c in clients), 30, "200 connected")
            elapsed = time.monotonic() - t0
            for i, c in enumerate(clients):
                assert c.notify("HELLO", float(i), -1)
            wait_until(lambda: len(watcher.seqs("HELLO")) >= 200, 10, "200 hellos")
            names = _proc_names(watcher.comms)
        finally:
            for t in threads:
                t.join(5)
            for c in clients:
                c.close(False)
            watcher.close()
    assert sorted(watcher.seqs("HELLO")) == list(range(200))
    assert all("c%03d" % i in names for i in range(200))
    print("200 clients connected in %.2f s" % elapsed)
