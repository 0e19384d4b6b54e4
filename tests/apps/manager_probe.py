"""The game managers' rules measured from outside: the same scripted node reports and requests into a
shoreside running either the real uFldTagManager / uFldFlagManager (C++, under pAntler, inside a
private network namespace) or our stand-ins (moos_missions/apps/game_managers.py), and what each
answered, as one JSON line.

``python -m tests.apps.manager_probe real|python DIR`` (tests/apps/test_managers_real.py runs both).
Measured: the grab, capture, tag and untag-at-home distances at the 10 m boundary (< or <=), the
tag manager's refusal of a second tag within tag_min_interval, and the reply latency of each
manager (its AppTick: the tag manager 4 Hz, the flag manager 2 Hz in our missions).
"""
import json
import pathlib
import statistics
import sys
import threading
import time
from typing import Dict, List, Tuple

from moos_missions.launch import netns
from moos_missions.launch.antler import Antler
from moos_missions.launch.realmoos import locate
from moos_missions.missions.gamevars import format_node_report
from moos_missions.moos import codec, moostime
from moos_missions.moos.client import AsyncClient
from moos_missions.moos.codec import MOOSMsg

MANAGERS = """
ProcessConfig = uFldTagManager
{
  AppTick = 4
  CommsTick = 4
  tag_range = 10
  tag_min_interval = 2
  tag_duration = 10000
  team_one = red
  team_two = blue
  zone_one = pts={80,0:80,80:160,80:160,0}
  zone_two = pts={0,0:0,80:80,80:80,0}
  robot_tag_post = TAGGED_$UP_TARGET=true
  robot_tag_post = FLAG_RESET=vname=$TARGET
}
ProcessConfig = uFldFlagManager
{
  AppTick = 2
  CommsTick = 2
  flag = x=140,y=40,color=red,label=red
  flag = x=20,y=40,color=blue,label=blue
  home_post = var=UNTAG_REQUEST, sval={vname=$VNAME}
  goal_post = var=CTF_GOAL, sval={vname=$VNAME,vteam=$VTEAM,flag=$FLAG,time=$TIME}
}
"""
HEAD = "ServerHost = localhost\nServerPort = {port}\nCommunity = shoreside\nMOOSTimeWarp = 1\n"
ANTLER = """
ProcessConfig = ANTLER
{
  MSBetweenLaunches = 100
  Run = MOOSDB @ NewConsole = false
  Run = uFldTagManager @ NewConsole = false
  Run = uFldFlagManager @ NewConsole = false
}
"""
WATCH = ("TAG_RESULT_BLUE_ONE", "FLAG_GRAB_REPORT", "HAS_FLAG_BLUE_ONE", "CTF_GOAL", "UNTAG_REQUEST",
         "TAGGED_RED_ONE", "TAGGED_VEHICLES")
EDGE = (10.5, 10.01, 10.0, 9.99)  # metres from the point that matters; 10.0 tells < from <=
SETTLE = 1.2  # s after a move: more than two ticks of the slower (2 Hz) manager


class Probe:
    """Our client posing as the vehicles (their community and app names) in the shoreside DB."""

    def __init__(self, port: int) -> None:
        self.client = AsyncClient()
        self.client.quiet = True
        self.lock = threading.Lock()
        self.mail: List[Tuple[float, str, str, float]] = []  # (arrival, var, value, MOOS time)
        self.client.on_connect = lambda: all(
            self.client.post(MOOSMsg(codec.REGISTER, codec.DOUBLE, key=v, double=0.0)) for v in WATCH)
        self.client.on_mail = self._mail
        self.client.run("127.0.0.1", port, "uProbe")
        if not self.client.wait_until_connected(20):
            raise RuntimeError("no shoreside MOOSDB on port %d" % port)
        time.sleep(0.5)

    def _mail(self) -> bool:
        now = time.monotonic()
        with self.lock:
            for m in self.client.fetch():
                if m.msg_type == codec.NOTIFY:
                    self.mail.append((now, m.key, m.text if m.data_type != codec.DOUBLE else "%g" % m.double, m.time))
        return True

    def post(self, var: str, value: str, vname: str, app: str) -> float:
        msg = MOOSMsg(codec.NOTIFY, codec.STRING, key=var, string=value, src=app, community=vname)
        assert self.client.post(msg, keep_source=True)
        return moostime.moos_time()

    def report(self, vname: str, x: float, y: float) -> None:
        team = vname.split("_")[0]
        self.post("NODE_REPORT", format_node_report(vname, x, y, 0.0, 90.0, group=team, mode="MODE@ACTIVE",
                                                    time=moostime.moos_time(), TYPE="kayak", COLOR=team,
                                                    LENGTH=4), vname, "pNodeReporter")

    def since(self, t0: float, var: str) -> List[Tuple[str, float]]:
        with self.lock:
            return [(value, t) for arrived, v, value, t in self.mail if v == var and arrived >= t0]

    def ask(self, var: str, value: str, vname: str, app: str, answer: str, timeout: float = 3.0):
        """Post a request; (reply value, MOOS s from request to reply) of the first ``answer`` after it."""
        t0 = time.monotonic()
        sent = self.post(var, value, vname, app)
        while time.monotonic() - t0 < timeout:
            got = self.since(t0, answer)
            if got:
                return got[0][0], got[0][1] - sent
            time.sleep(0.01)
        return None, None


def measure(port: int) -> Dict[str, object]:
    p = Probe(port)
    out: Dict[str, object] = {}
    p.report("red_one", 150, 70)
    p.report("blue_one", 60, 40)
    time.sleep(SETTLE)
    # grab: blue_one d m from the red flag (140, 40), inside the red zone
    grabs = {}
    for d in EDGE:
        p.report("blue_one", 140 - d, 40)
        time.sleep(SETTLE)
        reply, _ = p.ask("FLAG_GRAB_REQUEST", "vname=blue_one", "blue_one", "pHelmIvP", "FLAG_GRAB_REPORT")
        grabs[str(d)] = reply
        if reply and reply.startswith("grabbed"):
            break
    out["grab"] = grabs
    # capture: the carrier d m from its own flag (20, 40)
    captures = {}
    for d in EDGE:
        t0 = time.monotonic()
        p.report("blue_one", 20 + d, 40)
        time.sleep(SETTLE)
        scored = bool(p.since(t0, "CTF_GOAL")) or "false" in [v for v, _ in p.since(t0, "HAS_FLAG_BLUE_ONE")]
        captures[str(d)] = scored
        if scored:
            break
    out["capture"] = captures
    # tag: blue_one at (60, 40) in its zone asks; red_one d m east, also in the blue zone
    p.report("blue_one", 60, 40)
    tags, latency = {}, []
    for d in EDGE:
        p.report("red_one", 60 + d, 40)
        time.sleep(SETTLE)
        reply, delay = p.ask("TAG_REQUEST", "vname=blue_one", "blue_one", "pRangeEvent", "TAG_RESULT_BLUE_ONE")
        tags[str(d)] = reply.split(",")[-1] if reply else None
        if delay is not None:
            latency.append(delay)
        if reply and "tagged=red_one" in reply:
            break
    out["tag"] = tags
    reply, delay = p.ask("TAG_REQUEST", "vname=blue_one", "blue_one", "pRangeEvent", "TAG_RESULT_BLUE_ONE")
    out["tag_again_at_once"] = reply.split(",")[-1] if reply else None  # within tag_min_interval (2 s)
    # untag at home: the tagged red_one d m from its own flag (140, 40)
    homes = {}
    for d in EDGE:
        t0 = time.monotonic()
        p.report("red_one", 140 + d, 40)
        time.sleep(SETTLE)
        untag = [v for v, _ in p.since(t0, "UNTAG_REQUEST") if "red_one" in v]
        homes[str(d)] = bool(untag)
        if untag:
            break
    out["untag_home"] = homes
    time.sleep(SETTLE)
    out["untagged_after_home"] = [v for v, _ in p.since(0, "TAGGED_RED_ONE")][-1:] == ["false"]
    # reply latency: requests at odd moments against each manager's tick
    p.report("blue_one", 30, 40)
    p.report("red_one", 150, 70)
    time.sleep(SETTLE)
    grab_latency = []
    for k in range(8):
        time.sleep(0.137 * (k % 3))
        reply, delay = p.ask("TAG_REQUEST", "vname=blue_one", "blue_one", "pRangeEvent", "TAG_RESULT_BLUE_ONE")
        if delay is not None:
            latency.append(delay)
        reply, delay = p.ask("FLAG_GRAB_REQUEST", "vname=blue_one", "blue_one", "pHelmIvP", "FLAG_GRAB_REPORT")
        if delay is not None:
            grab_latency.append(delay)
    out["tag_reply_s"] = {"mean": round(statistics.mean(latency), 3), "max": round(max(latency), 3),
                          "n": len(latency)} if latency else None
    out["grab_reply_s"] = {"mean": round(statistics.mean(grab_latency), 3), "max": round(max(grab_latency), 3),
                           "n": len(grab_latency)} if grab_latency else None
    lists = [t for v, t in p.since(0, "TAGGED_VEHICLES")]
    gaps = [b - a for a, b in zip(lists, lists[1:]) if b > a]
    out["tagged_vehicles_period_s"] = round(statistics.median(gaps), 3) if gaps else None
    p.client.close()
    return out


def run_real(folder: pathlib.Path) -> Dict[str, object]:
    mission = folder / "probe_real.moos"
    mission.write_text(HEAD.format(port=9000) + ANTLER + MANAGERS)
    antler = Antler(str(mission), env=locate().environment(), log=str(folder / "antler.log")).start()
    try:
        time.sleep(1.5)
        return measure(9000)
    finally:
        antler.stop()


def run_python(folder: pathlib.Path) -> Dict[str, object]:
    from moos_missions.apps.game_managers import FlagManager, TagManager
    from moos_missions.moos.db import MOOSDB
    from moos_missions.moos.mission import MissionFile
    db = MOOSDB(port=0, community="shoreside")
    with db.running_in_thread() as port:
        text = HEAD.format(port=port) + MANAGERS
        (folder / "probe_python.moos").write_text(text)
        apps = [cls(MissionFile.read(text)) for cls in (TagManager, FlagManager)]
        threads = [threading.Thread(target=app.run, daemon=True) for app in apps]
        for thread in threads:
            thread.start()
        try:
            return measure(port)
        finally:
            for app in apps:
                app.stop()
            for thread in threads:
                thread.join(5)


if __name__ == "__main__":
    if netns.inside():
        netns.loopback_up()
    which, folder = sys.argv[1], pathlib.Path(sys.argv[2])
    folder.mkdir(parents=True, exist_ok=True)
    print(json.dumps({"stack": which, **(run_real(folder) if which == "real" else run_python(folder))}))
