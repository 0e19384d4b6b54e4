"""Our MOOSDB against the behaviour of the real core-moos DB (moos_protocol.md §1, §3, Appendix B.1-B.5),
driven with raw sockets so that ids, types and packet boundaries are visible."""
import socket
import struct
import subprocess
import sys
import threading
import time

import pytest
from click.testing import CliRunner

from moos_missions.moos import cli as moos_cli
from moos_missions.moos import db_engine, db_vars, pymoos
from moos_missions.moos.codec import BANNER, MOOSMsg, decode_packet
from moos_missions.moos.db import MOOSDB
from moos_missions.moos.wildcard import wildcard_match

from .db_helpers import RawClient


@pytest.fixture
def db():
    server = MOOSDB(port=0, community="probe")
    with server.running_in_thread():
        yield server


@pytest.fixture
def fast_refresh(monkeypatch):
    """DB_* variables every 0.2 s instead of 2 s, so the tests need not wait."""
    monkeypatch.setattr(db_engine, "REFRESH_PERIOD", 0.2)


def _values(msgs, key):
    return [m.double if m.data_type == "D" else m.string for m in msgs if m.key == key]


# ---- handshake ----------------------------------------------------------------------------------
def test_welcome_carries_skew_hostname_community_and_async_flag(db):
    sent = time.time() - 3.0  # a client clock 3 s behind
    with RawClient(db.port, "probe_a", client_time=sent) as c:
        w = c.welcome
    assert (w.msg_type, w.data_type, w.key, w.src, w.id, w.double2) == ("W", "D", "", "", -1, -1.0)
    assert w.string == b"asynchronous"
    assert w.src_aux == f"hostname={socket.gethostname()}"
    assert w.community == "probe"
    assert 2.9 < w.double < 3.5  # skew = DB time - handshake time


def test_welcome_bytes_are_one_packet_of_one_message(db):
    c = RawClient(db.port, name=None)
    c.send_raw(b"elks can't dance 2/8/10".ljust(32, b"\0"))  # the banner is case-insensitive
    c.send(MOOSMsg("i", "S", "asynchronous", string="probe_b", time=time.time()))
    c.sock.settimeout(2)
    raw = c.sock.recv(4096)
    c.close()
    host, community = f"hostname={socket.gethostname()}".encode(), b"probe"
    assert len(raw) == 9 + 54 + len(host) + len(community) + len(b"asynchronous")
    assert raw[4:9] == b"\x01\x00\x00\x00\x00"
    assert decode_packet(raw)[0].msg_type == "W"


def test_forwarded_mail_and_sync_null_bytes_match_the_captures():
    """§2.3: the 82-byte mail packet and the 63-byte NULL reply, byte for byte."""
    server = MOOSDB(port=0, community="probecomm")
    with server.running_in_thread() as port:
        with RawClient(port, "sub") as sub, RawClient(port, "probe_b") as pub, \
                RawClient(port, "poller", is_async=False) as poller:
            sub.register("FOO")
            sub.sync()
            stamp = 1797166842.25
            pub.send(MOOSMsg("N", "D", "FOO", double=3.25, time=stamp, id=0, src="probe_b"))
            sub.sock.settimeout(2)
            mail = sub.sock.recv(4096)
            poller.send(MOOSMsg(".", "D", src="poller"))
            poller.sock.settimeout(2)
            null = poller.sock.recv(4096)
    assert mail == (bytes.fromhex("52000000 01000000 00 49000000 00000000 4e 44")
                    + b"\x07\0\0\0probe_b" + b"\0\0\0\0" + b"\x09\0\0\0probecomm"
                    + b"\x03\0\0\0FOO" + struct.pack("<ddd", stamp, 3.25, -1.0) + b"\0\0\0\0")
    assert len(null) == 63 and null[:19] == bytes.fromhex("3f000000 01000000 00 36000000 ffffffff 2e 44")
    assert null[19:35] == b"\0" * 16 and null[35:43] == struct.pack("<d", -1.0)
    assert abs(struct.unpack_from("<d", null, 43)[0] - time.time()) < 2  # DB local time
    assert null[51:] == struct.pack("<d", -1.0) + b"\0\0\0\0"


def test_name_collision_poisons_newcomer_only(db):
    with RawClient(db.port, "dupname") as first, RawClient(db.port, "pub") as pub:
        first.register("FOO")
        first.sync()
        dup = RawClient(db.port, name=None)
        dup.send_raw(BANNER)
        dup.send(MOOSMsg("i", "S", "asynchronous", string="dupname", time=time.time()))
        poison = dup.packets(count=1, timeout=2)
        assert dup.is_closed_by_peer()
        (k,) = poison[0]
        assert (k.msg_type, k.data_type, k.key, k.src, k.community, k.double) == (
            "K", "S", "", "", "", -1.0)
        assert k.string == b'A client of this name ("dupname") already exists'
        with RawClient(db.port, "DUPNAME"):  # names are case-sensitive
            pass
        pub.notify("FOO", 1.5)
        assert _values(first.mail(), "FOO") == [1.5]


def test_empty_name_is_a_name(db):
    with RawClient(db.port, ""):
        dup = RawClient(db.port, name=None)
        dup.send_raw(BANNER)
        dup.send(MOOSMsg("i", "S", "asynchronous", string="", time=time.time()))
        (k,) = dup.packets(count=1, timeout=2)[0]
        assert k.string == b'A client of this name ("") already exists'
        dup.close()


def test_name_free_again_after_close(db):
    RawClient(db.port, "again").close()
    deadline = time.monotonic() + 2
    while "again" in db.clients and time.monotonic() < deadline:
        time.sleep(0.01)
    with RawClient(db.port, "again") as c:
        assert c.welcome.msg_type == "W"


# ---- registration, intervals, types (B.1, B.2) ----------------------------------------------------
def test_register_replies_with_current_values_in_next_packet(db):
    with RawClient(db.port, "writer") as w, RawClient(db.port, "other") as o:
        o.register("X_UNWRITTEN")
        w.notify("X_D", 3.5, t=1234.5, aux="auxw")
        w.notify("X_S", "hello world", t=1235.5)
        w.notify("X_B", b"\x00\xff\x01\x02\x03\x04", t=1236.5)
        w.sync()
        with RawClient(db.port, "fresh") as f:
            f.send(*[MOOSMsg("R", "D", k, double=0.0, src="fresh")
                     for k in ("X_D", "X_S", "X_B", "X_UNWRITTEN", "X_NEVER_SEEN")])
            (packet,) = f.packets(count=1, timeout=1)
            assert [m.key for m in packet] == ["X_D", "X_S", "X_B"]
            d, s, b = packet
            assert (d.msg_type, d.data_type, d.id, d.src, d.src_aux, d.community) == (
                "N", "D", -1, "writer", "auxw", "probe")
            assert (d.time, d.double, d.double2, d.string) == (1234.5, 3.5, -1.0, b"")
            assert (s.data_type, s.double, s.string, s.time) == ("S", -1.0, b"hello world", 1235.5)
            assert (b.data_type, b.string) == ("B", b"\x00\xff\x01\x02\x03\x04")
            assert f.packets(timeout=0.3) == []  # nothing for the unwritten variables, ever
            f.register("X_D")
            (again,) = f.mail(count=1)
            assert (again.key, again.double, again.time, again.id) == ("X_D", 3.5, 1234.5, -1)


def test_interval_drops_early_updates_without_trailing_delivery(db):
    with RawClient(db.port, "sub") as sub, RawClient(db.port, "pub") as pub:
        sub.register("RATE", interval=0.5)
        sub.sync()
        for i in range(20):
            pub.notify("RATE", float(i))
            time.sleep(0.05)
        got = _values(sub.mail(timeout=0.6), "RATE")
    assert got[0] == 0.0 and len(got) == 2 and 9.0 <= got[1] <= 11.0


def test_type_is_locked_at_first_write(db):
    with RawClient(db.port, "sub") as sub, RawClient(db.port, "tl_writer") as w:
        sub.wildcard("AppPattern=*,VarPattern=V_*,Interval=0")
        sub.sync()
        for key, seq in {"V_DS": [1.0, "s", 2.0], "V_SD": ["a", 5.0, "b"],
                         "V_SB": ["a", b"bin", "b"], "V_BS": [b"x", "s", b"y"]}.items():
            for value in seq:
                w.notify(key, value)
        w.sync()
        mail = sub.mail()
        assert _values(mail, "V_DS") == [1.0, 2.0]
        assert _values(mail, "V_SD") == [b"a", b"b"]
        assert _values(mail, "V_SB") == [b"a", b"b"]
        assert _values(mail, "V_BS") == [b"x", b"y"]
        sub.request("ALL")
        every = {m.key: m for m in sub.mail() if m.id == -2}
        assert every["V_DS"].double == 2.0 and every["V_BS"].data_type == "B"


def test_own_posts_come_back_to_a_subscribed_publisher(db):
    with RawClient(db.port, "selfie") as c:
        c.register("ME")
        c.sync()
        c.notify("ME", 7.0)
        assert _values(c.mail(), "ME") == [7.0]


def test_unregister_stops_mail(db):
    with RawClient(db.port, "sub") as sub, RawClient(db.port, "pub") as pub:
        sub.register("U1")
        sub.sync()
        pub.notify("U1", 1.0)
        assert _values(sub.mail(), "U1") == [1.0]
        sub.send(MOOSMsg("U", "D", "U1", double=0.0, src="sub"))
        sub.sync()
        pub.notify("U1", 2.0)
        assert _values(sub.mail(), "U1") == []


def test_subscriptions_are_keyed_by_src_not_connection(db):
    with RawClient(db.port, "real") as c, RawClient(db.port, "pub") as pub:
        c.send(MOOSMsg("R", "D", "PH", double=0.0, src="phantom"))
        c.sync()
        pub.notify("PH", 1.0)
        assert _values(c.mail(), "PH") == []


# ---- wildcard registration (B.3) ------------------------------------------------------------------
def _wildcard_case(port, spec):
    with RawClient(port, "appA") as a, RawClient(port, "appB") as b, \
            RawClient(port, "appC") as c, RawClient(port, "watch") as w:
        w.register("NAV_UNWRITTEN")
        for key, value in (("NAV_X", 1), ("OTHER", 2), ("NAVX", 3), ("nav_y", 4)):
            a.notify(key, value)
        a.sync()
        for key, value in (("NAV_Y", 5), ("NAV_", 6)):
            b.notify(key, value)
        b.sync()
        with RawClient(port, "sub") as sub:
            sub.wildcard(spec)
            now = sorted(m.key for m in sub.sync())
            for key, value in (("NAV_NEW_1", 7), ("NAV_X", 8), ("OTHER", 9), ("NAV_Q", 10)):
                c.notify(key, value)
            c.sync()
            a.notify("NAV_X", 11)
            a.notify("NAV_Y", 12)
            a.sync()
            later = [(m.key, m.double) for m in sub.mail()]
    return now, later


@pytest.mark.parametrize("spec, now, later", [
    ("AppPattern=*,VarPattern=NAV_*,Interval=0", ["NAV_", "NAV_X", "NAV_Y"],
     [("NAV_NEW_1", 7), ("NAV_X", 8), ("NAV_Q", 10), ("NAV_X", 11), ("NAV_Y", 12)]),
    ("AppPattern=appA,VarPattern=*", ["NAVX", "NAV_X", "OTHER", "nav_y"],
     [("NAV_X", 8), ("OTHER", 9), ("NAV_X", 11)]),
    ("AppPattern=*,VarPattern=NAV_?", ["NAV_X", "NAV_Y"],
     [("NAV_X", 8), ("NAV_Q", 10), ("NAV_X", 11), ("NAV_Y", 12)]),
    ("AppPattern=*, VarPattern=NAV_*, Interval=0", ["NAV_", "NAV_X", "NAV_Y"],
     [("NAV_NEW_1", 7), ("NAV_X", 8), ("NAV_Q", 10), ("NAV_X", 11), ("NAV_Y", 12)]),
    ("AppPattern=* VarPattern=NAV_* Interval=0.0", [], []),
    ("VarPattern=NAV_*,Interval=0", [], []),
])
def test_wildcard_registration(db, spec, now, later):
    """B.3 on a fresh DB per case: the app pattern is tested against each variable's last writer
    when the filter arrives (NAV_Y's is appB) or at a variable's first write (NAV_Q, NAV_NEW_1);
    once subscribed, writes from any source arrive (appC's NAV_X=8)."""
    got_now, got_later = _wildcard_case(db.port, spec)
    assert got_now == now
    assert got_later == later


def test_wildcard_unregister_keeps_filter_for_new_variables(db):
    with RawClient(db.port, "sub") as sub, RawClient(db.port, "pub") as pub:
        pub.notify("W_OLD", 1.0)
        pub.sync()
        sub.wildcard("AppPattern=*,VarPattern=W_*,Interval=0")
        assert _values(sub.sync(), "W_OLD") == [1.0]
        sub.wildcard("AppPattern=*,VarPattern=W_*,Interval=0", kind="/")
        sub.sync()
        pub.notify("W_OLD", 2.0)
        pub.notify("W_NEW", 3.0)
        mail = sub.mail()
        assert _values(mail, "W_OLD") == [] and _values(mail, "W_NEW") == [3.0]


@pytest.mark.parametrize("pattern, text, expected", [
    ("NAV_*", "NAV_", True), ("NAV_*", "nav_y", False), ("NAV_?", "NAV_", False),
    ("NAV_?", "NAV_X", True), ("*", "", True), ("", "", True), ("", "x", False),
    ("a.b", "axb", False), ("[ab]", "a", False), ("*_X", "NAV_X", True), ("A*B?C", "AxxBzC", True),
])
def test_wildcard_match_rules(pattern, text, expected):
    assert wildcard_match(pattern, text) is expected


# ---- mail rules: sync pull, async push, timing -------------------------------------------------------
def test_sync_client_gets_exactly_one_reply_per_packet_null_first(db):
    with RawClient(db.port, "beta_sync", is_async=False) as s, RawClient(db.port, "pub") as pub:
        s.register("FOO")
        (reply,) = s.packets(timeout=0.5)
        assert reply[0].msg_type == "." and abs(reply[0].double - time.time()) < 1.0
        pub.notify("FOO", 1.0)
        pub.notify("FOO", 2.0)
        pub.sync()
        assert s.packets(timeout=0.3) == []  # a sync client is never pushed to
        s.send(MOOSMsg(".", "D", src="beta_sync"))
        (poll,) = s.packets(timeout=0.5)
        assert poll[0].msg_type == "." and _values(poll, "FOO") == [1.0, 2.0]
        for _ in range(3):
            s.send(MOOSMsg(".", "D", src="beta_sync"))
        packets = s.packets(timeout=0.5)
        assert len(packets) == 3 and all(len(p) == 1 and p[0].msg_type == "." for p in packets)


def test_timing_echo_and_timing_only_packets_collect_no_mail(db):
    with RawClient(db.port, "alpha") as a, RawClient(db.port, "pub") as pub:
        a.register("DB_EVENT")
        a.sync()
        RawClient(db.port, "third").close()  # DB_EVENT mail is now held for alpha
        sent = time.time() - 0.25
        a.timing(sent)
        (echo,) = a.packets(timeout=0.5)
        assert len(echo) == 1 and echo[0].msg_type == "T" and echo[0].time == sent
        assert abs(echo[0].double - time.time()) < 1.0 and echo[0].double2 == 0.0
        assert a.packets(timeout=0.2) == []  # held, not pushed: nobody published
        pub.notify("UNRELATED", 1.0)  # any NOTIFY pushes every async client's held mail
        assert _values(a.mail(), "DB_EVENT") == [b"connected=third", b"disconnected=third"]


def test_async_packet_without_timing_or_mail_gets_no_reply(db):
    with RawClient(db.port, "quiet") as q:
        q.register("NOTHING_YET")
        assert q.packets(timeout=0.3) == []


def test_silent_client_is_dropped_and_forgotten():
    server = MOOSDB(port=0, community="probe", client_timeout=0.4)
    with server.running_in_thread() as port:
        with RawClient(port, "watch") as watch, RawClient(port, "silent") as silent:
            silent.register("S_VAR")
            watch.register("DB_EVENT")
            for _ in range(8):  # watch keeps itself alive with timing messages
                time.sleep(0.1)
                watch.timing()
            assert silent.is_closed_by_peer(timeout=1.0)
            assert "silent" not in server.clients and "watch" in server.clients
            watch.notify("S_VAR", 1.0)
            assert b"disconnected=silent" in _values(watch.mail(), "DB_EVENT")
        assert any("silence" in reason for _, reason in server.drops)


# ---- the DB's own variables (B.5) ---------------------------------------------------------------------
def test_db_variables_after_refresh(db, fast_refresh):
    with RawClient(db.port, "alpha_async") as a:
        with RawClient(db.port, "beta_sync", is_async=False) as b:
            a.timing()
            a.timing()
            a.notify("FOO", 6.5)
            b.notify("BAZ", 12.0)
            b.register("FOO")
            time.sleep(0.3)
            a.timing()
            a.send(*[MOOSMsg("R", "D", k, double=0.0, src="alpha_async")
                     for k in ("DB_CLIENTS", "DB_TIME", "DB_UPTIME", "DB_QOS", "DB_RWSUMMARY",
                               "DB_VARSUMMARY")])
            mail = {m.key: m for m in a.mail()}
    assert mail["DB_CLIENTS"].string == b"beta_sync,alpha_async,"
    assert mail["DB_CLIENTS"].src == "MOOSDB_probe" and mail["DB_CLIENTS"].community == "probe"
    assert abs(mail["DB_TIME"].double - time.time()) < 2
    assert 0.2 <= mail["DB_UPTIME"].double < 10
    qos = dict(item.split("=") for item in mail["DB_QOS"].text.rstrip(",").split(","))
    assert qos["beta_sync"] == "0:0:1e+09:0"
    recent, high, low, avg = (float(x) for x in qos["alpha_async"].split(":"))
    assert 0 <= low <= recent <= high and low <= avg <= high
    assert mail["DB_RWSUMMARY"].text == "beta_sync=FOO&BAZ,alpha_async=&FOO"
    lines = mail["DB_VARSUMMARY"].text.split("\n")
    names = [line.split()[0] for line in lines]
    assert names == sorted(names) and "FOO" in names and "DB_EVENT" in names
    foo = next(line for line in lines if line.startswith("FOO "))
    assert foo[21:33].count(":") == 2 and foo[42:53] == "alpha_async" and foo.endswith(" D  6.5")


def test_db_placeholders_are_not_delivered_before_first_refresh(db):
    with RawClient(db.port, "early") as c:
        c.send(*[MOOSMsg("R", "D", k, double=0.0, src="early")
                 for k in ("DB_TIME", "DB_CLIENTS", "DB_QOS", "DB_UPTIME")])
        assert c.mail() == []


def test_db_event_is_posted_at_once_and_delivered_on_register(db):
    with RawClient(db.port, "first"), RawClient(db.port, "second") as s:
        s.register("DB_EVENT")
        (event,) = s.mail(count=1)
    assert (event.string, event.src, event.data_type) == (b"connected=second", "MOOSDB_probe", "S")


# ---- server requests (§3.5) ---------------------------------------------------------------------------
def test_var_summary_all_proc_summary(db, fast_refresh):
    with RawClient(db.port, "alpha") as a:
        a.register("FOO")
        a.notify("BAR", "a string")
        a.notify("FOO", 1.0)
        a.sync()
        a.request("VAR_SUMMARY")
        (vs,) = [m for m in a.mail() if m.key == "VAR_SUMMARY"]
        assert vs.text == "BAR,DB_CLIENTS,DB_EVENT,DB_QOS,DB_RWSUMMARY,DB_TIME,DB_UPTIME," \
                          "DB_VARSUMMARY,FOO"
        assert (vs.id, vs.src, vs.community, vs.data_type) == (-2, "MOOSDB_probe", "", "S")
        a.request("ALL")
        every = {m.key: m for m in a.mail() if m.id == -2}
        assert set(every) == set(vs.text.split(","))
        assert every["FOO"].double == 1.0 and every["FOO"].src == "alpha"
        assert 0 <= every["FOO"].time < 5  # seconds since the DB started
        assert every["DB_QOS"].time == -1.0  # never written yet
        a.request("PROC_SUMMARY")
        (ps,) = [m for m in a.mail() if m.key == "PROC_SUMMARY"]
        assert ps.text == "alpha:SUBSCRIBED=,FOO,PUBLISHED=,BAR,FOO" and ps.id == -2


def test_db_clear_resets_values_and_type_lock(db):
    with RawClient(db.port, "alpha") as a:
        a.notify("CLR", 1.0)
        a.request("DB_CLEAR")
        assert [m for m in a.mail() if m.id == -2] == []  # no reply
        a.register("CLR")
        assert a.mail() == []  # no value any more
        a.notify("CLR", "now a string")  # the type lock went with the value
        assert _values(a.mail(), "CLR") == [b"now a string"]


# ---- formats ---------------------------------------------------------------------------------------
def test_var_summary_line_columns_match_the_real_db():
    line = db_vars.var_summary_line("BAR", 0.0, "alpha_async", 0.0, "S",
                                    db_vars.value_text("S", -1, b"a string value that is long"))
    assert line.index("alpha_async") == 42 and line[63:] == "0.0 Hz S  a string value that is..."
    assert db_vars.value_text("B", -1, b"x" * 3000) == "*binary* 2.930 KB"
    assert db_vars.value_text("D", 1797166842.04, b"") == "1797166842.0"
    assert db_vars.clients_text(["beta_sync", "alpha_async"]) == "beta_sync,alpha_async,"
    assert db_vars.proc_summary_text("x", [], []) == "x:SUBSCRIBED=,PUBLISHED="


def test_latency_stats_format():
    stats = db_vars.LatencyStats()
    assert str(stats) == "0:0:1e+09:0"
    stats.add(1.04904)
    assert str(stats) == "0:1.04904:1.04904:0"
    stats.add(0.5)
    stats.add(1.5)
    assert str(stats) == "1.5:1.5:0.5:1"


def test_parse_filter_trims_and_defaults():
    assert db_engine.parse_filter("AppPattern=*, VarPattern=NAV_*, Interval=0.5") == (
        "*", "NAV_*", 0.5)
    assert db_engine.parse_filter("VarPattern=X") == ("", "X", 0.0)
    assert db_engine.parse_filter("AppPattern=*,VarPattern=X,Interval=soon") == ("*", "X", 0.0)


# ---- with our pymoos-compatible client -----------------------------------------------------------
class _Mailbox:
    """A pymoos comms whose mail callback collects everything it fetches."""

    def __init__(self, port: int, name: str, subscribe=()) -> None:
        self.got = []
        self.arrived = threading.Event()
        self.comms = pymoos.comms()
        self.comms.set_on_connect_callback(
            lambda: all(self.comms.register(*spec) for spec in subscribe))
        self.comms.set_on_mail_callback(self._on_mail)
        self.comms.run("127.0.0.1", port, name)
        self.connected = self.comms.wait_until_connected(3000)

    def _on_mail(self) -> bool:
        self.got.extend(self.comms.fetch())
        self.arrived.set()
        return True

    def wait_for(self, key: str, count: int = 1, timeout: float = 3.0) -> list:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            hits = [m for m in self.got if m.key() == key]
            if len(hits) >= count:
                return hits
            self.arrived.wait(0.05)
            self.arrived.clear()
        return [m for m in self.got if m.key() == key]

    def close(self) -> None:
        self.comms.close(True)


def test_pymoos_clients_see_register_replies_and_type_lock(db):
    writer = _Mailbox(db.port, "pm_writer")
    assert writer.connected and writer.comms.get_community_name() == "probe"
    assert writer.comms.notify("X_D", 3.5, "auxsrc", 1234.5)
    assert writer.comms.notify("LOCK", 1.0)
    assert writer.comms.server_request("VAR_SUMMARY")  # answered after the writes: they are stored
    reader = _Mailbox(db.port, "pm_reader", subscribe=[("X_D", 0), ("LOCK", 0)])
    try:
        (first,) = reader.wait_for("X_D")
        assert (first.time(), first.double(), first.source(), first.source_aux()) == (
            1234.5, 3.5, "pm_writer", "auxsrc")
        assert writer.comms.notify("LOCK", "now a string")  # accepted by the client...
        assert writer.comms.notify("LOCK", 2.0)
        locks = reader.wait_for("LOCK", count=2)
        assert [m.double() for m in locks] == [1.0, 2.0]  # ...but the DB kept the double type
        assert not [m for m in reader.got if m.key() == "LOCK" and m.is_string()]
    finally:
        reader.close()
        writer.close()


def test_pymoos_wildcard_and_server_request(db):
    pub = _Mailbox(db.port, "nav_pub")
    sub = _Mailbox(db.port, "nav_sub", subscribe=[("NAV_*", "*", 0)])
    try:
        for key, value in (("NAV_X", 1.0), ("NAV_Y", 2.0), ("OTHER", 3.0)):
            pub.comms.notify(key, value)
        assert [m.double() for m in sub.wait_for("NAV_Y")] == [2.0]
        assert [m.double() for m in sub.wait_for("NAV_X")] == [1.0]
        assert not [m for m in sub.got if m.key() == "OTHER"]
        (summary,) = sub.comms.server_request("VAR_SUMMARY")
        assert {"NAV_X", "NAV_Y", "OTHER"} <= set(summary.string().split(","))
    finally:
        sub.close()
        pub.close()


def test_pymoos_duplicate_name_is_refused_and_first_keeps_working(db):
    first = _Mailbox(db.port, "twin", subscribe=[("TWIN_VAR", 0)])
    second = _Mailbox(db.port, "twin")
    try:
        assert first.connected and not second.connected
        pub = _Mailbox(db.port, "twin_pub")
        pub.comms.notify("TWIN_VAR", 9.0)
        assert [m.double() for m in first.wait_for("TWIN_VAR")] == [9.0]
        pub.close()
    finally:
        second.close()
        first.close()


# ---- command line ----------------------------------------------------------------------------------
def _start_cli(*args):
    proc = subprocess.Popen([sys.executable, "-m", "splash.cli", "moos", "db", *args],
                            stderr=subprocess.PIPE, text=True)
    line = proc.stderr.readline()
    return proc, line


def test_cli_db_reads_community_and_timeout_from_mission(tmp_path):
    mission = tmp_path / "alpha.moos"
    mission.write_text("ServerHost = localhost\nServerPort = 9000\nCommunity = alpha\n"
                       "ClientTimeout = 0.5\n")
    proc, line = _start_cli(str(mission), "--port", "0")  # the command line wins over ServerPort
    try:
        assert "MOOSDB_alpha listening on 127.0.0.1:" in line, line
        port = int(line.split("127.0.0.1:")[1].split()[0])
        with RawClient(port, "cli_probe") as c:
            assert c.welcome.community == "alpha"
            assert c.is_closed_by_peer(timeout=3.0)  # ClientTimeout 0.5 s from the mission
    finally:
        proc.terminate()
        proc.wait(5)


def test_cli_db_port_and_community_from_the_command_line():
    with socket.socket() as probe:  # a port that was free a moment ago, passed as a user would
        probe.bind(("127.0.0.1", 0))
        free = probe.getsockname()[1]
    proc, line = _start_cli("--port", str(free), "--community", "shoreside")
    try:
        assert line.startswith("MOOSDB_shoreside listening on 127.0.0.1:%d " % free), line
        with RawClient(free, "cli_probe") as c:
            assert c.welcome.community == "shoreside"
    finally:
        proc.terminate()
        proc.wait(5)


@pytest.mark.parametrize("setting, message", [
    ("ServerPort = ninety", "ServerPort = 'ninety' is not a whole number"),
    ("ServerPort = 70000", "ServerPort = 70000 is outside [0, 65535]"),
    ("ClientTimeout = -3", "ClientTimeout = -3 is outside [0.1, inf]"),
    ("ClientTimeout = nan", "ClientTimeout = 'nan' is not a number"),
    ("MOOSTimeWarp = 0", "MOOSTimeWarp = 0.0 is outside (0, 400]"),
])
@pytest.mark.timeout(10)  # a setting wrongly accepted would start a DB that runs until killed
def test_cli_db_names_the_bad_setting(tmp_path, setting, message):
    mission = tmp_path / "bad.moos"
    mission.write_text("Community = beta\n%s\n" % setting)
    result = CliRunner().invoke(moos_cli.moos, ["db", str(mission)])
    assert result.exit_code == 1 and isinstance(result.exception, SystemExit), result.exception
    assert "bad.moos: " + message in result.output
