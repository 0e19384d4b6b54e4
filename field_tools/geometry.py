"""The field of a logged game from its ``._moos`` copies: the field frame, origin, tag interval.

The shoreside copy's game managers give the zones and flags (``Field.from_mission``, interface 4);
every copy gives LatOrigin/LongOrigin. Without a usable shoreside copy the 160 x 80 Popolopen
field of the real game is assumed, with a warning. Lat/lon of a local point uses MOOS's flat-earth
approximation around the origin (within about 2 m of the LAT/LON pNodeReporter posts over a
200 m field).
"""
import math
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import numpy as np

from moos_missions.missions.field import FIELDS, Field, FieldError
from moos_missions.moos.mission import MissionFile

_EARTH_R = 6378137.0


@dataclass
class Geometry:
    """The field (zones, flags, map to the simulator frame), origin and tag interval of a game."""

    field: Field
    origin: Optional[Tuple[float, float]] = None
    tag_min_interval: float = 10.0
    warp: float = 1.0            # MOOSTimeWarp: MOOS seconds per wall-clock second

    def to_latlon(self, x: np.ndarray, y: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Local metres -> (lat, lon) degrees around the origin (no origin: ValueError)."""
        if self.origin is None:
            raise ValueError("the mission has no LatOrigin/LongOrigin")
        lat0, lon0 = self.origin
        lat = lat0 + np.degrees(np.asarray(y, dtype=float) / _EARTH_R)
        lon = lon0 + np.degrees(np.asarray(x, dtype=float) / (_EARTH_R * math.cos(math.radians(lat0))))
        return lat, lon

    def zones(self) -> dict:
        return {"red": self.field.red_zone, "blue": self.field.blue_zone}

    def flags(self) -> dict:
        return {"red": self.field.red_flag, "blue": self.field.blue_flag}


def geometry_from_missions(missions: Sequence[MissionFile]) -> Tuple[Geometry, List[str]]:
    """The game's geometry from its mission copies (shoreside first), with warnings."""
    warnings: List[str] = []
    field: Optional[Field] = None
    origin: Optional[Tuple[float, float]] = None
    interval, warp = 10.0, None
    for mission in missions:
        text = mission.value("MOOSTimeWarp")
        if warp is None and text is not None:
            try:
                warp = max(float(text), 1e-3)
            except ValueError:
                warnings.append(f"{mission.source}: MOOSTimeWarp = {text!r} is not a number")
        lat, lon = mission.value("LatOrigin"), mission.value("LongOrigin")
        if origin is None and lat is not None and lon is not None:
            try:
                origin = (float(lat), float(lon))
            except ValueError:
                warnings.append(f"{mission.source}: LatOrigin/LongOrigin {lat!r}/{lon!r} are not numbers")
        if field is None and mission.has_process_config("uFldTagManager"):
            try:
                field = Field.from_mission(mission)
            except FieldError as exc:
                warnings.append(str(exc))
            text = mission.process_config("uFldTagManager").get("tag_min_interval")
            if text is not None:
                try:
                    interval = float(text)
                except ValueError:
                    warnings.append(f"{mission.source}: uFldTagManager tag_min_interval = {text!r} is not a number")
    if field is None:
        field = FIELDS["popolopen"]()
        warnings.append("no shoreside mission copy with uFldFlagManager/uFldTagManager: assuming the 160 x 80 "
                        "Popolopen field (blue flag (20, 40), red flag (140, 40))")
    return Geometry(field, origin, interval, warp or 1.0), warnings
