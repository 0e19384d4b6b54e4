"""What the page draws that does not move: the field, the players and their teams."""
from typing import Dict, List

from ..events import team_of
from ..geometry import Geometry

FLAG_RANGE = 10.0   # m: uFldFlagManager's default grab range, drawn around each flag


def _points(points) -> List[List[float]]:  # noqa: ANN001
    return [[round(float(x), 3), round(float(y), 3)] for x, y in points]


def frame(geometry: Geometry) -> Dict[str, object]:
    """The field's own frame for the page: ``affine`` (2 x 3: MOOS local x, y, 1 -> the simulator's
    field frame, as ``Field.to_sim``) and ``rotation`` (MOOS compass heading minus the frame's)."""
    fld = geometry.field
    (ox, oy), (ax, ay), (bx, by) = (tuple(float(v) for v in fld.to_sim(*p)) for p in ((0, 0), (1, 0), (0, 1)))
    return {"affine": [[ax - ox, bx - ox, ox], [ay - oy, by - oy, oy]], "rotation": float(fld.rotation)}


def scene(geometry: Geometry, roles: Dict[str, str]) -> Dict[str, object]:
    """The field (zones, flags, boundary, MOOS local metres), the origin for lat/lon, and the
    players (role -> boat, team) as the page takes them."""
    fld = geometry.field
    return {"field": {"name": fld.name, "zones": {t: _points(z) for t, z in geometry.zones().items()},
                      "flags": {t: [float(p[0]), float(p[1])] for t, p in geometry.flags().items()},
                      "region": _points(fld.region()), "size": list(fld.size), "flag_range": FLAG_RANGE,
                      "frame": frame(geometry)},
            "origin": list(geometry.origin) if geometry.origin is not None else None,
            "warp": geometry.warp, "tag_min_interval": geometry.tag_min_interval,
            "roles": {r: {"boat": b, "team": team_of(r)} for r, b in sorted(roles.items())}}
