"""pSplashAgent against our MOOSDB over TCP on 127.0.0.1: a scripted feed of the own navigation,
the other players' node reports and the shoreside variables; what it publishes is checked."""
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from moos_missions.apps.psplashagent import NEVER_WRITTEN, SplashAgent
from moos_missions.missions import gamevars as gv
from moos_missions.missions.field import FIELDS
from moos_missions.moos import ktm, pymoos
from moos_missions.moos.mission import MissionFile
from splash.ctf.actions import action_map, actions_to_commands
from splash.ctf.policy import make_policy
from tests.moos.db_helpers import running_db


NAMES = ["blue_one", "blue_two", "red_one", "red_two"]
KTM_GROUP = "239.255.42.99"   # a test group of its own, not the MOOS default
# sim-frame positions/headings of the scripted game (blue_one attacks from mid-field)
SIM_POS = np.array([[100.0, 50.0], [120.0, 26.7], [40.0, 26.7], [40.0, 53.3]])
SIM_HEADING = np.array([-80.0, -90.0, 90.0, 90.0])


class Watcher:
    """Sees every variable pSplashAgent publishes (wildcard), with arrival times."""

    def __init__(self, port):
        self.mail, self.lock = [], threading.Lock()
        self.comms = pymoos.comms()
        self.comms.set_on_connect_callback(lambda: self.comms.register("*", "pSplashAgent", 0) or True)
        self.comms.set_on_mail_callback(self._on_mail)
        self.comms.run("127.0.0.1", port, "watcher")
        assert self.comms.wait_until_connected(3000)

    def _on_mail(self):
        got = self.comms.fetch()
        with self.lock:
            self.mail.extend((time.monotonic(), m.key(), m.double() if m.is_double() else m.string())
                             for m in got)
        return True

    def values(self, key):
        with self.lock:
            return [(t, v) for t, k, v in self.mail if k == key]

    def keys(self):
        with self.lock:
            return {k for _, k, _ in self.mail}

    def wait(self, key, predicate=lambda v: True, timeout=5.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            hits = [(t, v) for t, v in self.values(key) if predicate(v)]
            if hits:
                return hits[0]
            time.sleep(0.02)
        raise AssertionError("no %s within %.1f s; saw %s" % (key, timeout, sorted(self.keys())))


class Feeder:
    """Posts the scripted game at 10 Hz: NAV_* (as iM300 would), NODE_REPORT_<V> (pNodeReportParse),
    FLAG_SUMMARY and TAGGED_VEHICLES (the shoreside, bridged), and one malformed report a cycle."""

    def __init__(self, port, field, skip=()):
        self.field, self.skip = field, set(skip)
        self.comms = pymoos.comms()
        self.comms.run("127.0.0.1", port, "feeder")
        assert self.comms.wait_until_connected(3000)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def start(self):
        self.thread.start()
        return self

    def _run(self):
        mx, my = self.field.to_moos(SIM_POS[:, 0], SIM_POS[:, 1])
        hd = self.field.heading_to_moos(SIM_HEADING)
        flags = "x=140,y=40,width=3,range=10,primary_color=red,type=circle,label=red # " \
                "x=20,y=40,width=3,range=10,primary_color=blue,type=circle,label=blue"
        while not self._stop.is_set():
            c = self.comms
            c.notify("NAV_X", float(mx[0]), -1)
            c.notify("NAV_Y", float(my[0]), -1)
            c.notify("NAV_HEADING", float(hd[0]), -1)
            c.notify("NAV_SPEED", 0.5, -1)
            c.notify("NODE_REPORT_RED_ONE", "NAME=red_one,X=garbage", -1)   # must not cost the rest
            for a, name in enumerate(NAMES[1:], 1):
                var = "NODE_REPORT_" + name.upper()
                if var not in self.skip:
                    c.notify(var, gv.format_node_report(name, float(mx[a]), float(my[a]), 0.5, float(hd[a]),
                                                        group=name.split("_")[0]), -1)
            c.notify("FLAG_SUMMARY", flags, -1)
            c.notify("TAGGED_VEHICLES", "", -1)
            self._stop.wait(0.1)

    def stop(self):
        self._stop.set()
        self.thread.join(2.0)
        self.comms.close(True)


def _mission(port, extra=""):
    return ("ServerHost = 127.0.0.1\nServerPort = %d\nCommunity = blue_one\nMOOSTimeWarp = 1\n\n"
            "ProcessConfig = pSplashAgent\n{\n  AppTick = 10\n  field = popolopen\n"
            "  policy = attacker:easy\n  nav_stale = 0.6\n  report_stale = 1.0\n%s}\n" % (port, extra))


def _expected_command(field):
    cfg = field.sim_config()
    state_obs = field.observe(cfg, np.stack(field.to_moos(SIM_POS[:, 0], SIM_POS[:, 1]), -1),
                              field.heading_to_moos(SIM_HEADING), np.zeros(4, bool), np.zeros(4, bool),
                              np.full(4, 30.0), [0, 0])
    policy = make_policy("attacker:easy", cfg, 0, 1, 0)
    speed, rel = actions_to_commands(action_map(cfg), policy.act(state_obs[:1]))
    return float(speed[0]), (float(field.heading_to_moos(SIM_HEADING[0])) + float(rel[0])) % 360


def test_scripted_feed_fresh_inputs_policy_commands_then_safe_command():
    field = FIELDS["popolopen"]()
    want_speed, want_heading = _expected_command(field)
    with running_db("blue_one") as port:
        watcher = Watcher(port)
        partial = Feeder(port, field, skip={"NODE_REPORT_RED_TWO"}).start()
        app = SplashAgent(MissionFile.read(_mission(port)), pymoos=pymoos)
        result = {}
        thread = threading.Thread(target=lambda: result.update(rc=app.run()), daemon=True)
        thread.start()
        full = None
        try:
            watcher.wait("POLICY_STATUS", lambda v: "state=waiting" in v and "age_NAV_X=0" in v)
            time.sleep(0.5)
            assert not watcher.values("RLA_SPEED") and not watcher.values("ACTION")   # red_two unheard
            partial.stop()
            full = Feeder(port, field).start()
            started = time.monotonic()
            t_first, first_speed = watcher.wait("RLA_SPEED")
            assert t_first >= started
            time.sleep(0.6)
            speeds = [v for _, v in watcher.values("RLA_SPEED")]
            headings = [v for _, v in watcher.values("RLA_HEADING")]
            assert len(speeds) >= 4 and set(speeds) == {want_speed}
            assert max(abs((h - want_heading + 180) % 360 - 180) for h in headings) < 0.05
            assert {v for _, v in watcher.values("ACTION")} == {"CONTROL"}
            assert watcher.values("POLICY_HEARTBEAT")[-1][1] >= 4
            full.stop()
            stopped = time.monotonic()
            t_safe, _ = watcher.wait("RLA_SPEED", lambda v: v == 0.0, timeout=3.0)
            assert 0.3 < t_safe - stopped < 1.5                    # nav_stale 0.6 s, then one tick
            event = watcher.wait("POLICY_EVENT", lambda v: v.startswith("safe command: stale inputs"))[1]
            assert "NAV_X" in event
            time.sleep(0.4)
            assert watcher.values("RLA_SPEED")[-1][1] == 0.0        # nothing but the safe command after
        finally:
            for feeder in (partial, full):
                if feeder is not None:
                    feeder.stop()
            app.stop()
            thread.join(5.0)
        assert not thread.is_alive() and result == {"rc": 0}
        written = watcher.keys()
        assert not written & NEVER_WRITTEN and not {"DESIRED_SPEED", "DESIRED_HEADING"} & written
        assert {"POLICY_MODEL", "POLICY_STATUS", "RLA_ACTION_COUNT"} <= written
        assert app.bad_mail > 0
        watcher.comms.close(True)


def _free_udp_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as free:
        free.bind(("127.0.0.1", 0))
        return free.getsockname()[1]


@pytest.mark.slow
@pytest.mark.parametrize("how", ["SIGTERM", "SIGINT", "ktm"])
def test_signal_or_ktm_posts_the_safe_command_once_and_exits(tmp_path, how):
    field = FIELDS["popolopen"]()
    with running_db("blue_one") as port:
        mission = tmp_path / "agent.moos"
        mission.write_text(_mission(port))
        watcher = Watcher(port)
        feeder = Feeder(port, field).start()
        ktm_port = _free_udp_port()
        if how == "ktm":
            cmd = [sys.executable, "-c", _KTM_RUNNER, str(mission), KTM_GROUP, str(ktm_port)]
        else:
            cmd = [sys.executable, "-m", "moos_missions.apps.psplashagent", str(mission)]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                env=dict(os.environ, SPLASH_PYMOOS="python"))
        try:
            watcher.wait("RLA_SPEED", lambda v: v > 0, timeout=60.0)   # a loaded machine starts slowly
            feeder.stop()
            feeder = None
            time.sleep(0.05)
            n_before = len(watcher.values("RLA_SPEED"))
            if how == "ktm":
                ktm.send(pattern="pSplash*", group=KTM_GROUP, port=ktm_port, interface="127.0.0.1", wait=0.3)
            else:
                proc.send_signal(getattr(signal, how))
            rc = proc.wait(timeout=60)
        finally:
            if feeder is not None:
                feeder.stop()
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        assert rc == 0, proc.stderr.read().decode()
        time.sleep(0.2)
        after = [v for _, v in watcher.values("RLA_SPEED")[n_before:]]
        assert after[-1] == 0.0 and after.count(0.0) == 1
        assert watcher.values("POLICY_EVENT")[-1][1] == "stopped: shutdown"
        watcher.comms.close(True)


# runs the app in a child with a ktm listener on the test's group/port (the CLI's --ktm uses the
# standard group, which a test must not share with other MOOS processes on the machine)
_KTM_RUNNER = """
import sys
from moos_missions.apps.psplashagent import SplashAgent
app = SplashAgent(sys.argv[1], ktm={"interface": "127.0.0.1", "group": sys.argv[2], "port": int(sys.argv[3])})
sys.exit(SplashAgent._run_with_signals(app))
"""


def test_a_lost_moosdb_connection_ends_the_app():
    field = FIELDS["popolopen"]()
    with running_db("blue_one") as port:
        watcher = Watcher(port)
        feeder = Feeder(port, field).start()
        app = SplashAgent(MissionFile.read(_mission(port)), pymoos=pymoos)
        result = {}
        thread = threading.Thread(target=lambda: result.update(rc=app.run()), daemon=True)
        thread.start()
        try:
            watcher.wait("RLA_SPEED", lambda v: v > 0, timeout=60.0)
        finally:
            feeder.stop()
            watcher.comms.close(True)
    # the DB is gone: the app notices, gives up and exits non-zero instead of waiting on stale mail
    thread.join(30.0)
    if thread.is_alive():
        app.stop()
        thread.join(5.0)
        pytest.fail("the app kept running without its MOOSDB")
    assert result == {"rc": 1} and app.failure == "lost the MOOSDB connection"
