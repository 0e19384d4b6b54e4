"""pShare over TCP between two of our MOOSDBs: renamed, with the original time, source and community,
and a route opened late still gets the current value."""
import threading
import time

from moos_missions.apps.share import Share
from moos_missions.moos import pymoos
from moos_missions.moos.db import MOOSDB
from moos_missions.moos.mission import MissionFile


def _client(port: int, name: str, wanted=()):
    got = []
    comms = pymoos.comms()

    def on_connect() -> bool:
        for var in wanted:
            comms.register(var, 0)
        return True

    def on_mail() -> bool:
        got.extend(comms.fetch())
        return True

    comms.set_on_connect_callback(on_connect)
    comms.set_on_mail_callback(on_mail)
    comms.run("127.0.0.1", port, name)
    assert comms.wait_until_connected(3000)
    return comms, got


def _wait(pred, timeout=5.0):
    deadline = time.monotonic() + timeout
    while not pred() and time.monotonic() < deadline:
        time.sleep(0.02)
    return pred()


def test_share_forwards_renamed_keeping_time_source_and_community():
    shore, boat = MOOSDB(port=0, community="shoreside"), MOOSDB(port=0, community="blue_one")
    with shore.running_in_thread() as shore_port, boat.running_in_thread() as boat_port:
        mission = MissionFile.read("ServerHost = 127.0.0.1\nServerPort = %d\nCommunity = shoreside\n"
                                   "ProcessConfig = pShare\n{\n  AppTick = 20\n  output = src_name=HAS_FLAG_BLUE_ONE,"
                                   "dest_name=HAS_FLAG,route=127.0.0.1:%d\n}\n" % (shore_port, boat_port))
        app = Share(mission)
        thread = threading.Thread(target=app.run, daemon=True)
        thread.start()
        poster, _ = _client(shore_port, "uFldFlagManager")
        listener, got = _client(boat_port, "pSplashAgent", ["HAS_FLAG", "FLAG_SUMMARY"])
        try:
            assert _wait(lambda: app.connected and "HAS_FLAG_BLUE_ONE" in getattr(app, "routes", {}))
            assert _wait(lambda: poster.notify("HAS_FLAG_BLUE_ONE", "true", 1234.5) and
                         _wait(lambda: any(m.key() == "HAS_FLAG" for m in got), 0.5))
            msg = next(m for m in got if m.key() == "HAS_FLAG")
            assert (msg.string(), msg.time(), msg.source(), msg.community()) == \
                ("true", 1234.5, "uFldFlagManager", "shoreside")
            # FLAG_SUMMARY posted once, before its route exists: the new route still gets it
            poster.notify("FLAG_SUMMARY", "x=140,y=40,label=red", 99.0)
            poster.notify("PSHARE_CMD", "cmd=output,src_name=FLAG_SUMMARY,dest_name=FLAG_SUMMARY,"
                                        "route=127.0.0.1:%d" % boat_port)
            assert _wait(lambda: any(m.key() == "FLAG_SUMMARY" for m in got))
            first = next(m for m in got if m.key() == "FLAG_SUMMARY")
            assert (first.string(), first.time()) == ("x=140,y=40,label=red", 99.0)
        finally:
            app.stop()
            thread.join(5)
            poster.close(True)
            listener.close(True)
