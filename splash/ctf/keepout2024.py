"""The 2024 original's own-flag keep-out slide, in its own arithmetic (ctf.md §1.10).

The engine's generic keep-out (``CTFGame._keep_out``) solves the same geometry in a cleaner way;
the splash2024 profile uses this one so that an agent slid off its flag carries exactly the
original's speed and heading afterwards (their last bits decide later accel-clamp ties, ctf.md
§2.1). The original works agent by agent on 2-vectors: the exit point is found by intersecting
the line through the agent's last two positions with the circle (slope-intercept form), the
velocity is mirrored about the tangent there, turned into the frame whose y' axis points at the
flag, its y' part dropped, and turned back. Keep-out events are rare (a defender touching its own
flag), so this runs per agent.
"""
import math
from typing import Tuple

import numpy as np

BUFFER = 0.1  # m added to the keep-out radius when placing the agent on the circle


def _circle_points(p: np.ndarray, q: np.ndarray, centre: np.ndarray, r: float) -> np.ndarray:
    """(2, 2) the two points where the line through p and q meets the circle (centre, r)."""
    (x1, y1), (x2, y2), (h, k) = p, q, centre
    if x1 == x2:
        half = np.sqrt(r ** 2 - (x1 - h) ** 2)
        return np.array([[x1, k + half], [x1, k - half]])
    if y1 == y2:
        half = np.sqrt(r ** 2 - (y1 - k) ** 2)
        return np.array([[h + half, y1], [h - half, y1]])
    m = (y2 - y1) / (x2 - x1)
    d = y1 - m * x1
    a = 1 + m ** 2
    b = 2 * (-h + m * d - m * k)
    c = -2 * d * k + h ** 2 + d ** 2 + k ** 2 - r ** 2
    root = np.sqrt(b ** 2 - 4 * a * c)
    xs = np.array([(-b + root) / (2 * a), (-b - root) / (2 * a)])
    return np.stack([xs, m * xs + d], axis=-1)


def exit_point(pos: np.ndarray, prev: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    """Where the path from ``prev`` to ``pos`` entered the circle of radius + BUFFER (an agent that
    did not move is pushed out along centre -> pos)."""
    toward = prev - pos
    length = np.linalg.norm(toward)
    if length == 0:
        if np.all(pos == centre):  # dead centre: the original recurses forever; leave north
            return centre + np.array([0.0, radius + BUFFER])
        return exit_point(centre, pos, centre, radius)   # the ray from the centre through pos
    unit = toward / length
    points = _circle_points(pos, prev, centre, radius + BUFFER)
    if np.all(points[0] == points[1]):
        return points[0]
    ab = points[0] - points[1]
    dirs = np.array([ab / np.linalg.norm(ab), -ab / np.linalg.norm(-ab)])
    angles = np.arccos(np.clip(np.dot(dirs, unit), -1.0, 1.0))
    return points[np.argmin(angles)]


def _mirror(point: np.ndarray, vel: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """``vel`` mirrored about the circle's tangent at ``point``."""
    (px, py), (vx, vy), (cx, cy) = point, vel, centre
    if vx == vy == 0:
        return np.array([vx, vy])
    if py == cy:
        return np.array([-vx, vy])
    if px == cx:
        return np.array([vx, -vy])
    tangent = -(px - cx) / (py - cy)
    normal = -1 / tangent
    offset = vy - normal * vx
    foot_x = offset / (tangent - normal)
    foot = np.array([foot_x, tangent * foot_x])
    return vel + 2 * (foot - vel)


def _frame_angle(centre: np.ndarray, point: np.ndarray) -> float:
    """Signed angle (rad) from +y to the vector centre -> point."""
    v = point - centre
    theta = np.arccos(np.dot(np.array([0.0, 1.0]), v) / (1.0 * np.linalg.norm(v)))
    side = np.sign(-v[0])   # z of (0, 1) x v
    return theta * side if side != 0.0 else theta


def _rotate(vec: np.ndarray, theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.dot(np.array([[c, -s], [s, c]]), vec)


def slide(pos: np.ndarray, prev: np.ndarray, centre: np.ndarray, radius: float,
          vel32: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """(exit point, slid velocity) of an agent found inside its keep-out; ``vel32`` is its float32
    (x, y) velocity of this update."""
    point = exit_point(pos, prev, centre, radius)
    mirrored = _mirror(point, vel32, centre)
    theta = _frame_angle(centre, point)
    local = _rotate(mirrored, -theta)
    local[1] = 0.0
    return point, _rotate(local, theta)


def compass(vel: np.ndarray) -> float:
    """Nautical heading of a velocity (x east, y north) as the original reads it back:
    (90 − atan2(y, x)) mod 360, folded to (−180, 180]."""
    deg = (90.0 - math.degrees(math.atan2(vel[1], vel[0]))) % 360.0
    return deg - 360.0 if deg > 180.0 else deg
