"""`splash mission watch` on a simulated MOOS game (`splash mission game`), in headless chromium.

A monitor of our own (a client of the shoreside MOOSDB) records when each message reached it, so
the page can be held to the node reports it drew and to the events' posts.
"""
import json
import math
import os
import socket
import threading
import time
import urllib.error
import urllib.request

import numpy as np
import pytest

from moos_missions.missions.gamevars import parse_node_report
from tests.field.conftest import has_flag_reward
from tests.field.view.test_replay import wait_for

ROLES = ("blue_one", "blue_two", "red_one", "red_two")
EVENT_VARS = ("TAG_RESULT_", "TAGGED_", "HAS_FLAG_", "FLAG_SUMMARY", "FLAG_GRAB_", "FLAG_RESET", "BLUE_SCORES",
              "RED_SCORES", "CTF_GOAL")


class Monitor:
    """Every message of the shoreside DB with its wall-clock arrival (our pymoos drop-in)."""

    def __init__(self, port: int) -> None:
        from moos_missions.moos import pymoos
        self.mail = []
        self.lock = threading.Lock()
        self.comms = pymoos.comms()
        self.comms.set_on_connect_callback(lambda: self.comms.register("*", "*", 0))
        self.comms.set_on_mail_callback(self._mail)
        self.comms.run("127.0.0.1", port, "uTestMonitor")

    def _mail(self) -> bool:
        now = time.time()
        for msg in self.comms.fetch():
            value = msg.double() if msg.is_double() else msg.string()
            with self.lock:
                self.mail.append((msg.key(), value, msg.time(), now))
        return True

    def reports(self, name: str):
        with self.lock:
            return [(t, parse_node_report(v), w) for k, v, t, w in self.mail
                    if k == "NODE_REPORT" and f"NAME={name}," in v]

    def arrival(self, moos_time: float):
        """Wall arrival of the game variable posted at ``moos_time`` (None if none was)."""
        with self.lock:
            hits = [w for k, v, t, w in self.mail if abs(t - moos_time) < 2e-3 and k.startswith(EVENT_VARS)]
        return min(hits) if hits else None

    def near(self, times):  # noqa: ANN001, ANN201
        """The game variables posted within 0.5 s of each time (for a failure's message)."""
        with self.lock:
            return [[(k, round(t - x, 4)) for k, v, t, w in self.mail if abs(t - x) < 0.5 and k.startswith(EVENT_VARS)]
                    for x in times]

    def close(self) -> None:
        self.comms.close(True)


def _port_of(mission: str, timeout: float = 60.0) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if os.path.exists(mission):
            for line in open(mission):
                if line.strip().startswith("ServerPort"):
                    return int(line.split("=")[1])
        time.sleep(0.2)
    raise AssertionError("no %s after %g s" % (mission, timeout))


def _post(url: str, body: dict, header: bool = True):
    req = urllib.request.Request(url + "api/control", data=json.dumps(body).encode(), method="POST",
                                 headers=dict({"Content-Type": "application/json"}, **({"X-Splash-View": "1"} if header else {})))
    try:
        with urllib.request.urlopen(req, timeout=20) as resp:
            return resp.status, json.loads(resp.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read())


@pytest.mark.slow
def test_live_view_of_a_simulated_game(tmp_path, serve, browser):
    logdir = tmp_path / "game"
    reward = has_flag_reward(tmp_path / "reward.npz")
    game = serve(["mission", "game", "--blue", "option:attack", "--warp", "4", "--duration", "120", "--seed", "3",
                  "--logdir", str(logdir),
                  "--operator-deploy", "--reward", str(reward), "--json"])
    mission = str(logdir / "targ_shoreside.moos")
    port = _port_of(mission)
    monitor = Monitor(port)
    try:
        shore = "127.0.0.1:%d" % port
        watched = serve(["mission", "watch", "--shore", shore, "--mission", mission, "--port", "0"])
        control = serve(["mission", "watch", "--shore", shore, "--mission", mission, "--port", "0", "--control",
                         "--operator", "tester"])
        plain_url, url = watched.wait_url(), control.wait_url()

        # without --control: no button on the page, and a POST is refused
        browser.get(plain_url)
        wait_for(browser, "window.splashView && window.splashView.firstFrameAt")
        assert not browser.find_elements("css selector", "button.ctl") and not browser.find_elements("id", "controls")
        status, body = _post(plain_url, {"action": "deploy", "target": "all"})
        assert status == 403 and "without --control" in body["error"]

        browser.get(url)
        wait_for(browser, "window.splashView && window.splashView.firstFrameAt")
        try:
            wait_for(browser, "Object.keys(splashView.boats).length === 4", 180)
        except AssertionError:
            raise AssertionError("no 4 boats on the page; view: %s; game: %s; page: %s" % (
                "".join(control.err[-10:]), "".join(game.err[-10:]),
                browser.execute_script("return [splashView.link, Object.keys(splashView.boats)]")))
        assert _post(url, {"action": "deploy", "target": "all"}, header=False)[0] == 403   # no header: refused
        modes = browser.execute_script("return Object.values(splashView.boats).map(b => b.mode)")
        assert not any("ACTIVE" in m for m in modes), modes      # nobody deployed yet
        browser.find_element("id", "operator").send_keys("alice")
        pressed = time.time()
        browser.find_element("css selector", "#controls button.deploy").click()
        wait_for(browser, "splashView.lastControl && splashView.lastControl[0]", 20)
        wait_for(browser, "Object.values(splashView.boats).every(b => b.mode.indexOf('ACTIVE') >= 0)", 20)
        for role in ROLES:   # the vehicles' own node reports say ACTIVE since the press
            assert any("ACTIVE" in r.mode and w >= pressed for _, r, w in monitor.reports(role)), role
        with monitor.lock:
            signed = [(k, v) for k, v, t, w in monitor.mail if k == "DEPLOY_ALL"]
        assert signed[-1][1] == "true"

        # boats where their last node reports are: the DOM's boat is the report of its time, and no
        # report newer than it reached the shore more than a second before
        time.sleep(6)
        origin = browser.execute_script("return splashView.origin")
        for role in ROLES:
            dom = browser.execute_script("const g = document.getElementById('boat-%s');"
                                         "return ['data-t', 'data-x', 'data-y'].map(a => +g.getAttribute(a))" % role)
            read_at = time.time()
            reports = monitor.reports(role)
            drawn = [(t, r, w) for t, r, w in reports if abs(t - (dom[0] + origin)) < 2e-3]
            assert drawn, role
            t, r, w = drawn[0]
            assert math.hypot(dom[1] - r.x, dom[2] - r.y) < 1.0
            newer = [ww for tt, rr, ww in reports if tt > t + 1e-6]
            assert not newer or min(newer) > read_at - 1.0, (role, read_at - min(newer))
        # each policy's option: blue's options policy says attack (or auto_return carrying a flag home)
        for role in ("blue_one", "blue_two"):
            cell = browser.find_element("css selector", "#row-%s .option" % role).text
            assert cell in ("attack", "auto_return"), (role, cell)
        # each backseat's health is what its POLICY_STATUS says (acting, or stale on a loaded machine)
        health = browser.execute_script("return splashView.health")
        for role in ROLES:
            with monitor.lock:
                states = [dict(kv.split("=", 1) for kv in v.split(","))["state"] for k, v, t, w in monitor.mail
                          if k == "POLICY_STATUS_" + role.upper()]
            assert states and health[role]["state"] in states[-3:], (role, health[role], states[-3:])
            assert health[role]["report_age"] is not None and health[role]["heartbeat_age"] is not None
            assert any(k.startswith("NAV_") for k in health[role]["ages"])
        wait_for(browser, "splashView.live.rewards.blue.length > 3 && splashView.live.rewards.red.length > 3", 20)
        assert browser.find_elements("css selector", "#reward polyline.reward-blue")

        # a screenshot shows the boats where they are
        png = tmp_path / "live.png"
        browser.find_element("id", "map").screenshot(str(png))
        import matplotlib.image
        img = (matplotlib.image.imread(str(png))[..., :3] * 255).round().astype(int)
        share = lambda rgb: (np.abs(img - np.array(rgb)).max(-1) <= 12).mean()  # noqa: E731
        assert share((31, 119, 180)) > 1e-4 and share((214, 39, 40)) > 1e-4 and len(np.unique(img.reshape(-1, 3), axis=0)) > 50

        assert game.proc.wait(240) == 0, "".join(game.err[-20:])
        result = json.loads("".join(game.out))
        time.sleep(1.5)
        events = browser.execute_script("return {events: splashView.events, seen: splashView.seen, origin: splashView.origin}")
        assert events["events"], "no event in the game"
        lags = []
        for e in events["events"]:
            key = "%s|%s|%s" % (_js_number(e["time"]), e["kind"], e["role"])
            arrived = monitor.arrival(e["time"] + events["origin"])
            if arrived is not None and key in events["seen"]:
                lags.append(events["seen"][key] / 1000.0 - arrived)
        with monitor.lock:
            posted = [(k, round(t - events["origin"], 3)) for k, v, t, w in monitor.mail if k.startswith(EVENT_VARS)]
        near = [(e["kind"], e["time"], [p for p in posted if abs(p[1] - e["time"]) < 1.0]) for e in events["events"]]
        assert lags and max(lags) < 1.0, "lags %s; events and the posts near them: %s" % (lags, near)
        assert browser.execute_script("return splashView.score") == {t: result[t]["captures"] for t in ("blue", "red")}
        # the press is in the shoreside's log, signed by the operator typed on the page
        from moos_missions.moos.alog import iter_records
        shore_log = next(p for p in (logdir / os.path.basename(result["logdirs"]["shoreside"])).iterdir()
                         if p.name.endswith(".alog"))
        pressed_rows = [r for r in iter_records(str(shore_log)) if r.var in ("DEPLOY_ALL", "SPLASH_VIEW_PRESS")]
        assert any(r.var == "DEPLOY_ALL" and r.value.strip() == "true" and r.src == "uSplashCtl_alice"
                   and "operator=alice" in r.src_aux for r in pressed_rows), pressed_rows
        assert any(r.var == "SPLASH_VIEW_PRESS" and "action=deploy,target=all" in r.value for r in pressed_rows)
        # and the same game replayed from its logs: the same score, each backseat's states
        from field_tools.cli import load_game
        from field_tools.game import grid
        from field_tools.view.replay import bundle
        rebuilt = load_game([str(logdir)], quiet=True)
        replayed = bundle(rebuilt, grid(rebuilt, 2.0), 2.0)
        assert {t: len(replayed["captures"][t]) for t in ("blue", "red")} == {t: result[t]["captures"] for t in ("blue", "red")}
        for role in ROLES:
            states = {s for _, s in replayed["tracks"][role]["policy"]}
            assert states and states <= {"waiting", "acting", "stale", "stopped"}, (role, states)
        wait_for(browser, "splashView.link && splashView.link.state !== 'connected'", 15)   # the shore is gone: said
    finally:
        monitor.close()


def _js_number(value: float) -> str:
    """A number as JavaScript's String() writes it (what the page keys its events by)."""
    return str(int(value)) if float(value).is_integer() else repr(float(value))


@pytest.mark.slow
def test_unreachable_shore_is_said_and_retried(serve, browser):
    from moos_missions.moos.db import MOOSDB
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    view = serve(["mission", "watch", "--shore", "127.0.0.1:%d" % port, "--field", "popolopen", "--port", "0"])
    browser.get(view.wait_url())
    line = view.wait_err("cannot reach the shoreside MOOSDB")
    assert "127.0.0.1:%d" % port in line and "refused" in line.lower() and "retrying" in line
    wait_for(browser, "window.splashView.link && splashView.link.state === 'down'", 15)
    banner = browser.find_element("id", "banner")
    assert banner.is_displayed() and "cannot reach the shoreside MOOSDB" in banner.text
    with MOOSDB(port=port, community="shoreside", host="127.0.0.1").running_in_thread():
        view.wait_err("connected to the shoreside MOOSDB", 20)
        wait_for(browser, "splashView.link.state === 'connected'", 15)
        assert not browser.find_element("id", "banner").is_displayed()
