"""The live game as the shoreside's MOOSDB tells it, in the field tools' one game model.

Positions come from the NODE_REPORTs the shore receives (``gamevars.parse_node_report``). The
game variables the events are made of (TAG_RESULT_*, TAGGED_*, HAS_FLAG_*, FLAG_SUMMARY, grab
requests and reports, FLAG_RESET, scores, goal posts) are kept as the alog lines the shoreside's
pLogger writes and turned into events by the same reader and ``EventBuilder`` as a pulled log, so
the live view, the replay and the report name every event alike. The policies' option, status,
heartbeat and reward reach the shore as ``SPLASH_OPTION_<ROLE>``, ``POLICY_STATUS_<ROLE>``,
``POLICY_HEARTBEAT_<ROLE>`` and ``SPLASH_REWARD_<ROLE>`` (the vehicles' uFldNodeBroker bridges).

Times on the page are MOOS seconds since the first mail the view received (``origin``).
"""
import collections
import io
import math
import threading
from dataclasses import dataclass, field
from typing import Callable, Deque, Dict, List, Optional, Tuple, Union

from moos_missions.missions import gamevars
from moos_missions.moos.alog import format_header, format_line
from moos_missions.moos.alog_columns import read_columns

from ..discover import FieldLog
from ..events import Event, EventBuilder, team_of
from ..geometry import Geometry
from ..rows import LogRows
from .scene import scene

# what the event builder reads from a shoreside log; state variables are kept only when they change
EVENT_VARS = ("FLAG_GRAB_REQUEST", "FLAG_GRAB_REPORT", "FLAG_RESET", "CTF_GOAL")
STATE_VARS = ("TAGGED_VEHICLES", "FLAG_SUMMARY", "BLUE_SCORES", "RED_SCORES")
EVENT_PREFIXES = ("TAG_RESULT_", "TAGGED_", "HAS_FLAG_")
# the policies' variables as the vehicles bridge them to the shore (suffix: the role, upper case)
OPTION, STATUS, HEARTBEAT, REWARD = "SPLASH_OPTION_", "POLICY_STATUS_", "POLICY_HEARTBEAT_", "SPLASH_REWARD_"
STALE_WALL_S = 3.0      # wall-clock s without a node report / heartbeat before a boat is flagged stale
TRAIL_POINTS = 2000     # per boat, the newest kept (the page draws the last ``trail`` seconds)
REWARD_POINTS = 20000   # per team

Value = Union[str, float]


@dataclass
class Boat:
    """A player as its node reports say, with its recent track."""

    role: str
    team: str
    report: Optional[gamevars.NodeReport] = None
    time: float = -math.inf               # MOOS time of the latest report
    trail: Deque[Tuple[float, float, float]] = field(default_factory=lambda: collections.deque(maxlen=TRAIL_POINTS))
    option: str = ""
    status: Dict[str, str] = field(default_factory=dict)
    status_time: float = -math.inf
    heartbeat_time: float = -math.inf


class LiveGame:
    """The shoreside's mail -> the page's state and updates (see the module docstring).

    ``handle`` takes one message (any thread); ``rebuild`` re-derives the events when game
    variables changed; ``publish(kind, payload)`` (set by the server) is told every update.
    """

    def __init__(self, geometry: Geometry, source: str, warnings: Optional[List[str]] = None) -> None:
        self.geometry = geometry
        self.source = source
        self.warnings = list(warnings or [])
        self.publish: Callable[[str, Dict[str, object]], None] = lambda kind, payload: None
        self.on_dirty: Callable[[], None] = lambda: None      # game variables changed: rebuild soon
        self.bad_mail = 0
        self.link = {"state": "connecting", "message": "connecting to the shoreside MOOSDB at %s" % source}
        self._lock = threading.RLock()
        self.mission_hash = ""
        self._new_game()

    def _new_game(self) -> None:
        """Forget the game so far (a new MISSION_HASH: the shore started the next game)."""
        self.origin: Optional[float] = None
        self.now = -math.inf                  # newest MOOS time seen (or told by ``tick``)
        self.boats: Dict[str, Boat] = {}
        self.records: List[Tuple[float, str, str, Value]] = []
        self._last_state: Dict[str, Value] = {}
        self.dirty = False
        self.events: List[Event] = []
        self.tagged: Dict[str, bool] = {}
        self.has_flag: Dict[str, bool] = {}
        self.rewards: Dict[str, Deque[Tuple[float, float]]] = {
            t: collections.deque(maxlen=REWARD_POINTS) for t in ("blue", "red")}
        self.deploy_time: Optional[float] = None
        self.pause_time: Optional[float] = None
        self.game_state = ""

    # ---- mail ------------------------------------------------------------------------------
    def rel(self, moos_time: float) -> float:
        """A MOOS time on the page's clock."""
        return round(moos_time - (self.origin or 0.0), 3)

    def handle(self, key: str, value: Value, when: float, source: str = "") -> None:
        """One message of the shoreside (``when``: its MOOS time). Malformed values are counted
        and skipped, never stop the view."""
        with self._lock:
            if self.origin is None:
                self.origin = when
            self.now = max(self.now, when)
            try:
                self._take(key, value, when, source)
            except ValueError as exc:
                self.bad_mail += 1
                if self.bad_mail <= 10:
                    self.warnings.append("%s: %s" % (key, exc))

    def _take(self, key: str, value: Value, when: float, source: str) -> None:
        if key == "NODE_REPORT":
            self._report(gamevars.parse_node_report(str(value), key), when)
        elif key in EVENT_VARS or key in STATE_VARS or key.startswith(EVENT_PREFIXES):
            if key in STATE_VARS or key.startswith(("TAGGED_", "HAS_FLAG_")):
                if self._last_state.get(key) == value:
                    return
                self._last_state[key] = value
            self.records.append((when, key, source or "?", value if isinstance(value, float)
                                 else str(value).replace("\n", " ")))
            self.dirty = True
            self.on_dirty()
        elif key.startswith(OPTION):
            boat = self._boat(key[len(OPTION):].lower())
            option = str(value).strip()
            if option != boat.option:   # the policy posts it every tick
                boat.option = option
                self.publish("option", {"role": boat.role, "option": option})
        elif key.startswith(STATUS):
            boat = self._boat(key[len(STATUS):].lower())
            boat.status, boat.status_time = gamevars.parse_pairs(str(value), key), when
        elif key.startswith(HEARTBEAT):
            self._boat(key[len(HEARTBEAT):].lower()).heartbeat_time = when
        elif key.startswith(REWARD):
            role = key[len(REWARD):].lower()
            team = team_of(role)
            if team:
                reward = gamevars.parse_number(value, key)
                self.rewards[team].append((self.rel(when), reward))
                self.publish("reward", {"team": team, "t": self.rel(when), "v": round(reward, 5)})
        elif key == "DEPLOY_ALL":
            if gamevars.parse_bool(value, key):
                if self.deploy_time is None or self.pause_time is not None:
                    self.deploy_time, self.pause_time = when, None
            elif self.deploy_time is not None and self.pause_time is None:
                self.pause_time = when
        elif key == "AQUATICUS_GAME_ALL":
            self.game_state = str(value).strip()
        elif key == "MISSION_HASH":
            mhash = gamevars.parse_mission_hash(str(value), key)[0]
            if self.mission_hash and mhash != self.mission_hash:   # the next game on the same shore
                self._new_game()
                self.origin = self.now = when
                self.warnings.append("a new game (MISSION_HASH %s after %s): the view started over"
                                     % (mhash, self.mission_hash))
                self.mission_hash = mhash
                self.publish("snapshot", self.snapshot())
            self.mission_hash = mhash

    def _boat(self, role: str) -> Boat:
        boat = self.boats.get(role)
        if boat is None:
            boat = self.boats[role] = Boat(role, team_of(role))
        return boat

    def _report(self, report: gamevars.NodeReport, when: float) -> None:
        boat = self._boat(report.name)
        if not boat.team:
            boat.team = report.group
        boat.report, boat.time = report, when
        boat.trail.append((self.rel(when), round(report.x, 2), round(report.y, 2)))
        self.publish("boat", self._boat_state(boat))

    def _boat_state(self, boat: Boat) -> Dict[str, object]:
        r = boat.report
        tagged = self.tagged.get(boat.role, bool(r is not None and r.tagged))
        out: Dict[str, object] = {"role": boat.role, "team": boat.team, "option": boat.option,
                                  "tagged": tagged, "has_flag": self.has_flag.get(boat.role, False)}
        if r is not None:
            out.update(t=self.rel(boat.time), x=round(r.x, 2), y=round(r.y, 2), h=round(r.heading, 1),
                       speed=round(r.speed, 2), mode=r.mode)
        return out

    # ---- events ----------------------------------------------------------------------------
    def rebuild(self) -> bool:
        """Re-derive the events from the game variables when they changed; True if anything did."""
        with self._lock:
            if not self.dirty:
                return False
            self.dirty = False
            records = list(self.records)
            roles = sorted(r for r in self.boats if team_of(r))
        events, tagged, has_flag = events_of(records, roles, self.source)
        with self._lock:
            shift = (min(r[0] for r in records) if records else 0.0) - (self.origin or 0.0)
            for e in events:
                e.time = round(e.time + shift, 3)
            now_tagged = {r: bool(tagged.value_at(r, [math.inf])[0]) for r in roles}
            now_flag = {r: bool(has_flag.value_at(r, [math.inf])[0]) for r in roles}
            changed = ([e.as_json() for e in events] != [e.as_json() for e in self.events]
                       or now_tagged != self.tagged or now_flag != self.has_flag)
            self.events, self.tagged, self.has_flag = events, now_tagged, now_flag
            if changed:
                self.publish("events", self._events_state())
        return changed

    def score(self) -> Dict[str, int]:
        """Captures per team, from the capture events (as the replay's score steps)."""
        return {t: sum(1 for e in self.events if e.kind == "capture" and e.team == t) for t in ("blue", "red")}

    def _events_state(self) -> Dict[str, object]:
        return {"events": [e.as_json() for e in self.events], "score": self.score(),
                "tagged": dict(self.tagged), "has_flag": dict(self.has_flag)}

    # ---- the periodic picture ----------------------------------------------------------------
    def tick(self, now: Optional[float] = None) -> Dict[str, object]:
        """Clock and backseat health at MOOS time ``now`` (default: the newest mail's)."""
        with self._lock:
            if now is not None and self.origin is not None:
                self.now = max(self.now, now)
            payload = {"now": self.rel(self.now) if self.origin is not None else 0.0, "origin": self.origin,
                       "clock": self._clock(),
                       "health": {r: self._health(b) for r, b in sorted(self.boats.items())},
                       "link": dict(self.link), "bad_mail": self.bad_mail}
        return payload

    def _clock(self) -> Dict[str, object]:
        played = 0.0
        if self.deploy_time is not None:
            played = (self.pause_time if self.pause_time is not None else self.now) - self.deploy_time
        return {"deployed": self.deploy_time is not None and self.pause_time is None, "played": round(max(0.0, played), 1),
                "deploy_t": self.rel(self.deploy_time) if self.deploy_time is not None else None,
                "game": self.game_state, "mission_hash": self.mission_hash}

    def _health(self, boat: Boat) -> Dict[str, object]:
        limit = STALE_WALL_S * max(1.0, self.geometry.warp)

        def age(t: float) -> Optional[float]:
            return round(self.now - t, 2) if math.isfinite(t) else None
        report_age, beat_age = age(boat.time), age(boat.heartbeat_time)
        ages = {k[4:]: v for k, v in boat.status.items() if k.startswith("age_")}
        warnings = []
        if report_age is None or report_age > limit:
            warnings.append("no NODE_REPORT" if report_age is None else "NODE_REPORT %.1f s old" % report_age)
        if boat.status:
            state = boat.status.get("state", "?")
            if state != "acting":
                warnings.append("policy " + state)
            if beat_age is None or beat_age > limit:
                warnings.append("no heartbeat" if beat_age is None else "heartbeat %.1f s old" % beat_age)
            never = [k for k, v in ages.items() if v == "never"]
            if never:
                warnings.append("never got " + ", ".join(never))
        return {"state": boat.status.get("state", ""), "option": boat.option, "report_age": report_age,
                "heartbeat_age": beat_age, "status_age": age(boat.status_time), "ages": ages,
                "infer_ms": boat.status.get("infer_ms", ""), "policy": boat.status.get("policy", ""),
                "stale": warnings}

    def set_link(self, state: str, message: str) -> None:
        with self._lock:
            self.link = {"state": state, "message": message}
        self.publish("link", dict(self.link))

    def snapshot(self) -> Dict[str, object]:
        """Everything the page needs on (re)connecting."""
        with self._lock:
            out = scene(self.geometry, {r: "" for r in self.boats if team_of(r)})
            out.update({"mode": "live", "source": self.source, "warnings": list(self.warnings),
                        "boats": {r: self._boat_state(b) for r, b in self.boats.items() if b.report is not None},
                        "trails": {r: list(b.trail) for r, b in self.boats.items()},
                        "rewards": {t: list(v) for t, v in self.rewards.items()}})
            out.update(self._events_state())
        out.update(self.tick())
        return out


def events_of(records: List[Tuple[float, str, str, Value]], roles: List[str], source: str = "live"):  # noqa: ANN201
    """(events, tagged, has_flag) of shoreside mail records (MOOS time, var, source, value): the
    records become the alog lines pLogger would write and go through the log reader and the
    event builder; event times are seconds since the first record."""
    origin = min(r[0] for r in records) if records else 0.0
    text = format_header(source, origin) + "".join(
        format_line(t - origin, var, src, value) for t, var, src, value in sorted(records, key=lambda r: r[0]))
    data = text.encode("utf-8")
    cols = read_columns(io.BytesIO(data), problems=[], chunk_bytes=len(data) + 1)
    log = FieldLog(alog="live %s" % source, community="shoreside", boat="", logstart=origin, columns=cols)
    return EventBuilder(LogRows(log, origin), {}, roles).build()
