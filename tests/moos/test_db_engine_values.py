"""DBEngine rules the mutation check found untested (issue 15), driven packet by packet on a set clock:
DB_CLEAR and the write rate, ALL entries' aux and community, the Poison's time, wildcard
unregistering of never-subscribed variables, DB_VARSUMMARY writers and times, type-lock log lines."""
import logging

import pytest

from moos_missions.moos import db_vars, moostime
from moos_missions.moos.codec import (DOUBLE, NOTIFY, POISON, SERVER_REQUEST, STRING, TIMING, WILDCARD_REGISTER,
                                      WILDCARD_UNREGISTER, MOOSMsg, decode_packet)
from moos_missions.moos.db_engine import NOT_SET, REFRESH_PERIOD, DBEngine, parse_filter


class Clock:
    """The DB's MOOSTime, set by the test."""

    def __init__(self, t: float = 0.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def engine():
    eng = DBEngine()
    eng.local_time = clock = Clock(100.0)
    eng.start_time = eng._last_refresh = 100.0
    ok, _ = eng.connect("app", False, 100.0)
    assert ok
    return eng, clock


def send(eng, *msgs):
    reply, _ = eng.handle_packet("app", list(msgs))
    return decode_packet(reply)[1:]   # the sync client's NULL first


def note(key, value, **kw):
    if isinstance(value, str):
        return MOOSMsg(NOTIFY, STRING, key, string=value, time=0.0, src="app", **kw)
    return MOOSMsg(NOTIFY, DOUBLE, key, double=value, time=0.0, src="app", **kw)


def ask(key):
    return MOOSMsg(SERVER_REQUEST, STRING, key, src="app", id=7)


def all_entries(eng):
    return {m.key: m for m in send(eng, ask("ALL"))}


def test_db_clear_forgets_types_and_rates_and_the_next_refresh_counts_from_zero():
    eng, clock = engine()
    clock.t = 100.5
    send(eng, note("X", 1.0), note("X", 2.0), note("X", 3.0))
    clock.t = 101.0
    send(eng, ask("DB_CLEAR"))
    entries = all_entries(eng)
    for key, entry in entries.items():
        assert (entry.data_type, entry.time, entry.double2) == (NOT_SET, -1.0, 0.0), key
    clock.t = 101.5
    send(eng, note("X", 4.0), note("X", 5.0), note("X", 6.0))
    clock.t = 100.0 + REFRESH_PERIOD      # the next packet refreshes: 3 writes in 2 s
    send(eng, note("Y", 1.0))
    assert all_entries(eng)["X"].double2 == pytest.approx(3 / REFRESH_PERIOD)


def test_all_entries_carry_writer_aux_community_and_time_since_start():
    eng, clock = engine()
    clock.t = 104.25
    send(eng, note("X", 2.5, src_aux="aux1", community="#1"))
    x = all_entries(eng)["X"]
    assert (x.double, x.src, x.src_aux, x.community, x.time) == (2.5, "app", "aux1", "#1", 4.25)


def test_poison_carries_the_reason_and_the_db_time():
    eng, clock = engine()
    clock.t = 123.5
    ok, packet = eng.connect("app", True, 0.0)
    assert not ok
    (msg,) = decode_packet(packet)
    assert (msg.msg_type, msg.data_type, msg.key, msg.time) == (POISON, STRING, "", 123.5)
    assert msg.string == b'A client of this name ("app") already exists'


def test_wildcard_unregister_of_variables_never_subscribed_is_quiet():
    eng, _ = engine()
    send(eng, note("X", 1.0))
    assert send(eng, MOOSMsg(WILDCARD_UNREGISTER, STRING, string="AppPattern=*,VarPattern=*", src="app")) == []
    assert "app" not in eng._vars["X"].subscribers


def test_var_summary_shows_placeholders_pending_writes_and_write_times():
    eng, clock = engine()
    eng.handle_packet("app", [MOOSMsg("R", DOUBLE, "Y", double=0.0, src="app")])   # registered, unwritten
    clock.t = 101.0
    send(eng, note("X", 2.5))
    clock.t = 100.0 + REFRESH_PERIOD
    send(eng, note("Z", 1.0))            # refresh: DB_VARSUMMARY is the last DB variable posted
    lines = {line.split()[0]: line for line in eng._vars[db_vars.DB_VARSUMMARY].current.string.decode().split("\n")}
    warp = moostime.get_time_warp()
    assert lines["X"] == db_vars.var_summary_line("X", 101.0 / warp, "app", 0.5, DOUBLE, "2.5")
    assert lines["Y"] == db_vars.var_summary_line("Y", eng._vars["Y"].created, db_vars.NEVER_WRITTEN, 0.0,
                                                  NOT_SET, "")
    assert lines[db_vars.DB_VARSUMMARY].split()[2] == db_vars.PLACEHOLDER_WRITER   # not yet posted
    assert moostime.set_time_warp(2.0)
    try:   # the written time is shown on the wall clock: MOOSTime / warp
        assert eng._var_summary().split("\n")[sorted(eng._vars).index("X")] == \
            db_vars.var_summary_line("X", 101.0 / 2.0, "app", 0.5, DOUBLE, "2.5")
    finally:
        moostime.set_time_warp(warp)


@pytest.mark.parametrize("second, logged", [
    (note("V", "text"), "(=text)"),
    (MOOSMsg(NOTIFY, STRING, "V", string=b"\xff bad", time=0.0, src="app"), "(=\ufffd bad)"),
    (MOOSMsg(NOTIFY, "B", "V", string=b"\x00" * 5, time=0.0, src="app"), "(=BINARY DATA [0.005 kB])"),
])
def test_type_lock_rejections_log_the_value_as_the_real_db(caplog, second, logged):
    eng, _ = engine()
    send(eng, note("V", 1.0))
    with caplog.at_level(logging.INFO, logger="moos_missions.moos.db_engine"):
        send(eng, second)
    assert logged in caplog.text and eng._vars["V"].current.double == 1.0


def test_type_lock_rejection_of_a_double_logs_it_in_twenty_columns(caplog):
    eng, _ = engine()
    send(eng, note("V", "text"))
    with caplog.at_level(logging.INFO, logger="moos_missions.moos.db_engine"):
        send(eng, note("V", 2.5))
    assert "(=2.5000              )" in caplog.text


def test_parse_filter_defaults_are_empty_and_quiet_and_a_bad_interval_is_named(caplog):
    with caplog.at_level(logging.WARNING, logger="moos_missions.moos.db_engine"):
        assert parse_filter("AppPattern=*") == ("*", "", 0.0)
        assert caplog.text == ""                       # no Interval given: 0, nothing to warn about
        assert parse_filter("AppPattern=*,VarPattern=X,Interval=soon") == ("*", "X", 0.0)
    assert caplog.messages == ["wildcard registration 'AppPattern=*,VarPattern=X,Interval=soon': Interval is "
                               "not a number, using 0"]


def test_wildcard_register_with_an_interval_counts_it_from_the_current_value():
    eng, clock = engine()
    clock.t = 101.0
    send(eng, note("X", 1.0))
    got = send(eng, MOOSMsg(WILDCARD_REGISTER, STRING, string="AppPattern=*,VarPattern=X,Interval=1.0",
                            src="app"))
    assert [(m.key, m.double) for m in got] == [("X", 1.0)]     # the current value, at once
    clock.t = 101.5
    send(eng, note("X", 2.0))          # 0.5 s after that delivery: inside the interval, dropped
    clock.t = 102.25
    assert [(m.key, m.double) for m in send(eng, note("X", 3.0))] == [("X", 3.0)]


def test_disconnect_forgets_the_client_and_its_filters_and_ignores_strangers():
    eng, _ = engine()
    eng.disconnect("nobody")                          # never connected: nothing happens
    assert eng.client_names == ["app"]
    eng.connect("b", False, 100.0)
    eng.handle_packet("b", [MOOSMsg(WILDCARD_REGISTER, STRING, string="AppPattern=*,VarPattern=X*", src="b")])
    eng.disconnect("b")
    eng.connect("b", False, 100.0)                    # the same name again: a new client, no old filters
    send(eng, note("X1", 1.0))                        # first write of X1
    reply, _ = eng.handle_packet("b", [note("OTHER", 0.0)])
    assert [m.key for m in decode_packet(reply)[1:]] == []


def test_interval_is_per_subscriber_and_a_gap_of_exactly_the_interval_delivers():
    eng, clock = engine()
    eng.connect("b", False, 100.0)
    eng.handle_packet("app", [MOOSMsg("R", DOUBLE, "X", double=1.0, src="app")])    # every 1 s
    eng.handle_packet("b", [MOOSMsg("R", DOUBLE, "X", double=0.0, src="b")])        # every write
    clock.t = 101.0
    send(eng, note("X", 1.0))                          # first: delivered to both
    clock.t = 101.5
    got = send(eng, note("X", 2.0))                    # app: inside its interval, dropped
    assert got == []
    reply, _ = eng.handle_packet("b", [note("OTHER", 0.0)])
    assert [m.double for m in decode_packet(reply)[1:] if m.key == "X"] == [1.0, 2.0]   # b: both
    clock.t = 102.0
    assert [m.double for m in send(eng, note("X", 3.0))] == [3.0]   # 1.0 s after the last delivery


def test_db_event_carries_the_db_as_writer_its_community_and_the_time():
    eng, clock = engine()
    clock.t = 103.0
    eng.connect("b", False, 103.0)
    (event,) = send(eng, MOOSMsg("R", DOUBLE, db_vars.DB_EVENT, double=0.0, src="app"))
    assert (event.string, event.src, event.community, event.time) == (b"connected=b", "MOOSDB_#1", "#1", 103.0)


def test_type_lock_log_line_is_the_real_dbs(caplog):
    eng, _ = engine()
    send(eng, note("V", 1.0))
    with caplog.at_level(logging.INFO, logger="moos_missions.moos.db_engine"):
        send(eng, note("V", "text"))
    assert caplog.messages == ['Attempting to update var "V" which is type D with data type S by client app (=text)']


def test_db_variables_have_their_types_before_their_first_write_and_odd_specs_are_read():
    eng, _ = engine()
    entries = all_entries(eng)
    assert (entries[db_vars.DB_TIME].data_type, entries[db_vars.DB_CLIENTS].data_type) == (DOUBLE, STRING)
    for kind in (WILDCARD_REGISTER, WILDCARD_UNREGISTER):   # not UTF-8: read with a replacement char
        assert send(eng, MOOSMsg(kind, STRING, string=b"AppPattern=*,VarPattern=X\xff", src="app")) == []
    assert ("*", "X\ufffd") in eng._filters["app"]


def test_qos_latency_is_the_db_time_minus_the_timing_message_time_in_ms():
    eng, clock = engine()
    eng.connect("a", True, 100.0)
    eng.handle_packet("a", [MOOSMsg(TIMING, DOUBLE, "_async_timing", time=99.75, src="a")])   # 250 ms
    clock.t = 101.0
    eng.handle_packet("a", [MOOSMsg(TIMING, DOUBLE, "_async_timing", time=100.9, src="a")])   # 100 ms
    clock.t = 100.0 + REFRESH_PERIOD
    send(eng, note("X", 1.0))                           # refresh posts DB_QOS
    # recent:max:min:avg, the average leaving out the first (set-up) sample
    assert eng._vars[db_vars.DB_QOS].current.string.startswith(b"a=100:250:100:100,")


def test_var_and_proc_summary_replies_carry_the_db_as_writer_and_their_times():
    eng, clock = engine()
    send(eng, MOOSMsg("R", DOUBLE, "X", double=0.0, src="app"))
    clock.t = 105.5
    (var_summary,) = send(eng, ask("VAR_SUMMARY"))
    assert (var_summary.key, var_summary.time, var_summary.src, var_summary.id) == \
        ("VAR_SUMMARY", 105.5, "MOOSDB_#1", 7)
    (proc,) = send(eng, ask("PROC_SUMMARY"))            # one reply per client; time since the DB started
    assert (proc.key, proc.time, proc.src, proc.id) == ("PROC_SUMMARY", 5.5, "MOOSDB_#1", 7)
    assert proc.string == b"app:SUBSCRIBED=,X,PUBLISHED="


def test_numeric_db_posts_carry_the_refresh_time_and_no_string():
    eng, clock = engine()
    send(eng, MOOSMsg("R", DOUBLE, db_vars.DB_UPTIME, double=0.0, src="app"))
    clock.t = 100.0 + REFRESH_PERIOD
    (uptime,) = [m for m in send(eng, note("X", 1.0)) if m.key == db_vars.DB_UPTIME]
    assert (uptime.data_type, uptime.double, uptime.string, uptime.time, uptime.src) == \
        (DOUBLE, REFRESH_PERIOD, b"", 100.0 + REFRESH_PERIOD, "MOOSDB_#1")


def test_client_names_that_are_not_utf8_go_out_as_they_came_in():
    eng, clock = engine()
    name = b"bo\xffat".decode("utf-8", "surrogateescape")   # as db.py reads a handshake name
    assert eng.connect(name, False, 100.0)[0]
    ok, packet = eng.connect(name, False, 100.0)
    assert not ok and decode_packet(packet)[0].string == b'A client of this name ("bo\xffat") already exists'
    clock.t = 100.0 + REFRESH_PERIOD
    send(eng, note("X", 1.0))
    assert eng._vars[db_vars.DB_CLIENTS].current.string == b"bo\xffat,app,"   # newest first


def test_a_plain_register_with_an_interval_counts_it_from_the_current_value():
    eng, clock = engine()
    clock.t = 101.0
    send(eng, note("X", 1.0))
    got = send(eng, MOOSMsg("R", DOUBLE, "X", double=1.0, src="app"))
    assert [(m.key, m.double) for m in got] == [("X", 1.0)]
    clock.t = 101.5
    assert send(eng, note("X", 2.0)) == []              # 0.5 s after the register copy: dropped
    clock.t = 102.0
    assert [m.double for m in send(eng, note("X", 3.0))] == [3.0]


def test_the_register_copy_of_a_string_carries_double_minus_1_and_of_a_double_no_string():
    eng, _ = engine()
    send(eng, MOOSMsg(NOTIFY, STRING, "S", double=3.0, string="text", time=0.0, src="app"),
         MOOSMsg(NOTIFY, DOUBLE, "D", double=2.5, string="junk", time=0.0, src="app"))
    got = {m.key: m for m in send(eng, MOOSMsg("R", DOUBLE, "S", double=0.0, src="app"),
                                  MOOSMsg("R", DOUBLE, "D", double=0.0, src="app"))}
    assert (got["S"].double, got["S"].string, got["S"].id) == (-1.0, b"text", -1)
    assert (got["D"].double, got["D"].string, got["D"].id) == (2.5, b"", -1)


def test_disconnect_forgets_plain_subscriptions_and_unregister_of_a_stranger_is_quiet():
    eng, _ = engine()
    eng.connect("b", False, 100.0)
    eng.handle_packet("b", [MOOSMsg("R", DOUBLE, "X", double=0.0, src="b")])
    eng.disconnect("b")
    eng.connect("b", False, 100.0)                     # the same name again: no old subscription
    send(eng, note("X", 1.0))
    reply, _ = eng.handle_packet("b", [note("OTHER", 0.0)])
    assert [m.key for m in decode_packet(reply)[1:]] == []
    reply, _ = eng.handle_packet("b", [MOOSMsg("U", DOUBLE, "X", double=0.0, src="b")])   # never subscribed
    assert decode_packet(reply)[1:] == [] and "b" not in eng._vars["X"].subscribers


def test_write_rates_start_at_0_and_count_each_refresh_period_alone():
    eng, clock = engine()
    eng.handle_packet("app", [MOOSMsg("R", DOUBLE, "Y", double=0.0, src="app")])   # created, unwritten
    assert all_entries(eng)["Y"].double2 == 0.0          # before any refresh
    clock.t = 100.5
    send(eng, note("X", 1.0), note("X", 2.0), note("X", 3.0))
    clock.t = 100.0 + REFRESH_PERIOD                     # refresh: 3 writes in the period
    send(eng, note("Z", 0.0))
    assert all_entries(eng)["X"].double2 == pytest.approx(3 / REFRESH_PERIOD)
    clock.t = 100.0 + 1.5 * REFRESH_PERIOD
    send(eng, note("X", 4.0))
    clock.t = 100.0 + 2 * REFRESH_PERIOD                 # the next period holds 1 write
    send(eng, note("Z", 0.0))
    assert all_entries(eng)["X"].double2 == pytest.approx(1 / REFRESH_PERIOD)


def test_parse_filter_takes_a_value_up_to_the_next_comma_and_an_empty_interval_is_0():
    assert parse_filter("AppPattern=a=b,VarPattern=X,Interval=") == ("a=b", "X", 0.0)


def test_a_rejected_binary_value_is_logged_with_its_size_in_kilobytes(caplog):
    eng, _ = engine()
    send(eng, note("V", 1.0))
    with caplog.at_level(logging.INFO, logger="moos_missions.moos.db_engine"):
        send(eng, MOOSMsg(NOTIFY, "B", "V", string=b"\x00" * 2000, time=0.0, src="app"))
    assert "(=BINARY DATA [2.000 kB])" in caplog.text
