"""The field of a logged game from its ``._moos`` copies: origin, zones, flags, tag interval.

The shoreside copy holds uFldTagManager's ``zone_one``/``zone_two`` (+ ``team_one``/``team_two``)
and uFldFlagManager's ``flag = x=..,y=..,label=..`` lines; every copy holds LatOrigin/LongOrigin.
Missing pieces fall back to the 160 x 80 axis-aligned Aquaticus field of the real game, with a
warning. Lat/lon of a local point uses MOOS's flat-earth approximation around the origin, which is
exact to centimetres over a 200 m field.
"""
import math
import re
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from moos_missions.missions import gamevars
from moos_missions.moos.mission import MissionFile

Point = Tuple[float, float]
_PTS = re.compile(r"pts\s*=\s*\{([^}]*)\}")
_EARTH_R = 6378137.0
DEFAULT_ZONES = {"red": [(80.0, 0.0), (80.0, 80.0), (160.0, 80.0), (160.0, 0.0)],
                 "blue": [(0.0, 0.0), (0.0, 80.0), (80.0, 80.0), (80.0, 0.0)]}
DEFAULT_FLAGS = {"red": (140.0, 40.0), "blue": (20.0, 40.0)}


@dataclass
class Geometry:
    """Zones (polygons) and flag homes per team in MOOS local metres, origin, tag interval."""

    zones: Dict[str, List[Point]] = field(default_factory=lambda: dict(DEFAULT_ZONES))
    flags: Dict[str, Point] = field(default_factory=lambda: dict(DEFAULT_FLAGS))
    origin: Optional[Tuple[float, float]] = None
    tag_min_interval: float = 10.0
    flag_range: float = 10.0
    source: str = "default Aquaticus field"

    def to_latlon(self, x: np.ndarray, y: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Local metres -> (lat, lon) degrees around the origin (None origin: ValueError)."""
        if self.origin is None:
            raise ValueError("the mission has no LatOrigin/LongOrigin")
        lat0, lon0 = self.origin
        lat = lat0 + np.degrees(np.asarray(y) / _EARTH_R)
        lon = lon0 + np.degrees(np.asarray(x) / (_EARTH_R * math.cos(math.radians(lat0))))
        return lat, lon

    def bounds(self) -> Tuple[float, float, float, float]:
        pts = np.array([p for zone in self.zones.values() for p in zone])
        return float(pts[:, 0].min()), float(pts[:, 0].max()), float(pts[:, 1].min()), float(pts[:, 1].max())


def parse_polygon(text: str) -> List[Point]:
    """``pts={80,0:80,80:160,80:160,0}`` -> [(80, 0), ...]."""
    match = _PTS.search(text)
    if match is None:
        raise ValueError("no pts={...}")
    points = []
    for piece in match.group(1).split(":"):
        xy = [v.strip() for v in piece.split(",")]
        if len(xy) < 2:
            raise ValueError(f"vertex {piece!r} is not x,y")
        points.append((float(xy[0]), float(xy[1])))
    if len(points) < 3:
        raise ValueError("a zone needs at least 3 vertices")
    return points


def geometry_from_missions(missions: Sequence[MissionFile]) -> Tuple[Geometry, List[str]]:
    """The game's geometry from its mission copies (shoreside first), with warnings."""
    geo, warnings = Geometry(), []
    for mission in missions:
        lat, lon = mission.value("LatOrigin"), mission.value("LongOrigin")
        if lat is not None and lon is not None and geo.origin is None:
            try:
                geo.origin = (float(lat), float(lon))
            except ValueError:
                warnings.append(f"{mission.source}: LatOrigin/LongOrigin {lat!r}/{lon!r} are not numbers")
        if mission.has_process_config("uFldTagManager"):
            block = mission.process_config("uFldTagManager")
            zones = {}
            for key, team_key, default in (("zone_one", "team_one", "red"), ("zone_two", "team_two", "blue")):
                text = block.get(key)
                if text is None:
                    continue
                try:
                    zones[(block.get(team_key) or default).lower()] = parse_polygon(text)
                except ValueError as exc:
                    warnings.append(f"{mission.source}: uFldTagManager {key} {text!r}: {exc}")
            if set(zones) == {"red", "blue"}:
                geo.zones, geo.source = zones, mission.source
            interval = block.get_float("tag_min_interval", None) if block.get("tag_min_interval") else None
            if interval is not None:
                geo.tag_min_interval = float(interval)
        if mission.has_process_config("uFldFlagManager"):
            flags = {}
            for text in mission.process_config("uFldFlagManager").get_all("flag"):
                try:
                    spec = gamevars.parse_csp(text)
                    flags[spec["label"].lower()] = (float(spec["x"]), float(spec["y"]))
                except (KeyError, ValueError) as exc:
                    warnings.append(f"{mission.source}: uFldFlagManager flag {text!r}: {exc}")
            if set(flags) >= {"red", "blue"}:
                geo.flags = {"red": flags["red"], "blue": flags["blue"]}
    if geo.source.startswith("default"):
        warnings.append("no uFldTagManager zones in any mission copy: using the 160 x 80 Aquaticus field "
                        "(blue x in [0,80], red x in [80,160])")
    return geo, warnings


def sim_frame(geo: Geometry, flag_home: np.ndarray):  # noqa: ANN201
    """The rigid map MOOS local (x, y, compass heading) -> simulator field frame.

    It takes each team's flag to the simulator's flag home of that team (``flag_home`` is
    CTFConfig.flag_home, blue first) by a rotation and shift, so relative geometry (everything the
    observation holds) is unchanged. Returns ``to_sim(x, y) -> (sx, sy)`` and ``heading_to_sim``.
    """
    blue, red = np.array(geo.flags["blue"], float), np.array(geo.flags["red"], float)
    sim_blue, sim_red = np.asarray(flag_home[0], float), np.asarray(flag_home[1], float)
    moos_dir, sim_dir = red - blue, sim_red - sim_blue
    angle = math.atan2(sim_dir[1], sim_dir[0]) - math.atan2(moos_dir[1], moos_dir[0])
    c, s = math.cos(angle), math.sin(angle)

    def to_sim(x: np.ndarray, y: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        dx, dy = np.asarray(x) - blue[0], np.asarray(y) - blue[1]
        return sim_blue[0] + c * dx - s * dy, sim_blue[1] + s * dx + c * dy

    def heading_to_sim(deg: np.ndarray) -> np.ndarray:
        return np.mod(np.asarray(deg) - math.degrees(angle), 360.0)

    return to_sim, heading_to_sim
