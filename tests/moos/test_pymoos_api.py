"""The pymoos 2021.1 surface against a real MOOSDB (ours). Every test runs against our drop-in and,
where the real ``pymoos`` is importable or built beside the checkout (tests/real_stack.py), against it
too. The real binding keeps the GIL inside its C++ calls (wait_until_connected blocks every Python
thread), so for it the MOOSDB runs in a process of its own."""
import contextlib
import importlib.util
import itertools
import subprocess
import sys
import sysconfig
import threading
import time

import numpy as np
import pytest

from moos_missions.moos import pymoos as ours
from moos_missions.moos.db import MOOSDB
from tests import real_stack
from tests.moos.test_client import clean_clock  # noqa: F401 - fixture

TIMEOUT = 3.0


_LOADED = {}


def _real_pymoos():
    """The real pymoos module: importable as is, or the extension in the real stack's venv (loaded once)."""
    if "real" in _LOADED:
        return _LOADED["real"]
    try:
        import pymoos
        return pymoos
    except ImportError:
        pass
    site = real_stack.real_pymoos_site()
    if site is None:
        pytest.skip("real pymoos: not importable and no real-stack venv with one for Python %d.%d "
                    "(build_real_moos.sh with core-moos)" % sys.version_info[:2])
    path = next(site.glob("pymoos*" + (sysconfig.get_config_var("EXT_SUFFIX") or ".so")))
    spec = importlib.util.spec_from_file_location("pymoos", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # not put in sys.modules: load_pymoos() elsewhere must not find it
    _LOADED["real"] = module
    return module


@pytest.fixture(params=["python", "real"])
def pm(request):
    """The module under test: ours, or the real pymoos where installed or built."""
    if request.param == "real":
        module = _real_pymoos()
        yield module
        module.set_moos_timewarp(1.0)  # process-wide in the binding, as in ours
        return
    yield ours


@contextlib.contextmanager
def db_process(community: str, port: int = 0):
    """Our MOOSDB in a process of its own on 127.0.0.1; yields its port. Stopped on the way out."""
    proc = subprocess.Popen([sys.executable, "-m", "splash.cli", "moos", "db", "--port", str(port),
                             "--community", community], stderr=subprocess.PIPE, text=True,
                            cwd=str(real_stack.ROOT))
    try:
        line = proc.stderr.readline()  # "MOOSDB_<community> listening on 127.0.0.1:<port> (...)"
        assert "listening on" in line, line + proc.stderr.read()
        yield int(line.split("127.0.0.1:")[1].split()[0])
    finally:
        proc.terminate()
        proc.wait(10)
        proc.stderr.close()


@pytest.fixture
def db(pm):
    """A MOOSDB (ours) on a free loopback port, in this process for ours, in its own for the real one."""
    if pm is ours:
        with MOOSDB(port=0, community="probe").running_in_thread() as port:
            yield port
    else:
        with db_process("probe") as port:
            yield port


def ours_only(pm) -> None:
    if pm is not ours:
        pytest.skip("an extension of our drop-in; pymoos 2021.1 lacks it")


class Mailbox:
    """Collects everything a comms object's mail callback fetches."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.msgs = []
        self.registered = threading.Event()  # set by on-connect once its registrations are posted

    def callback(self, comms):
        def on_mail() -> bool:
            with self.lock:
                self.msgs.extend(comms.fetch())
            return True
        return on_mail

    def wait(self, predicate, timeout: float = TIMEOUT) -> list:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                if predicate(self.msgs):
                    break
            time.sleep(0.01)
        with self.lock:
            return list(self.msgs)

    def named(self, name: str) -> list:
        with self.lock:
            return [m for m in self.msgs if m.name() == name]


@pytest.fixture
def connect(pm, db):
    """connect(name, register=(...)) -> (comms, Mailbox), connected; every one closed afterwards."""
    made = []

    def make(name, register=(), wildcard=(), wait=True, port=None):
        comms = pm.comms()
        box = Mailbox()

        def on_connect() -> bool:
            for var in register:
                comms.register(var, 0)
            for var_pattern, app_pattern in wildcard:
                comms.register(var_pattern, app_pattern, 0.0)
            box.registered.set()
            return True

        comms.set_on_connect_callback(on_connect)
        comms.set_on_mail_callback(box.callback(comms))
        assert comms.run("127.0.0.1", port or db, name)
        made.append(comms)
        if wait:
            assert comms.wait_until_connected(2000)
            if register or wildcard:
                settle(comms, box)
        return comms, box

    yield make
    for comms in made:
        comms.close(True)


_probes = itertools.count()


def settle(comms, box: Mailbox, timeout: float = TIMEOUT) -> None:
    """Until the DB has handled everything ``comms`` sent so far (on-connect's registrations too).

    The DB takes one connection's messages in order, so once the echo of a probe posted now comes
    back, all before it are in force. The probe, a fresh name each time, is registered as a
    wildcard, which pymoos keeps out of get_registered(), and its echo is taken out of ``box``.
    """
    assert box.registered.wait(timeout), "on-connect never ran"  # it may trail is_connected()
    probe = "SETTLE_%d" % next(_probes)
    assert comms.register(probe, "*", 0.0) and comms.notify(probe, 1.0)
    deadline = time.monotonic() + timeout
    while not box.named(probe):
        assert time.monotonic() < deadline, f"no echo of {probe} within {timeout} s"
        time.sleep(0.005)
    with box.lock:
        box.msgs = [m for m in box.msgs if m.name() != probe]


def publish_until(comms, name: str, done, timeout: float = TIMEOUT) -> None:
    """Notify ``name`` every 50 ms until ``done()``, for a subscriber with a callback of the test's
    own (no Mailbox to settle), whose registration the first notify may overtake."""
    deadline = time.monotonic() + timeout
    while not done() and time.monotonic() < deadline:
        assert comms.notify(name, 1.0)
        end = min(deadline, time.monotonic() + 0.05)
        while not done() and time.monotonic() < end:
            time.sleep(0.005)


def test_module_time_functions(pm):
    assert abs(pm.time() - time.time()) < 0.5
    assert abs(pm.local_time(False) - time.time()) < 0.01
    assert pm.set_moos_timewarp(500) is False and pm.get_moos_timewarp() == 1.0
    assert pm.set_moos_timewarp(10) is True and pm.get_moos_timewarp() == 10.0
    assert pm.local_time() == pytest.approx(10 * time.time(), abs=1.0)
    assert pm.local_time(apply_timewartping=False) == pytest.approx(time.time(), abs=0.1)
    assert pm.set_moos_timewarp(1.0)
    assert pm.is_little_end_in() in (True, False)


def test_connect_and_describe(pm, db, connect):
    comms, _ = connect("alpha")
    assert comms.is_connected() and comms.is_running() and comms.is_asynchronous()
    assert comms.get_community_name() == "probe"
    assert comms.get_moos_name() == "alpha"
    assert comms.get_description() == f"127.0.0.1:{db}"
    assert comms.run("127.0.0.1", db, "alpha") is False  # already running


def test_on_connect_and_mail_run_on_comms_threads(pm, connect):
    seen = {}
    sub = pm.comms()
    sub.set_on_connect_callback(lambda: seen.setdefault("connect", threading.current_thread())
                                and sub.register("T_VAR", 0))
    sub.set_on_mail_callback(lambda: seen.setdefault("mail", threading.current_thread())
                             and bool(sub.fetch()))
    pub, _ = connect("pub")
    port = int(pub.get_description().split(":")[1])
    try:
        sub.run("127.0.0.1", port, "sub")
        assert sub.wait_until_connected(2000)
        publish_until(pub, "T_VAR", lambda: "mail" in seen)
    finally:
        sub.close(True)
    main = threading.main_thread()
    assert seen["connect"] is not main and seen["mail"] is not main
    assert seen["connect"] is not seen["mail"]  # writer vs reader thread


def test_notify_register_fetch_every_type(pm, connect):
    sub, box = connect("sub", register=["X_D", "X_S", "X_B"])
    pub, _ = connect("pub")
    assert pub.notify("X_D", 3.5, 1234.5) is True
    assert pub.notify("X_S", "hello world", "auxw") is True
    assert pub.notify_binary("X_B", b"\x00\xff\x01") is True
    box.wait(lambda ms: len(ms) >= 3)
    (d,), (s,), (b,) = box.named("X_D"), box.named("X_S"), box.named("X_B")
    assert d.is_double() and d.double() == 3.5 and d.time() == 1234.5 and d.string() == ""
    assert d.source() == "pub" and d.community() == "probe" and d.double_aux() == -1.0
    assert d.is_name("x_d") and d.key() == "X_D"
    assert s.is_string() and not s.is_binary() and s.string() == "hello world"
    assert s.double() == -1.0 and s.source_aux() == "auxw"
    assert abs(s.time() - pm.time()) < 1.0
    assert b.is_binary() and b.is_string() and b.binary_data() == b"\x00\xff\x01"
    assert b.binary_data_size() == 3 and s.binary_data_size() == 0
    with pytest.raises(UnicodeDecodeError):
        b.string()


def test_numbers_go_out_as_doubles_and_text_as_strings(pm, connect):
    sub, box = connect("sub", register=["N_INT", "N_NP", "N_BYTES"])
    pub, _ = connect("pub")
    assert pub.notify("N_INT", 3) and pub.notify("N_NP", np.float32(2.5))
    assert pub.notify("N_BYTES", b"abc")
    box.wait(lambda ms: len(ms) >= 3)
    assert [(m.is_double(), m.double()) for m in box.named("N_INT")] == [(True, 3.0)]
    assert [(m.is_double(), m.double()) for m in box.named("N_NP")] == [(True, 2.5)]
    assert [(m.is_string(), m.is_binary(), m.string()) for m in box.named("N_BYTES")] == [
        (True, False, "abc")]
    with pytest.raises(RuntimeError):
        pub.notify("N_NONE", None)


def test_notify_overloads_pick_time_and_aux_as_pymoos(pm, connect):
    sub, box = connect("sub", register=["OV"])
    pub, _ = connect("pub")
    calls = [(("OV", 1.0, 5.0), {}), (("OV", 2.0, "aux_b"), {}), (("OV", 3.0, "aux_c", 7.0), {}),
             (("OV", 4.0), {"time": 8.0}), (("OV", 5.0), {"aux_src": "aux_e", "time": 9.0}),
             ((), {"name": "OV", "value": "six", "time": 10.0})]
    for args, kwargs in calls:
        assert pub.notify(*args, **kwargs) is True
    got = box.wait(lambda ms: len(ms) >= 5)  # "six" is refused by the DB: OV is locked to D
    assert [(m.double(), m.source_aux()) for m in got] == [
        (1.0, ""), (2.0, "aux_b"), (3.0, "aux_c"), (4.0, ""), (5.0, "aux_e")]
    assert [m.time() for m in got if m.double() != 2.0] == [5.0, 7.0, 8.0, 9.0]
    for args in (("OV", 1.0, 5.0, 6.0), ("OV", 1.0, "a", "b"), ("OV", [1.0])):
        with pytest.raises(TypeError):
            pub.notify(*args)


def test_register_delivers_the_current_value(pm, connect):
    pub, pub_box = connect("pub")
    assert pub.notify("EARLY", 7.0, 1500.25)
    settle(pub, pub_box)  # EARLY is stored before sub registers
    sub, box = connect("sub", register=["EARLY"])
    (m,) = box.wait(lambda ms: ms)
    assert (m.name(), m.double(), m.time(), m.source()) == ("EARLY", 7.0, 1500.25, "pub")
    assert sub.is_registered_for("EARLY") and sub.get_registered() == {"EARLY"}


def test_wildcard_register(pm, connect):
    pub, pub_box = connect("pub")
    for name, value in (("NAV_X", 1.0), ("NAV_Y", 2.0), ("OTHER", 3.0)):
        pub.notify(name, value)
    settle(pub, pub_box)
    sub, box = connect("sub", wildcard=[("NAV_*", "*")])
    pub.notify("NAV_NEW", 4.0)
    pub.notify("OTHER", 5.0)
    names = sorted(m.name() for m in box.wait(lambda ms: len(ms) >= 3))
    assert names == ["NAV_NEW", "NAV_X", "NAV_Y"]
    with pytest.raises(TypeError):
        sub.register("NAV_*", "*")  # the wildcard form needs all three arguments


def test_calls_before_connecting_return_false(pm):
    comms = pm.comms()
    assert comms.notify("EARLY_BIRD", 1.0) is False
    assert comms.register("EARLY_BIRD", 0) is False
    assert comms.get_published() == {"EARLY_BIRD"} and comms.get_registered() == set()
    assert comms.get_community_name() == "" and not comms.is_connected()


def test_name_collision_is_poisoned(pm, db, connect):
    first, box = connect("dupname", register=["STILL_HERE"])
    second, _ = connect("dupname", wait=False)
    assert second.wait_until_connected(1000) is False
    assert second.is_running() and not second.is_connected()
    pub, _ = connect("pub")
    pub.notify("STILL_HERE", 1.0)
    assert box.wait(lambda ms: ms) and first.is_connected()
    other_case, _ = connect("DUPNAME")  # names are case-sensitive
    assert other_case.is_connected()


def test_active_queue_routes_exactly(pm, connect):
    got, threads = [], []
    sub, box = connect("sub", register=["AQ_VAR", "OTHER"])
    assert sub.add_active_queue("aq", lambda m: got.append(m.name()) or threads.append(
        threading.current_thread()) or True)
    assert sub.add_message_route_to_active_queue("aq", "AQ_VAR")
    assert sub.has_active_queue("aq") and not sub.has_active_queue("nope")
    pub, _ = connect("pub")
    if pm is not ours:  # pymoos' dispatcher stops at the first unrouted message (§4.4)
        pytest.xfail("pymoos misroutes a routed message that follows an unrouted one")
    pub.notify("OTHER", 1.0)
    pub.notify("AQ_VAR", 2.0)
    box.wait(lambda ms: ms)
    deadline = time.monotonic() + TIMEOUT
    while not got and time.monotonic() < deadline:
        time.sleep(0.01)
    assert got == ["AQ_VAR"] and [m.name() for m in box.msgs] == ["OTHER"]
    assert threads[0] is not threading.main_thread()
    assert sub.remove_message_route_to_active_queue("aq", "AQ_VAR")
    assert sub.remove_active_queue("aq") and not sub.has_active_queue("aq")


def test_timewarp_stamps_mail(pm, connect):
    assert pm.set_moos_timewarp(10)
    sub, box = connect("sub", register=["WARPED"])
    pub, _ = connect("pub")
    pub.notify("WARPED", 1.0)
    (m,) = box.wait(lambda ms: ms)
    assert m.time() == pytest.approx(10 * time.time(), abs=10.0)


@contextlib.contextmanager
def _db_for(pm, community: str, port: int = 0):
    if pm is ours:
        with MOOSDB(port=port, community=community).running_in_thread() as bound:
            yield bound
    else:
        with db_process(community, port) as bound:
            yield bound


def test_reconnects_after_the_db_restarts(pm):
    connects = []
    comms = pm.comms()

    def on_connect() -> bool:
        connects.append(comms.get_community_name())
        return comms.register("AFTER", 0)

    comms.set_on_connect_callback(on_connect)
    try:
        with _db_for(pm, "cprobe") as port:
            comms.run("127.0.0.1", port, "phoenix")
            assert comms.wait_until_connected(2000)
        deadline = time.monotonic() + TIMEOUT
        while comms.is_connected() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert not comms.is_connected() and comms.get_registered() == set()
        with _db_for(pm, "cprobe2", port):
            # ours retries every second; the real client's retry period is its own (up to a few s
            # on a loaded machine): the test is that it comes back, not how fast
            assert comms.wait_until_connected(3000 if pm is ours else 10000)
            assert comms.get_community_name() == "cprobe2"
            assert connects == ["cprobe", "cprobe2"] and comms.is_registered_for("AFTER")
    finally:
        comms.close(True)


def test_close(pm, connect):
    comms, _ = connect("closer")
    t0 = time.monotonic()
    assert comms.close(True) is True
    assert time.monotonic() - t0 < 1.5 and not comms.is_connected()
    if pm is ours:
        again, _ = connect("closer2")
        assert again.close() is True  # no argument needed


def test_unregister_and_server_requests(pm, connect):
    ours_only(pm)
    pub, _ = connect("pub")
    pub.notify("W_A", 1.0)  # exists before the wildcard unregister (which keeps its filter: §3.3)
    sub, box = connect("sub", register=["U_VAR"], wildcard=[("W_*", "*")])
    assert [m.name() for m in box.wait(lambda ms: ms)] == ["W_A"]
    assert sub.unregister("U_VAR") and not sub.is_registered_for("U_VAR")
    assert sub.unregister("W_*", "*")
    settle(sub, box)
    pub.notify("U_VAR", 1.0)
    pub.notify("W_A", 2.0)
    pub.notify("MARK", 0.0)
    sub.register("MARK", 0)
    assert [m.name() for m in box.wait(lambda ms: len(ms) > 1)] == ["W_A", "MARK"]
    (summary,) = sub.server_request("VAR_SUMMARY")
    assert {"U_VAR", "W_A", "MARK", "DB_CLIENTS"} <= set(summary.string().split(","))
    everything = sub.server_request("ALL")
    assert {"U_VAR", "W_A", "MARK"} <= {m.name() for m in everything}
    assert sub.server_request("NO_SUCH_REQUEST", timeout=0.3) is None


def test_raising_callbacks_are_logged_not_fatal(pm, connect, caplog):
    ours_only(pm)

    def broken(*_):
        raise ValueError("user bug")

    sub = pm.comms()
    sub.set_on_connect_callback(lambda: sub.register("BOOM", 0) and broken())
    sub.set_on_mail_callback(broken)
    sub.add_active_queue("q", broken)
    sub.add_message_route_to_active_queue("q", "BOOM_Q")
    pub, _ = connect("pub")
    try:
        sub.run("127.0.0.1", int(pub.get_description().split(":")[1]), "sub")
        assert sub.wait_until_connected(2000)
        sub.register("BOOM_Q", 0)
        deadline = time.monotonic() + TIMEOUT
        while not sub.is_registered_for("BOOM") and time.monotonic() < deadline:
            time.sleep(0.005)  # on-connect runs on the writer thread, after is_connected()
        assert sub.server_request("VAR_SUMMARY")  # answered only after the registrations before it
        pub.notify("BOOM", 1.0)
        pub.notify("BOOM_Q", 1.0)
        deadline = time.monotonic() + TIMEOUT
        while caplog.text.count("user bug") < 3 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert sub.is_connected()
    finally:
        sub.close()
    for what in ("on-connect", "on-mail", "active queue 'q'"):
        assert f"{what} callback raised" in caplog.text


def test_close_from_a_callback_and_a_forgotten_comms_frees_its_name(pm, db, connect):
    ours_only(pm)
    sub, _ = connect("selfcloser", register=["STOP"])
    closed = []
    sub.set_on_mail_callback(lambda: closed.append(sub.close()))
    pub, _ = connect("pub")
    t0 = time.monotonic()
    pub.notify("STOP", 1.0)
    while not closed and time.monotonic() - t0 < TIMEOUT:
        time.sleep(0.01)
    assert closed == [True] and time.monotonic() - t0 < 1.0
    forgotten = pm.comms()
    forgotten.set_on_connect_callback(lambda: True)
    forgotten.run("127.0.0.1", db, "ghost")
    assert forgotten.wait_until_connected(2000)
    del forgotten  # pymoos' destructor closes; so does ours
    again, _ = connect("ghost", wait=False)
    assert again.wait_until_connected(2000)
