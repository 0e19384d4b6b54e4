"""Rebuild a logged game: events, and every role's state on a regular time grid (10 Hz default).

Positions come from each vehicle's own NAV_* (its log), else from the node reports any log holds
(the shoreside's NODE_REPORT, other vehicles' NODE_REPORT_<V>), timed by their TIME= field. Clock
offsets between boats show in the shoreside's uFldNodeComms relays: the shore re-posts a report at
its own time, a few hundredths of a second after the subject's TIME=, so a boat whose reports seem
to arrive before they were sent (or seconds late, every one) runs on another clock; its own rows
are moved onto the shore's clock, with a warning.
"""
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

import numpy as np
import pandas as pd

from moos_missions.missions import gamevars

from .discover import FieldGame
from .events import Event, EventBuilder, StateSeries, summarize, team_of
from .geometry import Geometry, geometry_from_missions
from .rows import LogRows

# |offset| above this many wall-clock seconds (x MOOSTimeWarp in MOOS time) is a clock difference,
# not relay latency (which, in MOOS seconds, grows with the warp)
CLOCK_OFFSET_S = 1.0
# commanded vs achieved: (column, vehicle variable, heading?)
VEHICLE_SERIES = (("rla_speed", "RLA_SPEED", False), ("rla_heading", "RLA_HEADING", True),
                  ("desired_speed", "DESIRED_SPEED", False), ("desired_heading", "DESIRED_HEADING", True),
                  ("nav_speed", "NAV_SPEED", False), ("nav_heading", "NAV_HEADING", True))
OPTION_VAR = "SPLASH_OPTION"


@dataclass
class Track:
    """One role's position samples (game clock), before gridding."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    source: str


@dataclass
class RebuiltGame:
    """Everything the tools derive from one game's logs."""

    game: FieldGame
    shore: Optional[LogRows]
    vehicles: Dict[str, LogRows]
    roles: Dict[str, str]                  # role -> boat ('' when unknown)
    geometry: Geometry
    tracks: Dict[str, Track]
    events: List[Event]
    tagged: StateSeries
    has_flag: StateSeries
    clock_offsets: Dict[str, float]
    start: float
    end: float
    warnings: List[str] = field(default_factory=list)

    @property
    def duration(self) -> float:
        return max(0.0, self.end - self.start)

    def summary(self) -> Dict[str, object]:
        """The events table's counts, Table I figures, roles and events (JSON-able)."""
        out = summarize(self.events, self.roles)
        out.update({"mission_hash": self.game.mission_hash, "duration": round(self.duration, 2),
                    "start": round(self.start, 3), "end": round(self.end, 3),
                    "clock_origin": "shoreside LOGSTART" if self.shore is not None else "earliest LOGSTART",
                    "t0": self.game.t0,
                    "logs": [log.alog for log in self.game.logs],
                    "clock_offsets": {r: round(v, 3) for r, v in self.clock_offsets.items()},
                    "warnings": list(self.warnings)})
        return out


def rebuild(game: FieldGame) -> RebuiltGame:
    """Events and tracks of a game (no gridding yet: see ``grid``)."""
    t0 = game.t0
    warnings = list(game.warnings)
    shore_log = game.shoreside
    shore = LogRows(shore_log, t0) if shore_log is not None else None
    vehicles = {log.community: LogRows(log, t0) for log in game.vehicles}
    missions = [log.moos for log in game.logs if log.moos is not None]
    geometry, geo_warnings = geometry_from_missions(missions)
    warnings += geo_warnings
    # the shoreside relays every report once per recipient: the players' names and clock offsets;
    # roles without a log of their own are tracked from the plain reports (any log's copies)
    logs = [shore] if shore is not None else list(vehicles.values())
    reports = _node_reports(logs, warnings, relays=True, every=8 if shore is not None else 1)
    roles = {r: game.roles.get(r, "") for r in sorted(set(vehicles) | {r for r in reports if team_of(r)})}
    missing = [r for r in roles if r not in vehicles]
    if missing and shore is not None:
        for role, items in _node_reports([shore], warnings, relays=False, only=missing).items():
            reports[role] = items + reports.get(role, [])
    for role in missing:
        warnings.append(f"game {game.mission_hash}: no log of {role}; its track comes from node reports")
    offsets = _clock_offsets(shore, reports, t0, geometry.warp, warnings)
    for role, offset in offsets.items():
        if role in vehicles:
            vehicles[role].time = vehicles[role].time - offset
    tracks = {}
    for role in roles:
        track = _own_track(vehicles.get(role)) or _report_track(reports.get(role), offsets.get(role, 0.0), t0)
        if track is None:
            warnings.append(f"game {game.mission_hash}: no position of {role} in any log")
        else:
            tracks[role] = track
    builder = EventBuilder(shore, vehicles, list(roles))
    events, tagged, has_flag = builder.build()
    warnings += builder.warnings
    start, end = _game_span(shore, vehicles, tracks)
    return RebuiltGame(game, shore, vehicles, roles, geometry, tracks, events, tagged, has_flag, offsets,
                       start, end, warnings)


def _node_reports(logs: List[LogRows], warnings: List[str], relays: bool, every: int = 1,
                  only: Optional[List[str]] = None) -> Dict[str, List[Tuple[float, gamevars.NodeReport, str]]]:
    """Per subject: (log time, report, source app) from the node reports in ``logs``: the relayed
    ones (NODE_REPORT_<V>: each report again per recipient, enough for names and clock offsets,
    thinned to ``every``-th) or the plain NODE_REPORTs; ``only`` keeps those subjects' reports."""
    out: Dict[str, List[Tuple[float, gamevars.NodeReport, str]]] = {}
    bad = 0
    for rows in logs:
        for var in rows.variables:
            relayed = var.startswith("NODE_REPORT_") and not var.startswith("NODE_REPORT_LOCAL")
            if relayed != relays or not var.startswith("NODE_REPORT") or var.startswith("NODE_REPORT_LOCAL"):
                continue
            all_rows = rows.rows(var)
            t, values, lines = rows.strings(var)
            sources = rows.sources(all_rows[~rows.cols.is_double[all_rows]])
            for time, text, line, src in list(zip(t.tolist(), values, lines.tolist(), sources))[::every]:
                if only is not None and not any(f"NAME={name}," in text for name in only):
                    continue
                try:
                    report = gamevars.parse_node_report(text)
                except ValueError as exc:
                    bad += 1
                    if bad <= 10:
                        warnings.append(f"{rows.file}:{line}: {var}: {exc}; report ignored")
                    continue
                out.setdefault(report.name, []).append((time, report, src))
    if bad > 10:
        warnings.append(f"{bad - 10} more unreadable node reports ignored")
    return out


def _clock_offsets(shore: Optional[LogRows], reports: Dict[str, List[Tuple[float, gamevars.NodeReport, str]]],
                   t0: float, warp: float, warnings: List[str]) -> Dict[str, float]:
    """Per role, how far its clock runs ahead of the shoreside's (only offsets above CLOCK_OFFSET_S
    wall-clock seconds)."""
    if shore is None:
        return {}
    out = {}
    for role, items in reports.items():
        lags = [t + t0 - r.time for t, r, src in items if src == "uFldNodeComms" and r.time is not None]
        if len(lags) < 5:
            continue
        # shore time of the relay minus the subject's TIME=: latency (>= 0) minus the clock offset
        ahead = -float(np.percentile(lags, 5))
        if abs(ahead) > CLOCK_OFFSET_S * warp:
            out[role] = ahead
            warnings.append(f"{role}'s clock runs {ahead:+.2f} s from the shoreside's (from {len(lags)} relayed "
                            f"node reports); its log is moved onto the shoreside clock")
    return out


def _own_track(rows: Optional[LogRows]) -> Optional[Track]:
    if rows is None:
        return None
    tx, x = rows.doubles("NAV_X")
    ty, y = rows.doubles("NAV_Y")
    if len(tx) < 2 or len(ty) < 2:
        return None
    th, h = rows.doubles("NAV_HEADING")
    ts, s = rows.doubles("NAV_SPEED")
    t = tx
    yy = np.interp(t, ty, y) if len(ty) != len(tx) or not np.array_equal(tx, ty) else y
    heading = interp_heading(t, th, h) if len(th) else np.full(len(t), np.nan)
    speed = np.interp(t, ts, s) if len(ts) else np.full(len(t), np.nan)
    return Track(t, x, yy, heading, speed, f"NAV_* in {rows.file}")


def _report_track(items: Optional[List[Tuple[float, gamevars.NodeReport, str]]], offset: float,
                  t0: float) -> Optional[Track]:
    """A role's track from node reports, timed by TIME= (warped MOOSTime of the subject)."""
    if not items:
        return None
    samples = sorted({(r.time - t0 - offset if r.time is not None else t, r.x, r.y, r.heading, r.speed)
                      for t, r, _ in items})
    if len(samples) < 2:
        return None
    arr = np.array(samples, dtype=float)
    return Track(arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3], arr[:, 4], "node reports")


def interp_heading(t: np.ndarray, ts: np.ndarray, deg: np.ndarray) -> np.ndarray:
    """Compass headings interpolated the short way round, in [0, 360)."""
    if len(ts) == 0:
        return np.full(len(t), np.nan)
    unwrapped = np.degrees(np.unwrap(np.radians(deg)))
    return np.mod(np.interp(t, ts, unwrapped), 360.0)


def _game_span(shore: Optional[LogRows], vehicles: Dict[str, LogRows], tracks: Dict[str, Track]) -> Tuple[float, float]:
    """From the first DEPLOY(_ALL)=true (else the first position) to the last time every track has data."""
    deploys = []
    for rows, var in ([(shore, "DEPLOY_ALL")] if shore is not None else []) + [(v, "DEPLOY") for v in vehicles.values()]:
        t, values, _ = rows.strings(var)
        deploys += [tt for tt, v in zip(t.tolist(), values) if v.strip().lower() == "true"]
    if not tracks:
        return (min(deploys) if deploys else 0.0), (min(deploys) if deploys else 0.0)
    first = max(float(tr.t[0]) for tr in tracks.values())
    last = min(float(tr.t[-1]) for tr in tracks.values())
    start = min(deploys) if deploys else first
    return start, max(start, last)


def grid(game: RebuiltGame, rate: float = 10.0) -> pd.DataFrame:
    """Every role's state at ``rate`` Hz from ``game.start`` to ``game.end`` (long format, one row
    per (time, role)). Positions are interpolated (heading the short way), states and commands held
    from their last change; values outside a source's time span are NaN."""
    if rate <= 0:
        raise ValueError(f"rate must be positive, got {rate}")
    times = game.start + np.arange(int(np.floor(game.duration * rate + 1e-9)) + 1) / rate
    scores = _score_series(game)
    tag_times = {}
    for e in game.events:
        if e.kind == "tag":
            tag_times.setdefault(e.role, []).append(e.time)
    frames = []
    for role, boat in game.roles.items():
        track = game.tracks.get(role)
        data: Dict[str, object] = {"time": times, "role": role, "boat": boat, "team": team_of(role)}
        if track is not None:
            inside = (times >= track.t[0]) & (times <= track.t[-1])
            for name, values in (("x", track.x), ("y", track.y), ("speed", track.speed)):
                data[name] = np.where(inside, np.interp(times, track.t, values), np.nan)
            data["heading"] = np.where(inside, interp_heading(times, track.t, track.heading), np.nan)
        else:
            for name in ("x", "y", "speed", "heading"):
                data[name] = np.full(len(times), np.nan)
        if game.geometry.origin is not None:
            data["lat"], data["lon"] = game.geometry.to_latlon(data["x"], data["y"])  # type: ignore[arg-type]
        data["tagged"] = game.tagged.value_at(role, times)
        data["has_flag"] = game.has_flag.value_at(role, times)
        data["cooldown"] = _cooldown(times, tag_times.get(role, []), game.geometry.tag_min_interval)
        data["blue_score"], data["red_score"] = scores[0](times), scores[1](times)
        rows = game.vehicles.get(role)
        for column, var, is_heading in VEHICLE_SERIES:
            data[column] = _held(times, *(rows.doubles(var) if rows is not None else (np.zeros(0), np.zeros(0))))
        data["option"] = _option(times, game, role)
        frames.append(pd.DataFrame(data))
    if not frames:
        return pd.DataFrame(columns=["time", "role"])
    return pd.concat(frames, ignore_index=True).sort_values(["time", "role"], kind="stable").reset_index(drop=True)


def _held(times: np.ndarray, t: np.ndarray, v: np.ndarray) -> np.ndarray:
    if len(t) == 0:
        return np.full(len(times), np.nan)
    idx = np.searchsorted(t, times, side="right") - 1
    return np.where(idx >= 0, v[np.maximum(idx, 0)], np.nan)


def _held_text(times: np.ndarray, rows: Optional[LogRows], var: str) -> np.ndarray:
    out = np.full(len(times), "", dtype=object)
    if rows is None:
        return out
    t, values, _ = rows.strings(var)
    if len(t):
        idx = np.searchsorted(t, times, side="right") - 1
        arr = np.array([v.strip() for v in values], dtype=object)
        out = np.where(idx >= 0, arr[np.maximum(idx, 0)], "")
    return out


def _option(times: np.ndarray, game: RebuiltGame, role: str) -> np.ndarray:
    """SPLASH_OPTION from the vehicle's own log, else the shore's bridged SPLASH_OPTION_<ROLE>."""
    rows = game.vehicles.get(role)
    if (rows is None or not len(rows.rows(OPTION_VAR))) and game.shore is not None:
        return _held_text(times, game.shore, "%s_%s" % (OPTION_VAR, role.upper()))
    return _held_text(times, rows, OPTION_VAR)


def _cooldown(times: np.ndarray, tags: List[float], interval: float) -> np.ndarray:
    """Seconds since the role's last successful tag, capped at the tag interval (cap = ready)."""
    if not tags:
        return np.full(len(times), float(interval))
    t = np.sort(np.array(tags))
    idx = np.searchsorted(t, times, side="right") - 1
    since = np.where(idx >= 0, times - t[np.maximum(idx, 0)], interval)
    return np.minimum(since, interval)


def _score_series(game: RebuiltGame):  # noqa: ANN202
    """Per team: a function of time giving its captures so far (from the capture events)."""
    def counter(team: str):  # noqa: ANN202
        t = np.sort(np.array([e.time for e in game.events if e.kind == "capture" and e.team == team]))
        return lambda times: np.searchsorted(t, times, side="right").astype(float)
    return counter("blue"), counter("red")
