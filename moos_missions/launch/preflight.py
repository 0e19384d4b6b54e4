"""Backseat preflight: the checks of field.md A.6.3 item 9 that the PABLO itself can make.

Each check reads one thing (a MOOS variable of the vehicle's own MOOSDB, the mission file, the disk,
a TCP connect) and says what it read, so a failed list tells the operator where to look. ICMP ping
needs privileges, so reachability is a TCP connect: the frontseat's NMEA server (29500) and the
shore's MOOSDB (9000).
"""
import math
import os
import shutil
import socket
import time
from typing import Any, Dict, List, NamedTuple, Optional

from moos_missions.moos.app import mail_value
from moos_missions.moos.mission import MissionFile

WATCHED = ("IM300_RAW_NMEA", "NAV_X", "M300_BATT_VOLTAGE", "RC_CTRL_ENABLED", "PROC_WATCH_SUMMARY",
           "NODE_BROKER_ACK", "IVPHELM_STATE", "LOGGER_DIRECTORY")
MIN_BATTERY = 13.0  # V: iM300Health's low-battery threshold (field.md A.1.3)
MIN_FREE_MB = 500.0
NMEA_STALE = 3.0  # s, iM300Health's nav staleness
ORIGIN_TOLERANCE_M = 5.0


class Check(NamedTuple):
    name: str
    ok: bool
    read: str  # what the check read, in a few words

    def as_dict(self) -> Dict[str, Any]:
        return {"check": self.name, "ok": self.ok, "read": self.read}


def tcp_reachable(host: str, port: int, timeout: float = 1.0) -> bool:
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return True
    except OSError:
        return False


def read_vars(host: str, port: int, names=WATCHED, wait: float = 2.0, pymoos: Any = None,
              warp: float = 1.0) -> Dict[str, Any]:
    """Latest value and age (MOOS s) of each variable in the vehicle's MOOSDB: {name: (value, age)}.

    ``warp`` is the mission's MOOSTimeWarp: the DB's stamps are warped (epoch x warp), so our clock
    must be too, or every age is off by (warp - 1) x the epoch. The client's name starts with
    ``uPreflight``, which the missions' uProcessWatch never watches, so its leaving is no AWOL.
    """
    if pymoos is None:
        from moos_missions.moos import load_pymoos
        pymoos = load_pymoos()
    current = getattr(pymoos, "get_moos_timewarp", lambda: 1.0)()
    if warp != current:
        pymoos.set_moos_timewarp(float(warp))
    comms = pymoos.comms()
    found: Dict[str, Any] = {}

    def on_connect() -> bool:
        for name in names:
            comms.register(name, 0)
        return True

    def on_mail() -> bool:
        for msg in comms.fetch():
            found[msg.key()] = (mail_value(msg), msg.time())
        return True

    comms.set_on_connect_callback(on_connect)
    comms.set_on_mail_callback(on_mail)
    comms.run(host, port, "uPreflight_%d" % os.getpid())
    try:
        if not comms.wait_until_connected(int(wait * 1000)):
            raise ConnectionError("no MOOSDB at %s:%d" % (host, port))
        time.sleep(wait)
        now = pymoos.time()
        return {k: (v, now - t) for k, (v, t) in found.items()}
    finally:
        comms.close(True)


def _origin_offset_m(lat: float, lon: float, lat0: float, lon0: float) -> float:
    dy = (lat - lat0) * 111_320.0
    dx = (lon - lon0) * 111_320.0 * math.cos(math.radians(lat0))
    return math.hypot(dx, dy)


def run_checks(mission: MissionFile, values: Optional[Dict[str, Any]], fseat_ip: Optional[str],
               shore_ip: Optional[str], field_origin: Optional[tuple] = None) -> List[Check]:
    """Every check; ``values`` is :func:`read_vars`' result (None: the MOOSDB was not reachable)."""
    checks: List[Check] = []
    v = values or {}

    def var(name: str) -> str:
        if name not in v:
            return "%s not posted" % name
        value, age = v[name]
        return "%s=%s (%.1f s old)" % (name, value, age)

    if fseat_ip:
        ok = tcp_reachable(fseat_ip, 29500)
        checks.append(Check("frontseat reachable", ok, "TCP %s:29500 %s" % (fseat_ip, "open" if ok else "refused/timeout")))
    if shore_ip:
        ok = tcp_reachable(shore_ip, 9000)
        checks.append(Check("shore reachable", ok, "TCP %s:9000 %s" % (shore_ip, "open" if ok else "refused/timeout")))
    checks.append(Check("vehicle MOOSDB", values is not None,
                        "%s:%s %s" % (mission.value("ServerHost") or "localhost", mission.value("ServerPort"),
                                      "answered" if values is not None else "no answer")))
    nmea = v.get("IM300_RAW_NMEA")
    checks.append(Check("iM300 connected, NMEA flowing", nmea is not None and nmea[1] <= NMEA_STALE,
                        var("IM300_RAW_NMEA")))
    batt = v.get("M300_BATT_VOLTAGE")
    ok = batt is not None and isinstance(batt[0], float) and batt[0] >= MIN_BATTERY
    checks.append(Check("battery above %.1f V" % MIN_BATTERY, ok, var("M300_BATT_VOLTAGE")))
    rc = v.get("RC_CTRL_ENABLED")
    checks.append(Check("RC control off", rc is not None and str(rc[0]).strip().lower() == "false",
                        var("RC_CTRL_ENABLED")))
    pw = v.get("PROC_WATCH_SUMMARY")
    checks.append(Check("uProcessWatch all ok", pw is not None and str(pw[0]).strip().lower().startswith("all present"),
                        var("PROC_WATCH_SUMMARY")))
    ack = v.get("NODE_BROKER_ACK")
    checks.append(Check("node broker acknowledged", ack is not None and "status=ok" in str(ack[0]),
                        var("NODE_BROKER_ACK")))
    helm = v.get("IVPHELM_STATE")
    checks.append(Check("helm running", helm is not None and str(helm[0]).strip().upper() in ("PARK", "DRIVE"),
                        var("IVPHELM_STATE")))
    try:
        lat0, lon0 = float(mission.value("LatOrigin")), float(mission.value("LongOrigin"))
        if field_origin is not None:
            off = _origin_offset_m(lat0, lon0, *field_origin)
            checks.append(Check("LatOrigin matches the field", off <= ORIGIN_TOLERANCE_M,
                                "%s: %.6f, %.6f, %.1f m from the field's %.6f, %.6f"
                                % (mission.source, lat0, lon0, off, field_origin[0], field_origin[1])))
    except (TypeError, ValueError):
        checks.append(Check("LatOrigin matches the field", False,
                            "%s: LatOrigin/LongOrigin missing or not numbers" % mission.source))
    logdir = v.get("LOGGER_DIRECTORY", (None, 0))[0]
    if logdir and os.path.isdir(str(logdir)):
        free = shutil.disk_usage(str(logdir)).free / 1e6
        checks.append(Check("log directory with free disk", free >= MIN_FREE_MB,
                            "LOGGER_DIRECTORY=%s, %.0f MB free" % (logdir, free)))
    else:
        checks.append(Check("log directory with free disk", False, var("LOGGER_DIRECTORY") +
                            ("" if not logdir else " (no such directory)")))
    warp = mission.value("MOOSTimeWarp") or "1"
    checks.append(Check("time warp 1", warp.strip() in ("1", "1.0"), "%s: MOOSTimeWarp = %s" % (mission.source, warp)))
    return checks
