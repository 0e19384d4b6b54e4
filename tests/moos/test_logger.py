"""The pLogger-like app against our real MOOSDB and client; its files read back with our readers."""
import re
import threading
import time

import pytest
from click.testing import CliRunner

from moos_missions.moos import pymoos
from moos_missions.moos.alog import BinaryRef, iter_records, read_header
from moos_missions.moos.alog_columns import read_columns
from moos_missions.moos.alogscan import scan
from moos_missions.moos.logger import Logger, parse_log_line, session_name, system_line
from moos_missions.moos.mission import MissionFile
from tests.moos.db_helpers import running_db

DIR_NAME = re.compile(r"^T1_\d{1,2}_\d{1,2}_\d{4}_____\d{2}_\d{2}_\d{2}$")


@pytest.fixture
def db_port():
    with running_db("alpha") as port:
        yield port


def _mission(port, tmp_path, block):
    return MissionFile.read("ServerHost = 127.0.0.1\nServerPort = %d\nCommunity = alpha\n\n"
                            "ProcessConfig = pLogger\n{\n  AppTick = 20\n  Path = %s\n  File = T1\n%s}\n"
                            % (port, tmp_path / "logs", block))


class Publisher:
    def __init__(self, port, name="pypub"):
        self.comms = pymoos.comms()
        self.comms.run("127.0.0.1", port, name)
        assert self.comms.wait_until_connected(3000)

    def close(self):
        self.comms.close(True)


def _run(app):
    thread = threading.Thread(target=app.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 5
    while not getattr(app, "directory", "") and time.monotonic() < deadline:
        time.sleep(0.02)
    assert app.directory, "the logger never started"
    return thread


def _wait_logged(app, counts, timeout=5.0):
    """Until the logger has written at least ``counts[var]`` lines of each var."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if all(app.lines_logged.get(var, 0) >= n for var, n in counts.items()):
            return
        time.sleep(0.02)
    raise AssertionError("logged only %s" % app.lines_logged)


def _until_logging(app, pub, var="LOGGER_READY", timeout=5.0):
    """Notify ``var`` every 50 ms until the logger has logged it: its wildcard registration is then
    in force, so what follows is logged whole (a var written twice before it would lose one)."""
    deadline = time.monotonic() + timeout
    while not app.lines_logged.get(var):
        assert time.monotonic() < deadline, "the logger never logged %s" % var
        pub.comms.notify(var, 1.0, -1)
        end = time.monotonic() + 0.05
        while not app.lines_logged.get(var) and time.monotonic() < end:
            time.sleep(0.005)


def _stop(app, thread):
    app.stop()
    thread.join(5)
    assert not thread.is_alive()


def test_wildcard_logging_with_omits_aux_and_binary(db_port, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    block = ("  LogAuxSrc = true\n  WildCardLogging = true\n  WildCardOmitPattern = *_STATUS\n"
             "  WildCardOmitPattern = DB_*\n  WildCardExclusionLog = true\n")
    app = Logger(_mission(db_port, tmp_path, block), pymoos=pymoos)
    thread = _run(app)
    pub = Publisher(db_port)
    try:
        _until_logging(app, pub)
        pub.comms.notify("NAV_X", 10.0, -1)
        pub.comms.notify("MSG_TXT", "hello world, a=1,b=2  end", "myaux", -1)
        pub.comms.notify("SPEED_STATUS", "omitted", -1)
        pub.comms.notify_binary("BIN", b"\x00\x01payload\xff", -1)
        pub.comms.notify("NAV_X", 123457.0, -1)
        pub.comms.notify("MOOS_DEBUG", "pypub AllStop: clear", -1)
        pub.comms.notify("MOOS_DEBUG", "skewed", time.time() - 60)
        _wait_logged(app, {"NAV_X": 2, "MSG_TXT": 1, "BIN": 1, "MOOS_DEBUG": 2})
    finally:
        pub.close()
        _stop(app, thread)
    root = app.root
    assert DIR_NAME.match(root) and app.directory == str(tmp_path / "logs" / root)
    alog = tmp_path / "logs" / root / (root + ".alog")
    header = read_header(alog)
    assert header.log_file == "%s/%s/%s.alog" % (tmp_path / "logs", root, root)
    assert abs(header.logstart - time.time()) < 60
    records = list(iter_records(alog, []))
    by_var = {}
    for rec in records:
        by_var.setdefault(rec.var, []).append(rec)
    assert [r.value for r in by_var["NAV_X"]] == [10.0, 123457.0]
    msg = by_var["MSG_TXT"][0]
    assert (msg.src, msg.src_aux, msg.value) == ("pypub", "myaux", "hello world, a=1,b=2  end")
    assert "SPEED_STATUS" not in by_var and not any(v.startswith("DB_") for v in by_var)
    assert "LOGGER_DIRECTORY" in by_var  # its own post, as pLogger logs it
    assert all(0 <= r.time < 30 for r in records if r.value != "skewed")
    assert sorted(r.time < -50 for r in by_var["MOOS_DEBUG"]) == [False, True]  # the alog keeps skewed mail
    text = alog.read_text()
    assert re.search(r"\n\d+\.\d{5} {7,}NAV_X {16}pypub {11}123457\.00000 \n", text)
    ref = by_var["BIN"][0].value
    assert isinstance(ref, BinaryRef) and ref.file == root + ".blog" and ref.nbytes == 10
    blog = (tmp_path / "logs" / root / (root + ".blog")).read_bytes()
    assert blog[ref.offset:ref.offset + ref.nbytes] == b"\x00\x01payload\xff"
    assert blog[:ref.offset].decode().split()[1:] == ["BIN", "pypub"]
    ylog = tmp_path / "logs" / root / (root + ".ylog")
    system = list(iter_records(ylog))
    assert [(r.var, r.src, r.value) for r in system] == [("MOOS_DEBUG", "pypub", "pypub AllStop: clear")]
    line = ylog.read_text().split("\n")[-2]
    assert line == system_line(system[0].time, "MOOS_DEBUG", "pypub", "pypub AllStop: clear")[:-1]
    assert line[10:] == " MOOS_DEBUG           pypub                pypub AllStop: clear "
    excluded = [r.var for r in iter_records(tmp_path / "logs" / root / (root + ".xlog"))]
    assert "SPEED_STATUS" in excluded
    moos_copy = (tmp_path / "logs" / root / (root + "._moos")).read_text()
    assert moos_copy.startswith("%" * 59 + "\n%% LOG FILE:") and moos_copy.endswith(app.mission.text)
    assert (tmp_path / ".LastOpenedMOOSLogDirectory").read_text() == \
        "LastOpenedLoggingDirectory=%s\n" % app.directory
    cols = read_columns(alog)
    assert [r[:5] for r in cols.records()] == [r[:5] for r in records]
    assert next(v for v in scan(alog).variables if v.var == "NAV_X").lines == 2


def test_named_variables_only_restart_and_copy_request(db_port, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bhv = tmp_path / "alpha._bhv"
    bhv.write_text("Behavior = BHV_Waypoint\n")
    block = "  Log = NAV_Y @ 0\n  Log = DEPLOY @ 0 NOSYNC\n  DoublePrecision = 2\n  FileTimeStamp = false\n"
    app = Logger(_mission(db_port, tmp_path, block), pymoos=pymoos)
    thread = _run(app)
    pub = Publisher(db_port, "pHelmIvP")
    try:  # each var written once: a registration after the write still gets it (B.1)
        pub.comms.notify("NAV_Y", -20.125, -1)
        pub.comms.notify("DEPLOY", "true", "12:waypt_survey", -1)
        pub.comms.notify("NAV_X", 1.0, -1)  # not named: not logged
        pub.comms.notify("PLOGGER_CMD", "COPY_FILE_REQUEST=%s" % bhv, -1)
        _wait_logged(app, {"NAV_Y": 1, "DEPLOY": 1})
        deadline = time.monotonic() + 5
        while not (tmp_path / "logs" / "T1" / bhv.name).exists() and time.monotonic() < deadline:
            time.sleep(0.02)  # the copy request
    finally:
        pub.close()
        _stop(app, thread)
    assert app.root == "T1"
    alog = tmp_path / "logs" / "T1" / "T1.alog"
    records = list(iter_records(alog))
    assert [(r.var, r.src, r.src_aux, r.value) for r in records] == [
        ("NAV_Y", "pHelmIvP", "", -20.12), ("DEPLOY", "pHelmIvP", "", "true")]  # LogAuxSrc off
    assert "-20.12       \n" in alog.read_text()  # DoublePrecision 2, padded to 12
    assert (tmp_path / "logs" / "T1" / "alpha._bhv").read_text() == bhv.read_text()


def test_logger_restart_opens_a_new_session(db_port, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    app = Logger(_mission(db_port, tmp_path, "  Log = NAV_X @ 0\n  File = R\n"), pymoos=pymoos)
    thread = _run(app)
    pub = Publisher(db_port)
    try:
        first = app.directory
        time.sleep(1.1)  # the next directory name is a second later
        pub.comms.notify("LOGGER_RESTART", "true", -1)
        deadline = time.monotonic() + 5
        while app.directory == first and time.monotonic() < deadline:
            time.sleep(0.02)
        pub.comms.notify("NAV_X", 3.0, -1)
        _wait_logged(app, {"NAV_X": 1})
    finally:
        pub.close()
        _stop(app, thread)
    assert app.directory != first
    assert [r.value for r in iter_records(app.directory + "/" + app.root + ".alog")] == [3.0]
    assert list(iter_records(first + "/" + first.rsplit("/", 1)[1] + ".alog")) == []


def test_bad_log_line_refuses_to_start(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    app = Logger(MissionFile.read("ProcessConfig = pLogger\n{\n  Log = NAV_X @ soon\n}\n"))
    assert app.on_startup() is False
    assert any("Log = NAV_X @ soon" in w and "'soon'" in w for w in app.appcast.config_warnings)


def test_session_name_and_log_lines():
    when = time.mktime((2026, 6, 4, 9, 5, 7, 0, 0, -1))
    assert session_name("LOG_ABE", when) == "LOG_ABE_4_6_2026_____09_05_07"
    assert session_name("LOG_ABE", when, stamp=False) == "LOG_ABE"
    assert parse_log_line("NAV_X @ 0.5 NOSYNC") == ("NAV_X", 0.5, ["NOSYNC"])
    assert parse_log_line("DEPLOY") == ("DEPLOY", 0.0, [])
    with pytest.raises(ValueError, match="expected VAR @ period"):
        parse_log_line(" @ 3")


def test_system_line_matches_pLogger():
    assert system_line(6.947968, "MOOS_DEBUG", "pHelmIvP", "pHelmIvP AllStop: ManualOverride") == \
        "6.947968   MOOS_DEBUG           pHelmIvP             pHelmIvP AllStop: ManualOverride \n"
    assert system_line(151.98400, "MOOS_DEBUG", "pHelmIvP", "x").startswith("151.984    MOOS_DEBUG")


def test_command_line_help_example_interface():
    runner = CliRunner()
    command = Logger.command()
    help_text = runner.invoke(command, ["--help"]).output
    assert "pLogger-format .alog" in help_text and "--example" in help_text
    example = runner.invoke(command, ["--example"]).output
    assert example.startswith("ProcessConfig = pLogger\n{") and "WildCardOmitPattern = *_STATUS" in example
    assert MissionFile.read(example).process_config("pLogger").get("File") == "MOOSLog"
    interface = runner.invoke(command, ["--interface"]).output
    assert "LOGGER_RESTART" in interface and "LOGGER_DIRECTORY" in interface


@pytest.mark.parametrize("line, message", [
    ("DoublePrecision = -3", "DoublePrecision = -3: outside [0, 17]"),
    ("DoublePrecision = five", "DoublePrecision = five: not a whole number"),
    ("Log = NAV_X @ soon", "period 'soon' is not a number"),
])
def test_bad_config_stops_at_startup_naming_the_field(db_port, tmp_path, monkeypatch, caplog, line,
                                                      message):
    monkeypatch.chdir(tmp_path)
    app = Logger(_mission(db_port, tmp_path, "  %s\n" % line), pymoos=pymoos)
    assert app.run() == 1  # at start-up, not a traceback at the first double logged
    assert message in caplog.text
    assert not (tmp_path / "logs").exists()


def test_unwritable_path_stops_at_startup_naming_it(db_port, tmp_path, monkeypatch, caplog):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "logs").write_text("a file where the log directory should go")
    app = Logger(_mission(db_port, tmp_path, ""), pymoos=pymoos)
    assert app.run() == 1
    assert "Path = %s: cannot write the log there" % (tmp_path / "logs") in caplog.text
    assert (tmp_path / "logs").read_text().startswith("a file")


def test_a_copy_request_that_fails_is_a_warning_and_logging_goes_on(db_port, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    app = Logger(_mission(db_port, tmp_path, "  Log = NAV_X @ 0\n  FileTimeStamp = false\n"),
                 pymoos=pymoos)
    thread = _run(app)
    pub = Publisher(db_port)
    own_log = tmp_path / "logs" / "T1" / "T1.alog"
    try:  # copying the log onto itself: shutil.SameFileError used to end the app
        pub.comms.notify("PLOGGER_CMD", "COPY_FILE_REQUEST=%s" % own_log, -1)
        deadline = time.monotonic() + 5
        while not app.appcast.run_warnings and time.monotonic() < deadline:
            time.sleep(0.02)
        pub.comms.notify("NAV_X", 5.0, -1)
        _wait_logged(app, {"NAV_X": 1})
        assert thread.is_alive()
    finally:
        pub.close()
        _stop(app, thread)
    (warning,) = app.appcast.run_warnings
    assert warning.startswith("COPY_FILE_REQUEST: cannot copy %s: " % own_log)
    assert [r.value for r in iter_records(own_log)] == [5.0]
