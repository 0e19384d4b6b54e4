"""Inside a private network namespace: a real shoreside (MOOSDB, pShare, uFldShoreBroker, pHostInfo,
pLogger) and a real blue_one (MOOSDB, pShare, uFldNodeBroker, pHostInfo) under pAntler at warp 4;
`splash mission deploy|stop` pressed on the shore; what blue_one's DB then holds, as one JSON line.

Run by tests/missions/test_control_real.py as ``unshare -n ... python -m tests.missions.real_shore_driver DIR``.
"""
import json
import pathlib
import subprocess
import sys
import time

from moos_missions.launch import netns
from moos_missions.launch.antler import Antler
from moos_missions.launch.control import send, shore_posts
from moos_missions.launch.realmoos import locate
from moos_missions.moos import codec
from moos_missions.moos.client import AsyncClient
from moos_missions.moos.codec import MOOSMsg

WARP = 4
def community(name: str, port: int, share_port: int, broker: str, broker_config: str, extra: str = "") -> str:
    """A minimal real mission: MOOSDB, pShare, pHostInfo and one broker (plus ``extra`` blocks)."""
    logger = "  Run = pLogger @ NewConsole = false\n" if extra else ""
    return f"""ServerHost = localhost
ServerPort = {port}
Community = {name}
MOOSTimeWarp = {WARP}

ProcessConfig = ANTLER
{{
  MSBetweenLaunches = 100
  Run = MOOSDB @ NewConsole = false
  Run = pShare @ NewConsole = false
  Run = pHostInfo @ NewConsole = false
  Run = {broker} @ NewConsole = false
{logger}}}
ProcessConfig = pShare
{{
  input = route = localhost:{share_port}
}}
ProcessConfig = pHostInfo
{{
  default_hostip_force = localhost
}}
ProcessConfig = {broker}
{{
  AppTick = 2
  {broker_config}
}}
{extra}"""


def shore_mission(logs: str) -> str:
    """The shoreside: the shore broker bridging the viewer's posts, and its pLogger."""
    return community("shoreside", 9000, 9300, "uFldShoreBroker",
                     "qbridge = DEPLOY, RETURN, STATION_KEEP, MOOS_MANUAL_OVERRIDE", f"""ProcessConfig = pLogger
{{
  File = LOG_SHORESIDE
  Path = {logs}
  AsyncLog = true
  FileTimeStamp = false
  WildCardLogging = true
  LogAuxSrc = true
}}
""")


def vehicle_mission() -> str:
    """blue_one: the node broker that finds the shore."""
    return community("blue_one", 9015, 9315, "uFldNodeBroker", "try_shore_host = pshare_route=localhost:9300")


class Watcher:
    """Our client on one DB, keeping the last (value, source, aux, time) of each registered name."""

    def __init__(self, port: int, names) -> None:
        self.seen = {}
        self.client = AsyncClient()
        self.client.quiet = True
        self.names = list(names)
        self.client.on_connect = self._subscribe
        self.client.on_mail = self._mail
        self.client.run("127.0.0.1", port, "uXMS_watch_%d" % port)

    def _subscribe(self) -> bool:
        for name in self.names:
            self.client.post(MOOSMsg(codec.REGISTER, codec.DOUBLE, key=name, double=0.0))
        return True

    def _mail(self) -> bool:
        for msg in self.client.fetch():
            if msg.msg_type == codec.NOTIFY:
                value = msg.text if msg.data_type != codec.DOUBLE else msg.double
                self.seen[msg.key] = (value, msg.src, msg.src_aux, msg.time)
        return True

    def wait(self, pred, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if pred(self.seen):
                return True
            time.sleep(0.05)
        return pred(self.seen)


def main(out: pathlib.Path) -> dict:
    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    (out / "shore.moos").write_text(shore_mission(str(logs)))
    (out / "blue_one.moos").write_text(vehicle_mission())
    env = locate().environment()
    antlers = [Antler(str(out / name), env=env, log=str(out / (name + ".log"))).start()
               for name in ("shore.moos", "blue_one.moos")]
    result: dict = {}
    shore = boat = None
    try:
        time.sleep(1.0)
        shore = Watcher(9000, ["UFSB_NODE_COUNT"])
        boat = Watcher(9015, ["DEPLOY", "MOOS_MANUAL_OVERRIDE", "RETURN", "DB_TIME"])
        result["brokered"] = shore.wait(lambda s: s.get("UFSB_NODE_COUNT", (0,))[0] >= 1, 40)
        sent = send("127.0.0.1", 9000, shore_posts("deploy", "blue_one"), operator="ann")
        result["deploy_sent"] = sent.as_dict()
        result["deployed"] = boat.wait(lambda s: s.get("DEPLOY", ("",))[0] == "true"
                                       and s.get("MOOS_MANUAL_OVERRIDE", ("",))[0] == "false", 15)
        result["boat_after_deploy"] = {k: list(v) for k, v in boat.seen.items()}
        cli = subprocess.run([sys.executable, "-m", "splash.cli", "mission", "stop", "--shore", "127.0.0.1",
                              "--all", "--operator", "bob", "--json"], capture_output=True, text=True, timeout=30)
        result["stop_cli"] = {"rc": cli.returncode, "out": json.loads(cli.stdout) if cli.stdout else None,
                              "err": cli.stderr[-500:]}
        result["stopped"] = boat.wait(lambda s: s.get("DEPLOY", ("",))[0] == "false"
                                      and s.get("MOOS_MANUAL_OVERRIDE", ("",))[0] == "true", 15)
        result["boat_after_stop"] = {k: list(v) for k, v in boat.seen.items()}
    finally:
        for watcher in (shore, boat):
            if watcher is not None:
                watcher.client.close()
        for antler in antlers:
            antler.stop()
    alogs = sorted(logs.glob("*/*.alog"))
    lines = []
    for alog in alogs:
        for line in alog.read_text(errors="replace").splitlines():
            parts = line.split(None, 3)
            if len(parts) >= 3 and parts[1] in ("DEPLOY_BLUE_ONE", "DEPLOY_ALL", "MOOS_MANUAL_OVERRIDE_ALL"):
                lines.append(line)
    result["shore_alog_lines"] = lines
    return result


if __name__ == "__main__":
    if netns.inside():
        netns.loopback_up()
    print(json.dumps(main(pathlib.Path(sys.argv[1]))))
