"""The field frame: a real mission's field (MOOS local x/y, compass headings) as the simulator's.

The simulator plays on [0, W] x [0, H] with the 2024 sides (blue flag home at (7/8 W, H/2), red at
(W/8, H/2)); a real field is any rectangle of MOOS local coordinates (axis-aligned on Lake Popolopen
2022, rotated at the Charles River and West Point 2025), with either team on either end.
:class:`Field` is the rigid motion (rotation + translation, never a mirror) that puts the mission's
red zone on the simulator's red half and its flags on the simulator's flag homes, derived from the
mission's zones and flags (field.md B.4, B.6). Because it is rigid, every bearing, distance and
relative heading is the same in both frames, so :meth:`Field.observe` - the one place that turns a
MOOS game state into observations, used by pSplashAgent and the field tools - hands the simulator's
own ``compute_obs`` the state in the simulator frame and gets the simulator's vector.
"""
import math
import re
from types import SimpleNamespace
from typing import Dict, Iterable, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from moos_missions.moos.mission import MissionFile, ProcessConfig
from splash.ctf.config import CTFConfig
from splash.ctf.observation import compute_obs, wrap180

from .gamevars import GameVarError, Point, parse_point, parse_pts

TEAMS = ("blue", "red")       # team index as in the simulator: 0 = blue, 1 = red
DEFAULT_TOLERANCE = 1.0       # m a zone corner or flag may sit off the fitted 160 x 80-style rectangle
_ROLE_NUMBERS = {w: i for i, w in enumerate(("one", "two", "three", "four", "five", "six", "seven",
                                             "eight", "nine", "ten"), 1)}


class FieldError(ValueError):
    """Zones and flags that do not make a simulator field; says which and by how much."""


def team_of(name: str) -> str:
    """Team from a role name, as the bridge infers it ("red"/"blue" in the name)."""
    low = name.lower()
    if "blue" in low and "red" not in low:
        return "blue"
    if "red" in low and "blue" not in low:
        return "red"
    raise ValueError("cannot tell the team of vehicle %r: its name must contain 'blue' or 'red'" % name)


def role_sort_key(name: str) -> Tuple[int, int, str]:
    """Simulator slot order: blue before red, then by role number (one < two < three), then name."""
    low = name.lower()
    team = TEAMS.index(team_of(low))
    digits = re.findall(r"\d+", low)
    words = [_ROLE_NUMBERS[w] for w in re.split(r"[^a-z]+", low) if w in _ROLE_NUMBERS]
    number = words[-1] if words else int(digits[-1]) if digits else 0
    return team, number, low


def slot_order(names: Iterable[str]) -> List[str]:
    """Names in simulator agent order (blue first, each team by role number)."""
    return sorted((n.lower() for n in names), key=role_sort_key)


def team_index(role: str, players: Iterable[str]) -> int:
    """``role``'s agent index within its own team (0 = the lowest role number among ``players``): the
    entry of a per-agent team spec, and the ``meta.team_agent`` of a per-agent policy file, it takes."""
    mine = [n for n in slot_order(players) if team_of(n) == team_of(role)]
    if role.lower() not in mine:
        raise ValueError("role %s is not among the players %s" % (role, ",".join(mine)))
    return mine.index(role.lower())


def _projpt(point: Point, heading: float, dist: float) -> Point:
    """MOOS-IvP projpt: point + dist in compass direction ``heading``, rounded to 0.01 m (as genop)."""
    rad = math.radians(heading)
    return round(point[0] + dist * math.sin(rad), 2), round(point[1] + dist * math.cos(rad), 2)


class Player(NamedTuple):
    """One player's state in MOOS terms (what the node reports and game managers tell)."""

    name: str
    x: float
    y: float
    heading: float           # compass deg
    speed: float = 0.0
    tagged: bool = False
    has_flag: bool = False
    cooldown: Optional[float] = None   # s since its last tag, capped at the max; None = ready


class Field:
    """A mission's field and its rigid map onto the simulator frame (see the module docstring).

    ``red_zone``/``blue_zone``: the four corners of each team's half in MOOS local metres (any
    order); ``red_flag``/``blue_flag``: the flag homes. Zones that are not halves of one rectangle
    sharing the scrimmage edge, or flags off the 1/8 and 7/8 points, raise :class:`FieldError`
    (the simulator's observation assumes that geometry); ``tolerance`` m of rounding is allowed.
    """

    def __init__(self, red_zone: Sequence[Point], blue_zone: Sequence[Point], red_flag: Point,
                 blue_flag: Point, name: str = "", tolerance: float = DEFAULT_TOLERANCE) -> None:
        self.name = name or "field"
        zones = {}
        for team, zone in (("red", red_zone), ("blue", blue_zone)):
            pts = np.asarray(zone, dtype=float)
            if pts.shape == (5, 2) and np.allclose(pts[0], pts[-1]):   # closed polygon
                pts = pts[:4]
            if pts.shape != (4, 2) or not np.isfinite(pts).all():
                raise FieldError("%s: %s zone needs 4 finite corners, got %s"
                                 % (self.name, team, np.asarray(zone).tolist()))
            zones[team] = pts
        self.red_zone = tuple(map(tuple, zones["red"].tolist()))
        self.blue_zone = tuple(map(tuple, zones["blue"].tolist()))
        self.red_flag = tuple(float(v) for v in red_flag)
        self.blue_flag = tuple(float(v) for v in blue_flag)
        self.tolerance = float(tolerance)
        c_red, c_blue = zones["red"].mean(0), zones["blue"].mean(0)
        along = c_blue - c_red
        half_length = float(np.hypot(*along))
        if half_length < 1.0:
            raise FieldError("%s: the red and blue zones have the same centre" % self.name)
        self._centre = (c_red + c_blue) / 2.0
        self._ex = along / half_length                      # sim +x (red end -> blue end) in MOOS
        self._ey = np.array([-self._ex[1], self._ex[0]])    # sim +y: +x turned 90 deg counter-clockwise
        shared = [p for p in zones["red"]
                  if np.min(np.hypot(*(zones["blue"] - p).T)) <= self.tolerance]
        if len(shared) != 2:
            raise FieldError("%s: the zones must share exactly one edge (the scrimmage line); %d "
                             "corners are shared within %g m" % (self.name, len(shared), self.tolerance))
        depth = float(np.hypot(*(shared[1] - shared[0])))
        self.size = (round(2.0 * half_length, 1), round(depth, 1))
        self._check_rectangle(zones)

    def _check_rectangle(self, zones: Dict[str, np.ndarray]) -> None:
        w, h = self.size
        expected = {"red": [(0, 0), (0, h), (w / 2, 0), (w / 2, h)],
                    "blue": [(w / 2, 0), (w / 2, h), (w, 0), (w, h)]}
        for team, pts in zones.items():
            sim = np.stack(self.to_sim(pts[:, 0], pts[:, 1]), -1)
            for corner in expected[team]:
                off = float(np.min(np.hypot(*(sim - corner).T)))
                if off > self.tolerance:
                    raise FieldError("%s: the %s zone is not half of a %g x %g rectangle: no corner "
                                     "near field point %s (nearest %.2f m away)"
                                     % (self.name, team, w, h, corner, off))
        for team, flag, home in (("red", self.red_flag, (w / 8, h / 2)),
                                 ("blue", self.blue_flag, (7 * w / 8, h / 2))):
            sx, sy = self.to_sim(*flag)
            off = math.hypot(float(sx) - home[0], float(sy) - home[1])
            if off > self.tolerance:
                raise FieldError("%s: the %s flag %s is %.2f m from the simulator's flag home "
                                 "(1/8 of the length from its back wall, mid-depth)"
                                 % (self.name, team, flag, off))

    # ---- constructors --------------------------------------------------------------------------
    @classmethod
    def from_genop(cls, nw: Point, ang: float, width: float = 160.0, depth: float = 80.0,
                   north_is_red: bool = True, name: str = "") -> "Field":
        """The field Mike Benjamin's genop.sh/jerop.sh print (field.md B.6): NW corner, width along
        compass ``ang``, depth along ``ang - 90``, flags 1/8 of the width from each end, mid-depth;
        the NW end is red unless ``north_is_red`` is False (genop's ``--bn``)."""
        nw = (float(nw[0]), float(nw[1]))
        across = ang - 90.0
        ne = _projpt(nw, across, depth)
        wc = _projpt(nw, ang, width / 2.0)
        ec = _projpt(wc, across, depth)
        sw = _projpt(nw, ang, width)
        se = _projpt(sw, across, depth)
        near_flag = _projpt(_projpt(nw, ang, width / 8.0), across, depth / 2.0)
        far_flag = _projpt(_projpt(nw, ang, 7.0 * width / 8.0), across, depth / 2.0)
        north, south = (nw, ne, ec, wc), (wc, ec, se, sw)
        if north_is_red:
            return cls(north, south, near_flag, far_flag, name=name)
        return cls(south, north, far_flag, near_flag, name=name)

    @classmethod
    def from_config(cls, block: ProcessConfig, source: str = "") -> "Field":
        """From a ProcessConfig block: ``field = <preset>`` (see ``FIELDS``), or ``red_zone``,
        ``blue_zone`` (``pts={x,y:...}``) and ``red_flag``, ``blue_flag`` (``x=..,y=..``), or the
        genop form ``field_nw = x,y`` + ``field_ang = deg`` [+ ``field_north = red|blue``]."""
        where = "%s ProcessConfig %s" % (source or "mission", block.name)
        preset = block.get("field")
        try:
            if preset:
                key = preset.strip().lower()
                if key not in FIELDS:
                    raise FieldError("%s: field = %s is not one of %s" % (where, preset, ", ".join(FIELDS)))
                return FIELDS[key]()
            if block.get("field_nw") is not None:
                north = (block.get("field_north") or "red").strip().lower()
                if north not in TEAMS:
                    raise FieldError("%s: field_north = %s must be red or blue" % (where, north))
                return cls.from_genop(parse_point(block["field_nw"], "field_nw"),
                                      block.get_float("field_ang", 0.0),
                                      block.get_float("field_width", 160.0),
                                      block.get_float("field_depth", 80.0),
                                      north_is_red=north == "red", name=where)
            missing = [k for k in ("red_zone", "blue_zone", "red_flag", "blue_flag") if block.get(k) is None]
            if missing:
                raise FieldError("%s: no field: give field = <preset>, field_nw/field_ang, or "
                                 "red_zone, blue_zone, red_flag, blue_flag (missing %s)"
                                 % (where, ", ".join(missing)))
            return cls(parse_pts(block["red_zone"], "red_zone"), parse_pts(block["blue_zone"], "blue_zone"),
                       parse_point(block["red_flag"], "red_flag"), parse_point(block["blue_flag"], "blue_flag"),
                       name=where)
        except GameVarError as exc:
            raise FieldError("%s: %s" % (where, exc)) from None

    @classmethod
    def from_mission(cls, mission: MissionFile) -> "Field":
        """From a shoreside mission's game managers: uFldFlagManager's ``flag = x=..,y=..,label=team``
        lines and uFldTagManager's ``zone_one``/``zone_two`` with ``team_one``/``team_two``."""
        where = mission.source
        if not (mission.has_process_config("uFldFlagManager") and mission.has_process_config("uFldTagManager")):
            raise FieldError("%s: no uFldFlagManager and uFldTagManager blocks to take the field from" % where)
        try:
            flags: Dict[str, Point] = {}
            for spec in mission.process_config("uFldFlagManager").get_all("flag"):
                fields = {k.strip().lower(): v.strip() for k, _, v in
                          (item.partition("=") for item in spec.split(","))}
                label = (fields.get("label") or fields.get("color") or "").lower()
                if label in TEAMS:
                    flags[label] = parse_point(spec, "uFldFlagManager flag")
            tag = mission.process_config("uFldTagManager")
            zones = {}
            for which, default in (("one", "red"), ("two", "blue")):
                team = (tag.get("team_" + which) or default).strip().lower()
                text = tag.get("zone_" + which)
                if text is not None:
                    zones[team] = parse_pts(text, "uFldTagManager zone_" + which)
        except GameVarError as exc:
            raise FieldError("%s: %s" % (where, exc)) from None
        missing = [t + " flag" for t in TEAMS if t not in flags] + [t + " zone" for t in TEAMS if t not in zones]
        if missing:
            raise FieldError("%s: the game managers do not give the %s" % (where, ", ".join(missing)))
        return cls(zones["red"], zones["blue"], flags["red"], flags["blue"], name=where)

    # ---- frames --------------------------------------------------------------------------------
    @property
    def rotation(self) -> float:
        """Compass heading (deg, MOOS) of the simulator's +x axis minus 90: sim = MOOS - rotation."""
        return float(wrap180(math.degrees(math.atan2(self._ex[0], self._ex[1])) - 90.0))

    def to_sim(self, x, y) -> Tuple[np.ndarray, np.ndarray]:
        """MOOS local (x, y) -> simulator field frame (sx, sy); arrays of any shape."""
        dx = np.asarray(x, dtype=float) - self._centre[0]
        dy = np.asarray(y, dtype=float) - self._centre[1]
        w, h = self.size
        return w / 2.0 + dx * self._ex[0] + dy * self._ex[1], h / 2.0 + dx * self._ey[0] + dy * self._ey[1]

    def to_moos(self, sx, sy) -> Tuple[np.ndarray, np.ndarray]:
        """Simulator frame (sx, sy) -> MOOS local (x, y); the exact inverse of :meth:`to_sim`."""
        w, h = self.size
        u = np.asarray(sx, dtype=float) - w / 2.0
        v = np.asarray(sy, dtype=float) - h / 2.0
        return (self._centre[0] + u * self._ex[0] + v * self._ey[0],
                self._centre[1] + u * self._ex[1] + v * self._ey[1])

    def heading_to_sim(self, deg) -> np.ndarray:
        """MOOS compass heading -> simulator heading in [-180, 180)."""
        return wrap180(np.asarray(deg, dtype=float) - self.rotation)

    def heading_to_moos(self, deg) -> np.ndarray:
        """Simulator heading -> MOOS compass heading in [0, 360) (what RLA_HEADING takes)."""
        out = np.mod(np.asarray(deg, dtype=float) + self.rotation, 360.0)
        return np.where(out >= 360.0, 0.0, out)

    def flag_home(self, team: str) -> Point:
        """A team's flag home in MOOS coordinates."""
        return self.blue_flag if team == "blue" else self.red_flag

    def region(self) -> List[Point]:
        """The field's four corners (MOOS), counter-clockwise from the red back-left corner."""
        w, h = self.size
        xs, ys = self.to_moos([0.0, w, w, 0.0], [0.0, 0.0, h, h])
        return [(float(a), float(b)) for a, b in zip(xs, ys)]

    def boundary_distance(self, x, y) -> np.ndarray:
        """Signed distance (m) to the field boundary: positive inside, negative outside."""
        sx, sy = self.to_sim(x, y)
        w, h = self.size
        return np.minimum(np.minimum(sx, w - sx), np.minimum(sy, h - sy))

    def sim_config(self, team_size: int = 2, profile: str = "splash2024", **overrides) -> CTFConfig:
        """The simulator configuration of this field (its measured W x H) for ``team_size`` a side."""
        return CTFConfig(profile=profile, team_size=team_size, world_size=self.size, **overrides)

    # ---- observations --------------------------------------------------------------------------
    def observe(self, cfg: CTFConfig, pos, heading, tagged, has_flag, cooldown, captures) -> np.ndarray:
        """Raw (unnormalized) observations of a MOOS game state, the simulator's own vector.

        pos (..., A, 2) MOOS x/y, heading (..., A) compass deg, tagged/has_flag (..., A) bool,
        cooldown (..., A) s (``cfg.tag_cooldown`` = ready), captures (..., 2) [blue, red], agents in
        simulator slot order (:func:`slot_order`). Any leading shape (one state, a trajectory of
        T states) -> (..., A, obs_dim). On-side is the simulator's test on the simulator x.
        """
        if tuple(cfg.world_size) != tuple(self.size):
            raise ValueError("%s: the policy's field is %g x %g but this field is %g x %g"
                             % (self.name, cfg.world_size[0], cfg.world_size[1], *self.size))
        pos = np.asarray(pos, dtype=float)
        lead = pos.shape[:-2]
        if pos.shape[-2:] != (cfg.n_agents, 2):
            raise ValueError("pos has shape %s; expected (..., %d, 2) for team size %d"
                             % (pos.shape, cfg.n_agents, cfg.team_size))
        sx, sy = self.to_sim(pos[..., 0], pos[..., 1])
        flat = (-1, cfg.n_agents)
        team = cfg.team_of
        on_side = np.where(team == 0, sx >= cfg.scrimmage_x, sx <= cfg.scrimmage_x)
        state = SimpleNamespace(
            pos=np.stack([sx, sy], -1).reshape(-1, cfg.n_agents, 2),
            heading=self.heading_to_sim(np.broadcast_to(heading, pos.shape[:-1])).reshape(flat),
            has_flag=np.broadcast_to(np.asarray(has_flag, dtype=bool), pos.shape[:-1]).reshape(flat),
            on_side=on_side.reshape(flat),
            tagged=np.broadcast_to(np.asarray(tagged, dtype=bool), pos.shape[:-1]).reshape(flat),
            cooldown=np.broadcast_to(np.asarray(cooldown, dtype=float), pos.shape[:-1]).reshape(flat),
            captures=np.broadcast_to(np.asarray(captures), lead + (2,)).reshape(-1, 2))
        return compute_obs(cfg, state).reshape(lead + (cfg.n_agents, cfg.obs_dim))

    def observe_players(self, cfg: CTFConfig, players: Sequence[Player],
                        captures: Dict[str, int]) -> Tuple[np.ndarray, List[str]]:
        """One game state given per player (any order) -> ((A, obs_dim) raw observations in slot
        order, the names in that order). ``captures`` is {"blue": n, "red": n}."""
        by_name = {p.name.lower(): p for p in players}
        names = slot_order(by_name)
        teams = [team_of(n) for n in names]
        if teams != ["blue"] * cfg.team_size + ["red"] * cfg.team_size:
            raise ValueError("%s: %d blue and %d red players for team size %d: %s"
                             % (self.name, teams.count("blue"), teams.count("red"), cfg.team_size,
                                ", ".join(names)))
        ps = [by_name[n] for n in names]
        ready = cfg.tag_cooldown
        obs = self.observe(cfg, [[p.x, p.y] for p in ps], [p.heading for p in ps],
                           [p.tagged for p in ps], [p.has_flag for p in ps],
                           [ready if p.cooldown is None else min(max(p.cooldown, 0.0), ready) for p in ps],
                           [captures.get("blue", 0), captures.get("red", 0)])
        return obs, names


def start_poses(fld: Field, roles: Sequence[str], seed: int = 0,
                varied: bool = True) -> Dict[str, Tuple[float, float, float]]:
    """Each role's start (x, y, compass heading) in MOOS coordinates: the simulator's start for this
    field and team size (its seeded varied start, or with ``varied=False`` the fixed ctf.md §1.13
    one), so a launched boat or a game starts where the simulator would, inside its own half."""
    from splash.ctf.game import CTFGame
    names = slot_order(roles)
    team_size = sum(team_of(n) == "blue" for n in names)
    if team_size == 0 or 2 * team_size != len(names):
        raise ValueError("%s: start poses need as many blue as red roles: %s" % (fld.name, ", ".join(names)))
    game = CTFGame(fld.sim_config(team_size, "heron", varied_start=varied), 1, seed)
    mx, my = fld.to_moos(game.pos[0, :, 0], game.pos[0, :, 1])
    heading = fld.heading_to_moos(game.heading[0])
    return {role: (round(float(mx[i]), 2), round(float(my[i]), 2), round(float(heading[i]), 1))
            for i, role in enumerate(names)}


def return_point(fld: Field, role: str, offset: float = 10.0) -> Point:
    """Where RETURN sends ``role``: ``offset`` m outside the field's simulator-y=0 long edge, at 5/8,
    6/8, 7/8 of the length on blue's half (3/8, 2/8, 1/8 on red's) by role number, so the boats come
    off the field on their own side, apart, and never through the other team's half."""
    w, _ = fld.size
    number = min(max(role_sort_key(role)[1], 1), 3)
    along = 0.5 + number / 8.0 if team_of(role) == "blue" else 0.5 - number / 8.0
    x, y = fld.to_moos(along * w, -offset)
    return round(float(x), 2), round(float(y), 2)


# presets of the real fields (field.md A.4, B.6); each a function so a bad edit fails where it is used
FIELDS = {
    "charles-2025": lambda: Field.from_genop((60.0, 10.0), 245.0, name="charles-2025"),
    "wp-2025": lambda: Field.from_genop((205.0, 220.0), 200.0, name="wp-2025"),
    "popolopen": lambda: Field([(80, 0), (80, 80), (160, 80), (160, 0)], [(0, 0), (0, 80), (80, 80), (80, 0)],
                               (140.0, 40.0), (20.0, 40.0), name="popolopen"),
    "jervis-2023": lambda: Field([(-30, 230), (38.57, 271.2), (79.77, 202.63), (11.2, 161.43)],
                                 [(11.2, 161.43), (79.77, 202.63), (120.98, 134.05), (52.41, 92.85)],
                                 (14.59, 233.46), (76.4, 130.6), name="jervis-2023"),
    "sim": lambda: Field([(0, 0), (80, 0), (80, 80), (0, 80)], [(80, 0), (160, 0), (160, 80), (80, 80)],
                         (20.0, 40.0), (140.0, 40.0), name="sim"),
}
