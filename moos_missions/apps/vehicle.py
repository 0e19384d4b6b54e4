"""The vehicle community of the simulated game: a Heron, its node reporter, a helm stand-in, the
range event that asks for tags and the node-report parser.

``uSimHeron`` is uSimMarineV22 + pMarinePIDV22 in one app: DESIRED_SPEED / DESIRED_HEADING in, NAV_*
out at its own tick (every second update, as uSimMarineV22), moving on the simulator's ``heron``
dynamics (splash.ctf.dynamics.HeronVehicles, not a copy),
stopping on tardy helm input (2 s; at time warp W at least W x 0.5 s, as
nostarve, so a loaded machine's stall is not taken for a dead helm) and on manual override as pMarinePID does. ``pHelmSplash``
stands in for pHelmIvP with the charles-2025 behaviour set reduced to what decides a game: parked
until MOOS_MANUAL_OVERRIDE=false, all-stop while DEPLOY is false, BHV_RLAgent under ``nostarve``
(RLA_SPEED / RLA_HEADING older than ``nostarve`` s: all-stop), OpRegionRecover near the boundary,
``waypt_untag`` home to its own flag while TAGGED, and the grab endflag (FLAG_GRAB_REQUEST within
the flag range of the enemy flag) of the MOOS attack behaviours.
"""
import math
from typing import Any, Dict, Iterator, List, Optional, Tuple


from moos_missions.missions.field import team_of
from moos_missions.missions.gamevars import (GameVarError, format_node_report, format_vname,
                                              parse_bool, parse_node_report,
                                              parse_point, parse_pts)
from moos_missions.moos.app import MOOSApp, Setting, Var, mail_value
from moos_missions.moos.moostime import stale_limit
from splash.ctf.dynamics import HeronVehicles

from .game_rules import inside

MIN_STEP, MAX_STEP = 0.01, 0.5  # MOOS s of one update: skip a too-early tick, cap a stall
TARDY_HELM = 2.0  # s: pMarinePID's tardy_helm_threshold
STALE_FLOOR = 0.5  # real s: at warp W no staleness limit is below W x this (as pSplashAgent's stale_floor)


def node_reports(app: MOOSApp, mail: List[Any]) -> Iterator[Tuple[Any, Any]]:
    """(message, parsed NodeReport) for each node report in ``mail``; a malformed one is a run
    warning of ``app`` and is skipped, never the rest of the mail."""
    for msg in mail:
        try:
            yield msg, parse_node_report(msg.string(), msg.key())
        except GameVarError as exc:
            app.report_run_warning(str(exc))


class SimHeron(MOOSApp):
    """uSimMarineV22 + pMarinePIDV22 on the simulator's heron dynamics (``HeronVehicles``)."""

    app_name = "uSimHeron"
    summary = "Simulated Heron: DESIRED_SPEED/HEADING through pMarinePIDV22 and uSimMarineV22 to NAV_*."
    default_app_tick = 10.0
    settings = (
        Setting("start_pos", "x=20,y=40,heading=90", "starting pose (MOOS x, y, compass heading)"),
        Setting("max_speed", "2.0", "top speed in m/s (the heron profile's)"),
        Setting("profile", "heron", "heron (uSimMarineV22 + pMarinePIDV22) or heron-legacy"),
        Setting("prefix", "NAV", "prefix of the navigation outputs"),
        Setting("stale_floor", "0.5", "real s: at time warp W the 2 s tardy-helm limit is at least W x this"),
    )
    subscribes = (
        Var("DESIRED_SPEED", "m/s from the helm"), Var("DESIRED_HEADING", "compass deg from the helm"),
        Var("MOOS_MANUAL_OVERRIDE", "true: zero thrust (pMarinePID in override)"),
    )
    publishes = (
        Var("NAV_X", "m east"), Var("NAV_Y", "m north"), Var("NAV_SPEED", "m/s (0.01 steps)"),
        Var("NAV_HEADING", "compass deg in [0, 360)"), Var("DESIRED_THRUST", "% as pMarinePID's"),
    )

    def on_startup(self) -> bool:
        cfg = self.config
        try:
            pose = {k.strip().lower(): float(v) for k, _, v in
                    (p.partition("=") for p in (cfg.get("start_pos") or "x=0,y=0,heading=0").split(","))}
            self.boat = HeronVehicles(1, pose.get("x", 0.0), pose.get("y", 0.0), pose.get("heading", 0.0),
                                      profile=cfg.get("profile", "heron") or "heron",
                                      max_speed=cfg.get_float("max_speed", 2.0))
        except ValueError as exc:
            self.report_config_warning("start_pos = %s, profile = %s: %s"
                                       % (cfg.get("start_pos"), cfg.get("profile"), exc))
            return False
        self.prefix = cfg.get("prefix", "NAV") or "NAV"
        self.tardy_helm = stale_limit(TARDY_HELM, cfg.get_float("stale_floor", STALE_FLOOR), self.time_warp)
        self.desired = {"DESIRED_SPEED": (0.0, -1e300), "DESIRED_HEADING": (float(self.boat.heading[0]), -1e300)}
        self.override = True
        self.last_time = self.moos_time()
        self._post_nav()
        return True

    def on_new_mail(self, mail: List[Any]) -> bool:
        for msg in mail:
            key = msg.key()
            if key in self.desired and msg.is_double():
                self.desired[key] = (msg.double(), msg.time())
            elif key == "MOOS_MANUAL_OVERRIDE":
                try:
                    self.override = parse_bool(mail_value(msg), key)
                except GameVarError as exc:
                    self.report_run_warning(str(exc))
        return True

    def iterate(self) -> bool:
        now = self.moos_time()
        dt = min(now - self.last_time, MAX_STEP)  # a stalled process is not a teleport
        if dt < MIN_STEP:
            return True
        self.last_time = now
        speed_cmd, speed_t = self.desired["DESIRED_SPEED"]
        heading_cmd, heading_t = self.desired["DESIRED_HEADING"]
        tardy = now - min(speed_t, heading_t) > self.tardy_helm
        self.boat.advance(0.0 if self.override or tardy else speed_cmd, heading_cmd, dt)
        if self.boat.nav_posted:
            self._post_nav()
        self.notify("DESIRED_THRUST", float(self.boat.thrust[0]))
        return True

    def _post_nav(self) -> None:
        for key, value in self.boat.nav().items():
            self.notify(self.prefix + key[3:], float(value[0]))

    def build_report(self) -> str:
        nav = {k: float(v[0]) for k, v in self.boat.nav().items()}
        return "x=%.2f y=%.2f heading=%.1f speed=%.2f override=%s" % (
            nav["NAV_X"], nav["NAV_Y"], nav["NAV_HEADING"], nav["NAV_SPEED"], self.override)


class NodeReporter(MOOSApp):
    """pNodeReporter: NAV_* and the helm mode -> NODE_REPORT_LOCAL."""

    app_name = "pNodeReporter"
    summary = "Post NODE_REPORT_LOCAL (NAME, X, Y, SPD, HDG, GROUP, MODE, TIME ...) from NAV_*."
    default_app_tick = 4.0
    settings = (Setting("group", "blue", "team of the vehicle (GROUP=)"),
                Setting("vessel_type", "kayak", "TYPE="))
    subscribes = (Var("NAV_X", ""), Var("NAV_Y", ""), Var("NAV_SPEED", ""), Var("NAV_HEADING", ""),
                  Var("IVPHELM_STATE", "PARK or DRIVE"), Var("MODE", "the helm mode string"),
                  Var("IVPHELM_ALLSTOP", "the helm all-stop reason"))
    publishes = (Var("NODE_REPORT_LOCAL", "the node report"),)

    def on_startup(self) -> bool:
        self.nav: Dict[str, float] = {}
        self.state = {"IVPHELM_STATE": "PARK", "MODE": "", "IVPHELM_ALLSTOP": "unknown"}
        self.group = (self.config.get("group") or team_of(self.community)).lower()
        self.type = self.config.get("vessel_type", "kayak") or "kayak"
        self.index = 0
        return True

    def on_new_mail(self, mail: List[Any]) -> bool:
        for msg in mail:
            if msg.key().startswith("NAV_") and msg.is_double():
                self.nav[msg.key()] = msg.double()
            elif msg.key() in self.state and msg.is_string():
                self.state[msg.key()] = msg.string()
        return True

    def iterate(self) -> bool:
        if not all(k in self.nav for k in ("NAV_X", "NAV_Y", "NAV_SPEED", "NAV_HEADING")):
            return True
        mode = "PARK" if self.state["IVPHELM_STATE"] == "PARK" else "MODE@" + self.state["MODE"]
        heading = self.nav["NAV_HEADING"]
        self.index += 1
        self.notify("NODE_REPORT_LOCAL", format_node_report(
            self.community, self.nav["NAV_X"], self.nav["NAV_Y"], self.nav["NAV_SPEED"], heading,
            group=self.group, mode=mode, time=self.moos_time(), DEP="0", TYPE=self.type,
            COLOR=self.group, ALLSTOP=self.state["IVPHELM_ALLSTOP"], INDEX=str(self.index),
            YAW="%.7g" % math.radians(90.0 - heading), LENGTH="4"))
        return True


class HelmSplash(MOOSApp):
    """pHelmIvP stand-in: see the module docstring for the behaviours it keeps."""

    app_name = "pHelmSplash"
    summary = "Helm stand-in: RLA_* under nostarve, DEPLOY/override, recover, untag run, grab endflag."
    default_app_tick = 4.0
    settings = (
        Setting("nostarve", "2.0", "s after which RLA_SPEED/RLA_HEADING are stale: all-stop"),
        Setting("stale_floor", "0.5", "real s: at time warp W nostarve is at least W x this (wall-clock jitter)"),
        Setting("max_speed", "2.0", "speed cap of the helm domain (m/s)"),
        Setting("own_flag", "x=20,y=40", "own flag home (waypt_untag's target)"),
        Setting("enemy_flag", "x=140,y=40", "enemy flag home (the grab endflag's)"),
        Setting("flag_range", "10", "m within which the grab endflag fires"),
        Setting("op_region", "pts={0,0:160,0:160,80:0,80}", "field polygon for OpRegionRecover"),
        Setting("recover_buffer", "3", "m inside the op region where recovery starts"),
        Setting("grab_requests", "true", "post FLAG_GRAB_REQUEST near the enemy flag"),
    )
    subscribes = (
        Var("RLA_SPEED", "policy speed m/s"), Var("RLA_HEADING", "policy compass heading"),
        Var("ACTION", "CONTROL selects BHV_RLAgent"), Var("DEPLOY", "true: behaviours run"),
        Var("MOOS_MANUAL_OVERRIDE", "false: the helm drives"), Var("TAGGED", "true: go home"),
        Var("HAS_FLAG", "true while holding a flag"), Var("NAV_X", ""), Var("NAV_Y", ""),
        Var("NAV_HEADING", ""),
    )
    publishes = (
        Var("DESIRED_SPEED", "m/s"), Var("DESIRED_HEADING", "compass deg"),
        Var("IVPHELM_STATE", "PARK or DRIVE"), Var("IVPHELM_ALLSTOP", "clear or the reason"),
        Var("MODE", "ACTIVE:CONTROLLED:UNTAGGED ..."), Var("FLAG_GRAB_REQUEST", "vname=<community>"),
    )

    def on_startup(self) -> bool:
        cfg = self.config
        try:
            self.own_flag = parse_point(cfg.get("own_flag") or "0,0", "own_flag")
            self.enemy_flag = parse_point(cfg.get("enemy_flag") or "0,0", "enemy_flag")
            self.region = parse_pts(cfg.get("op_region") or "pts={0,0:160,0:160,80:0,80}", "op_region")
        except GameVarError as exc:
            self.report_config_warning(str(exc))
            return False
        self.nostarve = stale_limit(cfg.get_float("nostarve", 2.0), cfg.get_float("stale_floor", STALE_FLOOR),
                                    self.time_warp)
        self.max_speed = cfg.get_float("max_speed", 2.0)
        self.flag_range = cfg.get_float("flag_range", 10.0)
        self.buffer = cfg.get_float("recover_buffer", 3.0)
        self.grab_requests = cfg.get_bool("grab_requests", True)
        self.inner = _shrink(self.region, self.buffer)
        self.vars: Dict[str, Any] = {"ACTION": "", "DEPLOY": False, "MOOS_MANUAL_OVERRIDE": True,
                                     "TAGGED": False, "HAS_FLAG": False}
        self.stamps: Dict[str, float] = {}
        self.nav: Dict[str, float] = {}
        self.parked_posted = False
        self.last_grab = -1e300
        return True

    def on_new_mail(self, mail: List[Any]) -> bool:
        for msg in mail:
            key = msg.key()
            try:
                if key in ("RLA_SPEED", "RLA_HEADING", "NAV_X", "NAV_Y", "NAV_HEADING"):
                    value = float(mail_value(msg))
                    (self.nav if key.startswith("NAV") else self.vars)[key] = value
                    self.stamps[key] = msg.time()
                elif key == "ACTION":
                    self.vars[key] = msg.string().strip().upper()
                elif key in self.vars:
                    self.vars[key] = parse_bool(mail_value(msg), key)
            except (ValueError, GameVarError) as exc:
                self.report_run_warning("%s: %s" % (key, exc))
        return True

    def iterate(self) -> bool:
        if self.vars["MOOS_MANUAL_OVERRIDE"]:
            if not self.parked_posted:  # zero the outputs once, then make no decisions
                self.notify("IVPHELM_STATE", "PARK")
                self.notify("IVPHELM_ALLSTOP", "ManualOverride")
                self._drive(0.0, self.nav.get("NAV_HEADING", 0.0))
                self.parked_posted = True
            return True
        self.parked_posted = False
        self.notify("IVPHELM_STATE", "DRIVE")
        if len(self.nav) < 3:
            return True
        x, y, heading = self.nav["NAV_X"], self.nav["NAV_Y"], self.nav["NAV_HEADING"]
        tag_word = "TAGGED" if self.vars["TAGGED"] else "UNTAGGED"
        if not self.vars["DEPLOY"]:
            return self._stop("INACTIVE", "NothingToDo", heading)
        if not inside(self.inner, x, y):  # BHV_OpRegionRecover, priority over everything
            cx = sum(p[0] for p in self.region) / len(self.region)
            cy = sum(p[1] for p in self.region) / len(self.region)
            self.notify("MODE", "ACTIVE:RECOVERING:" + tag_word)
            return self._go(_bearing(x, y, cx, cy), self.max_speed)
        if self.vars["TAGGED"]:  # waypt_untag
            self.notify("MODE", "ACTIVE:CONTROLLED:TAGGED")
            return self._go(_bearing(x, y, *self.own_flag), self.max_speed)
        if self.grab_requests and not self.vars["HAS_FLAG"] and self.moos_time() - self.last_grab > 1.0 \
                and math.hypot(x - self.enemy_flag[0], y - self.enemy_flag[1]) <= self.flag_range:
            self.last_grab = self.moos_time()
            self.notify("FLAG_GRAB_REQUEST", format_vname(self.community))
        if self.vars["ACTION"] != "CONTROL":
            return self._stop("ACTIVE:%s:%s" % (self.vars["ACTION"] or "NONE", tag_word), "NothingToDo", heading)
        now = self.moos_time()
        fresh = all(now - self.stamps.get(k, -1e300) <= self.nostarve for k in ("RLA_SPEED", "RLA_HEADING"))
        if not fresh:  # nostarve: the RL behaviour idles, nothing else drives
            return self._stop("ACTIVE:CONTROLLED:" + tag_word, "NothingToDo", heading)
        self.notify("MODE", "ACTIVE:CONTROLLED:" + tag_word)
        speed = min(max(float(self.vars["RLA_SPEED"]), 0.0), self.max_speed)
        return self._go(float(self.vars["RLA_HEADING"]) % 360.0, speed)

    def _stop(self, mode: str, reason: str, heading: float) -> bool:
        self.notify("MODE", mode)
        self.notify("IVPHELM_ALLSTOP", reason)
        self._drive(0.0, heading)
        return True

    def _go(self, heading: float, speed: float) -> bool:
        self.notify("IVPHELM_ALLSTOP", "clear")
        self._drive(speed, heading)
        return True

    def _drive(self, speed: float, heading: float) -> None:
        self.notify("DESIRED_SPEED", float(speed))
        self.notify("DESIRED_HEADING", float(heading) % 360.0)


def _bearing(x: float, y: float, tx: float, ty: float) -> float:
    return math.degrees(math.atan2(tx - x, ty - y)) % 360.0


def _shrink(poly: List, margin: float) -> List:
    """A convex polygon moved ``margin`` m towards its centroid along each vertex's diagonal."""
    cx = sum(p[0] for p in poly) / len(poly)
    cy = sum(p[1] for p in poly) / len(poly)
    out = []
    for x, y in poly:
        d = math.hypot(x - cx, y - cy)
        k = max(d - margin * math.sqrt(2.0), 0.0) / d if d else 0.0
        out.append((cx + (x - cx) * k, cy + (y - cy) * k))
    return out


class RangeEvent(MOOSApp):
    """pRangeEvent: TAG_REQUEST=vname=<self> every tick while a non-teammate is within max_range."""

    app_name = "pRangeEvent"
    summary = "Ask the shoreside for a tag (TAG_REQUEST) while an opponent is within range."
    default_app_tick = 4.0
    settings = (Setting("max_range", "10", "m"), Setting("ignore_group", "blue", "own team"))
    subscribes = (Var("NODE_REPORT_LOCAL", "own position"), Var("NODE_REPORT", "the others'"))
    publishes = (Var("TAG_REQUEST", "vname=<community>"),)

    def on_startup(self) -> bool:
        self.max_range = self.config.get_float("max_range", 10.0)
        self.group = (self.config.get("ignore_group") or team_of(self.community)).lower()
        self.me: Optional[Any] = None
        self.others: Dict[str, Any] = {}
        return True

    def on_new_mail(self, mail: List[Any]) -> bool:
        for msg, report in node_reports(self, mail):
            if msg.key() == "NODE_REPORT_LOCAL":
                self.me = report
            elif report.name != self.community.lower():
                self.others[report.name] = report
        return True

    def iterate(self) -> bool:
        if self.me is None:
            return True
        near = any(r.group != self.group and math.hypot(r.x - self.me.x, r.y - self.me.y) <= self.max_range
                   for r in self.others.values())
        if near:
            self.notify("TAG_REQUEST", format_vname(self.community))
        return True


class NodeReportParse(MOOSApp):
    """pNodeReportParse: each NODE_REPORT from another vehicle -> NODE_REPORT_<SOURCE NAME>."""

    app_name = "pNodeReportParse"
    summary = "Republish each incoming NODE_REPORT as NODE_REPORT_<NAME> (keyed by source)."
    default_app_tick = 10.0
    subscribes = (Var("NODE_REPORT", "other vehicles' reports, relayed by the shoreside"),)
    publishes = (Var("NODE_REPORT_<NAME>", "the same report, named by its subject"),)

    def on_new_mail(self, mail: List[Any]) -> bool:
        for msg, report in node_reports(self, mail):
            if report.name != self.community.lower():
                self.notify("NODE_REPORT_" + report.name.upper(), msg.string())
        return True
