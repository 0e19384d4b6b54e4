"""MOOSApp against our real MOOSDB: lifecycle, status, appcasts, ktm; appcast strings; the CLI."""
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time

import pytest
from click.testing import CliRunner

from moos_missions.moos import ktm, pymoos
from moos_missions.moos.app import MOOSApp, Setting, Var
from moos_missions.moos.appcast import AppCast, AppCastRequests, parse_request
from moos_missions.moos.mission import MissionFile
from tests.moos.db_helpers import running_db

KTM_GROUP = "239.255.42.98"


class EchoApp(MOOSApp):
    """Echoes PING back as <prefix>PING; counts pings for its appcast."""

    app_name = "pEcho"
    summary = "Echo PING for the tests."
    settings = (Setting("prefix", "ECHO_", "prefix of the echoed variable"),)
    subscribes = (Var("PING", "numbers to echo"), Var("<prefix>*", "not a plain name"))
    publishes = (Var("ECHO_PING", "the echoed number"), Var("SAFE", "posted at shutdown"))
    default_app_tick = 20

    def on_startup(self):
        self.prefix = self.config.get("prefix", "ECHO_")
        self.pings = 0
        self.report_event("started")
        return True

    def on_new_mail(self, mail):
        for msg in mail:
            if msg.key() == "PING":
                self.pings += 1
                self.notify(self.prefix + "PING", msg.double())
        return True

    def build_report(self):
        return "pings: %d\nprefix: %s" % (self.pings, self.prefix)

    def on_shutdown(self):
        self.notify("SAFE", "true")


class Probe:
    """A plain pymoos client that watches what the app posts."""

    def __init__(self, port, names):
        self.mail = []
        self.lock = threading.Lock()
        self.comms = pymoos.comms()

        def on_connect():
            for name in names:
                self.comms.register(name, 0)
            return True

        def on_mail():
            with self.lock:
                self.mail.extend(self.comms.fetch())
            return True

        self.comms.set_on_connect_callback(on_connect)
        self.comms.set_on_mail_callback(on_mail)
        self.comms.run("127.0.0.1", port, "probe")
        assert self.comms.wait_until_connected(3000)

    def wait_for(self, key, predicate=lambda m: True, timeout=5.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                for msg in self.mail:
                    if msg.key() == key and predicate(msg):
                        return msg
            time.sleep(0.02)
        raise AssertionError("no %s within %.1f s; got %s" % (key, timeout,
                                                              sorted({m.key() for m in self.mail})))


@pytest.fixture
def db_port():
    with running_db("testcomm") as port:
        yield port


def _mission(port, warp=1, extra=""):
    return MissionFile.read("ServerHost = 127.0.0.1\nServerPort = %d\nCommunity = testcomm\n"
                            "MOOSTimeWarp = %g\n\nProcessConfig = pEcho\n{\n  AppTick = 20\n"
                            "  prefix = BACK_\n%s}\n" % (port, warp, extra))


def _start(app):
    result = {}
    thread = threading.Thread(target=lambda: result.update(rc=app.run()), daemon=True)
    thread.start()
    return thread, result


def test_lifecycle_mail_status_appcast_and_shutdown(db_port):
    probe = Probe(db_port, ["BACK_PING", "PECHO_STATUS", "APPCAST", "SAFE", "PECHO_ITER_GAP",
                            "PECHO_ITER_LEN"])
    app = EchoApp(_mission(db_port, warp=4, extra="  unknown_thing = 3\n"), pymoos=pymoos)
    assert (app.host, app.port, app.app_tick, app.time_warp) == ("127.0.0.1", db_port, 20, 4)
    thread, result = _start(app)
    try:
        probe.wait_for("PECHO_STATUS")
        probe.comms.notify("PING", 7.5, -1)
        echoed = probe.wait_for("BACK_PING")
        assert echoed.double() == 7.5 and echoed.source() == "pEcho"
        status = probe.wait_for("PECHO_STATUS", lambda m: "BACK_PING," in m.string()).string()
        assert status.startswith("AppErrorFlag=false,Uptime=")
        assert ",MOOSName=pEcho," in status
        assert 'Subscribing="APPCAST_REQ,LOADCAST_REQ,PING,TERM_REPORT_INTERVAL,"' in status
        assert "PECHO_STATUS," in status.split('Publishing="')[1]
        probe.comms.notify("APPCAST_REQ", "node=testcomm,app=pEcho,duration=3,key=probe,"
                                          "thresh=any", -1)
        cast = probe.wait_for("APPCAST", lambda m: "pings: 1" in m.string())
        parsed = AppCast.parse(cast.string())
        assert (parsed.proc, parsed.node) == ("pEcho", "testcomm")
        assert parsed.messages == "pings: 1\nprefix: BACK_\n"
        assert parsed.config_warnings == ["Unhandled config line: unknown_thing = 3"]
        assert parsed.events[0].endswith("]: started")
        # ITER_GAP/ITER_LEN only while uLoadWatch's LOADCAST_REQ is live, as AppCasting apps do
        with probe.lock:
            assert "PECHO_ITER_GAP" not in {m.key() for m in probe.mail}
        probe.comms.notify("LOADCAST_REQ", "duration=1", -1)
        gap = probe.wait_for("PECHO_ITER_GAP").double()
        assert 0.5 < gap < 3.0
        assert probe.wait_for("PECHO_ITER_LEN").double() >= 0.0
    finally:
        app.stop()
        thread.join(5.0)
    assert result == {"rc": 0}
    assert probe.wait_for("SAFE").string() == "true"
    probe.comms.close(True)


def test_appcast_request_for_other_app_is_ignored():
    requests = AppCastRequests("alpha", "pEcho")
    assert not requests.handle("node=alpha,app=pOther,duration=5,key=k", 0.0)
    assert not requests.handle("node=bravo,app=pEcho,duration=5,key=k", 0.0)
    assert not requests.handle("node=alpha,app=pEcho,duration=5", 0.0)  # no key
    assert not requests.wanted(1.0, False)
    assert requests.handle("node=all,app=all,duration=99,key=uMAC_1", 0.0)
    assert requests.wanted(29.0, False) and not requests.wanted(31.0, False)  # capped at 30 s
    assert requests.handle("NODE=alpha,APP=pEcho,DURATION=5,KEY=pmv,THRESH=run_warning", 40.0)
    assert not requests.wanted(41.0, False) and requests.wanted(41.0, True)


def test_parse_request_fields():
    assert parse_request(" node = a , app = b , duration = x , key = k ") == \
        ("a", "b", 0.0, "k", "any")


def test_appcast_string_round_trip_and_cpp_layout():
    cast = AppCast("pEcho", "alpha")
    cast.iteration = 12
    cast.messages = "line one\nline two\n"
    cast.config_warning("bad param")
    cast.event("hello", 1.5)
    for _ in range(3):
        cast.run_warning("stale NAV_X")
    text = cast.to_string()
    assert text == ("proc=pEcho!@#node=alpha!@#iter=12!@#messages=line one!@line two!@!@#"
                    "config_warnings=bad param!@#events_total=1!@#events=[1.50]: hello!@#"
                    "run_warning_total=3!@#run_warnings=3:stale NAV_X")
    back = AppCast.parse(text)
    assert (back.proc, back.node, back.iteration, back.messages) == \
        ("pEcho", "alpha", 12, "line one\nline two\n")
    assert back.run_warnings == {"stale NAV_X": 3} and back.run_warning_total == 3
    assert list(back.events) == ["[1.50]: hello"]
    # the C++ writer repeats iter and leaves empty sections; the reader must not care
    cpp = ("proc=uProc!@#iter=3!@#node=henry!@#iter=3!@#messages=a!@b!@!@#!@#events_total=0!@#"
           "!@#run_warning_total=0!@#")
    parsed = AppCast.parse(cpp)
    assert (parsed.proc, parsed.node, parsed.iteration, parsed.messages) == \
        ("uProc", "henry", 3, "a\nb\n")
    assert "Runtime Warnings" not in parsed.report() and "uProc henry" in parsed.report()


def test_run_warnings_are_bounded_and_retractable():
    cast = AppCast("p")
    for i in range(12):
        cast.run_warning("w%d" % i)
    assert len(cast.run_warnings) == 11 and cast.run_warnings["Other Run Warnings"] == 2
    assert cast.retract_run_warning("w0") and not cast.retract_run_warning("w0")
    assert cast.run_warning_total == 11


def test_ktm_stops_app_after_shutdown_hook(db_port):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as free:
        free.bind(("127.0.0.1", 0))
        ktm_port = free.getsockname()[1]
    probe = Probe(db_port, ["SAFE"])
    app = EchoApp(_mission(db_port), pymoos=pymoos,
                  ktm={"interface": "127.0.0.1", "group": KTM_GROUP, "port": ktm_port})
    thread, result = _start(app)
    deadline = time.monotonic() + 5
    while app.ktm_listener is None and time.monotonic() < deadline:
        time.sleep(0.02)
    replies = ktm.send(pattern="pEc*", group=KTM_GROUP, port=ktm_port, interface="127.0.0.1",
                       wait=0.5)
    thread.join(5.0)
    assert not thread.is_alive() and result == {"rc": 0}
    assert replies and "pEcho" in replies[0] and "committing suicide" in replies[0]
    assert probe.wait_for("SAFE").string() == "true"
    probe.comms.close(True)


def test_ktm_is_opt_in():
    app = EchoApp(MissionFile.read("ProcessConfig = pEcho\n{\n  ktm = true\n}\n"))
    assert app._ktm_options == {}
    assert EchoApp(None)._ktm_options is None
    assert EchoApp(None, ktm=True)._ktm_options == {}


def test_configuration_precedence_and_warnings():
    mission = MissionFile.read("ServerPort = 9100\nProcessConfig = second\n{\n AppTick = 500\n"
                               " CommsTick = 2\n}\n")
    app = EchoApp(mission, moos_name="second", port=9200)
    assert app.port == 9200 and app.host == "localhost"
    assert app.app_tick == 100 and app.comms_tick == 2
    assert any("AppTick 500 above" in w for w in app.appcast.config_warnings)
    with pytest.raises(ValueError, match="ServerPort = 'ninety' is not a number"):
        EchoApp(MissionFile.read("ServerPort = ninety\n\n"))
    mode = EchoApp(MissionFile.read("ProcessConfig = pEcho\n{\n IterateMode = 1\n}\n"))
    assert mode.appcast.config_warnings == ["IterateMode 1 not supported; iterating at AppTick (0)"]
    missing = EchoApp(mission)
    assert missing.app_tick == 20
    assert missing.appcast.config_warnings == ["No mission config block found for pEcho"]


@pytest.mark.parametrize("mission, kwargs, message", [
    ("ServerPort = 70000\n", {}, "m.moos: ServerPort 70000 outside [1, 65535]"),
    ("ServerPort = 9000.5\n", {}, "m.moos: ServerPort 9000.5 is not a whole number"),
    ("", {"port": 0}, "command line: ServerPort 0 outside [1, 65535]"),
    ("MOOSTimeWarp = 1000\n", {}, "m.moos: MOOSTimeWarp 1000 outside (0, 400]"),
    ("", {"time_warp": -1.0}, "command line: MOOSTimeWarp -1 outside (0, 400]"),
])
def test_out_of_range_port_and_warp_are_refused_by_name(tmp_path, mission, kwargs, message):
    path = tmp_path / "m.moos"
    path.write_text(mission)
    with pytest.raises(ValueError) as caught:
        EchoApp(str(path), **kwargs)
    assert str(caught.value).endswith(message)


def test_command_line_says_what_is_out_of_range():
    result = CliRunner().invoke(EchoApp.command(), ["--moos_time_warp", "1000"])
    assert result.exit_code == 1 and isinstance(result.exception, SystemExit)
    assert "Error: command line: MOOSTimeWarp 1000 outside (0, 400]" in result.output


def test_iterate_failure_quits_when_asked(db_port):
    class Failing(EchoApp):
        def iterate(self):
            return False

    app = Failing(_mission(db_port), pymoos=pymoos, quit_on_iterate_fail=True)
    thread, result = _start(app)
    thread.join(5.0)
    assert result == {"rc": 1}


def test_example_and_interface_from_declarations():
    example = EchoApp.example()
    block = MissionFile.read(example + "\n", strict=True).process_config("pEcho")
    assert block["AppTick"] == "20" and block["prefix"] == "ECHO_"
    assert EchoApp(MissionFile.read(example + "\n")).appcast.config_warnings == []
    interface = EchoApp.interface()
    assert "PING" in interface.split("PUBLICATIONS:")[0]
    assert "PECHO_STATUS" in interface.split("PUBLICATIONS:")[1]


def test_command_answers_help_example_interface(tmp_path):
    command = EchoApp.command()
    runner = CliRunner()
    helped = runner.invoke(command, ["--help"])
    assert helped.exit_code == 0 and "Echo PING for the tests." in helped.output
    assert "--example" in helped.output and "--interface" in helped.output
    assert "Only with --ktm (or ktm = true in its block) does it hear ktm" in " ".join(
        helped.output.split())  # listening is opt-in, and the help says so
    example = runner.invoke(command, ["--example", "--moos_name", "pEcho2"])
    assert example.output.startswith("ProcessConfig = pEcho2\n{")
    assert "SUBSCRIPTIONS:" in runner.invoke(command, ["--moos_print_interface"]).output
    bad = runner.invoke(command, [str(tmp_path / "absent.moos")])
    assert bad.exit_code != 0 and "cannot read mission file" in bad.output


def test_main_runs_as_pantler_launches_and_exits_on_sigterm(db_port, tmp_path):
    mission = tmp_path / "m.moos"
    mission.write_text("ServerHost = 127.0.0.1\nServerPort = %d\nProcessConfig = pShout\n{\n"
                       "  AppTick = 10\n}\n" % db_port)
    script = textwrap.dedent("""
        import sys
        from moos_missions.moos.app import MOOSApp

        class Shout(MOOSApp):
            app_name = "pShout"
            def iterate(self):
                return self.notify("SHOUT", "hi")
            def on_shutdown(self):
                self.notify("SAFE", "bye")

        Shout.main(sys.argv[1:])
    """)
    probe = Probe(db_port, ["SHOUT", "SAFE"])
    proc = subprocess.Popen([sys.executable, "-c", script, str(mission), "pShout",
                             "--moos_suicide_disable"], env={"SPLASH_PYMOOS": "python",
                                                             "PATH": "/usr/bin:/bin"},
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        assert probe.wait_for("SHOUT", timeout=10).string() == "hi"
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=10)
    finally:
        proc.kill()
    assert proc.returncode == 0, out
    assert probe.wait_for("SAFE").source() == "pShout"
    probe.comms.close(True)
