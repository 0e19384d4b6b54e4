"""The seven intra-option policies as array functions of one agent's un-normalized observation.

Everything is read from the observation alone (ctf.md §4), in the agent's own polar frame like the
heuristics: a point at (distance d, relative bearing b) is the vector (d·cos b forward, d·sin b
starboard), and a desired direction is turned back into a relative heading by its bearing. So the
backseat app runs exactly these functions on an observation built from MOOS mail, and nothing here
needs the simulator state. Each option returns (desired speed m/s, desired relative heading deg in
(−180, 180]) for the games (rows) that chose it; `option_commands` dispatches a mixed batch.

Walls come in the agent's team order (observation.py): wall 1 lies behind the own flag, wall 3
behind the opponent flag, walls 0 and 2 are the side walls.
"""
from functools import lru_cache
from typing import Callable, Dict, Tuple

import numpy as np

from splash.ctf.config import CTFConfig
from splash.ctf.observation import obs_index

OPTIONS = ("attack", "flank", "avoid", "retreat", "guard", "tag", "noop")
OPTION_INDEX = {name: i for i, name in enumerate(OPTIONS)}

# the paper's 4-action set (splash.md §2): do nothing, forward at max speed, +135° / −135° at max speed
LOW_LEVEL_ACTIONS = (16, 4, 1, 7)
NOOP_ACTION, FORWARD, TURN_STARBOARD, TURN_PORT = LOW_LEVEL_ACTIONS
DEAD_BAND = 10.0        # deg: |desired relative heading| within it drives straight ahead

# geometry constants (m, s); see each option's docstring
FLANK_LANE = 8.0        # distance from the side wall of the flanking lane
FLANK_LOOKAHEAD = 25.0  # how far along the lane the flanker aims
FLANK_TURN_IN = 5.0     # turn in to the flag once this close to level with it along the field
AVOID_RADIUS = 30.0     # opponents closer than this repel the avoider
AVOID_WALL = 15.0       # walls closer than this turn the avoider's escape along them
RETREAT_DODGE = 15.0    # opponents able to tag closer than this bend the retreat path
PASS_RANGE = 30.0       # a carrier goes around able taggers up to this far ahead on its way home
PASS_CLEAR = 14.0       # ... passing them this far to the side (the catch radius of 10 + a margin)
HOME_STOP = 3.0         # retreat on own side stops this far outside the own-flag keep-out
GUARD_RADIUS = 14.0     # guard point distance from the own flag (just beyond the grab radius of 10)
GUARD_GAIN = 0.5        # guard approach speed per metre of distance to the guard point (1/s)
TAG_LEAD = 3.0          # s of the intruder's assumed motion the tagger aims ahead by, chasing
TAG_CUT_OFF = 0.6       # share of the way to the meeting point of the intruder's run the tagger aims at

Vec = Tuple[np.ndarray, np.ndarray]


@lru_cache(maxsize=None)
def _columns(team_size: int) -> Dict[str, object]:
    ix = obs_index(team_size)
    opps = [f"opponent_{k}" for k in range(team_size)]
    out: Dict[str, object] = {name: ix[name] for name in (
        "opponent_home_bearing", "opponent_home_distance", "own_home_bearing", "own_home_distance",
        "scrimmage_line_bearing", "scrimmage_line_distance", "has_flag", "on_side")}
    for k in range(4):
        out[f"wall_{k}_b"], out[f"wall_{k}_d"] = ix[f"wall_{k}_bearing"], ix[f"wall_{k}_distance"]
    for field in ("bearing", "distance", "relative_heading", "has_flag", "on_side", "is_tagged"):
        out[f"opp_{field}"] = np.array([ix[f"{o}_{field}"] for o in opps], dtype=np.intp)
    return out


class OptionView:
    """One agent's raw observations (G, obs_dim) read by name; opponent groups are (n, G) arrays."""

    def __init__(self, cfg: CTFConfig, raw: np.ndarray):
        c = _columns(cfg.team_size)
        t = np.asarray(raw, dtype=float).T
        self.cfg = cfg
        self.n = t.shape[1]
        self.opp_home = _point(t[c["opponent_home_distance"]], t[c["opponent_home_bearing"]])
        self.home = _point(t[c["own_home_distance"]], t[c["own_home_bearing"]])
        self.scrim_d, self.scrim_b = t[c["scrimmage_line_distance"]], t[c["scrimmage_line_bearing"]]
        self.wall_d = np.stack([t[c[f"wall_{k}_d"]] for k in range(4)])
        self.wall_b = np.stack([t[c[f"wall_{k}_b"]] for k in range(4)])
        self.has_flag, self.on_side = t[c["has_flag"]] != 0, t[c["on_side"]] != 0
        self.opp_d, self.opp_b = t[c["opp_distance"]], t[c["opp_bearing"]]
        self.opp = _point(self.opp_d, self.opp_b)
        self.opp_rel_heading = t[c["opp_relative_heading"]]
        self.opp_flag, self.opp_on_side = t[c["opp_has_flag"]] != 0, t[c["opp_on_side"]] != 0
        self.opp_tagged = t[c["opp_is_tagged"]] != 0

    def toward_own_side(self) -> Vec:
        """Unit vector perpendicular to the scrimmage line, pointing into the own half."""
        ux, uy = _unit(self.scrim_b)
        sign = np.where(self.on_side, -1.0, 1.0)
        return sign * ux, sign * uy


def _unit(bearing: np.ndarray) -> Vec:
    rad = np.radians(bearing)
    return np.cos(rad), np.sin(rad)


def _point(dist: np.ndarray, bearing: np.ndarray) -> Vec:
    ux, uy = _unit(bearing)
    return dist * ux, dist * uy


def heading_of(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Relative heading (deg, (−180, 180]) of the direction (forward x, starboard y); 0 for a zero vector."""
    h = np.degrees(np.arctan2(y, x))
    return np.where(h == -180.0, 180.0, h)


def _command(speed: np.ndarray, x: np.ndarray, y: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    return np.asarray(speed, dtype=float) * np.ones(len(x)), heading_of(x, y)


def _repel(dist: np.ndarray, bearing: np.ndarray, radius: float, active: np.ndarray) -> Vec:
    """Sum of unit pushes away from the (k, G) points closer than ``radius``, weighted radius / d − 1."""
    near = active & (dist < radius)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(near, radius / np.maximum(dist, 1e-6) - 1.0, 0.0)
    ux, uy = _unit(bearing)
    return -(w * ux).sum(0), -(w * uy).sum(0)


def _around_blockers(v: OptionView) -> Tuple[np.ndarray, Vec]:
    """Per game: whether an opponent able to tag (untagged, on its side) stands in the way home - at
    most PASS_RANGE m ahead toward the scrimmage line and less than PASS_CLEAR m to either side of
    the straight path - and the unit direction that passes the nearest such blocker PASS_CLEAR m to
    its side, on the side away from it unless the side wall leaves no room for that. (An opponent
    heading the same way at half speed is otherwise run down from behind: that is how most carriers
    were lost, measured in issue 7's drawn games.)"""
    nx, ny = v.toward_own_side()
    px, py = -ny, nx                                   # along the line
    ox, oy = v.opp
    ahead = ox * nx + oy * ny
    lat = ox * px + oy * py
    block = (~v.opp_tagged) & v.opp_on_side & (ahead > -3.0) & (ahead < PASS_RANGE) & (np.abs(lat) < PASS_CLEAR)
    found, pick = block.any(0), np.argmin(np.where(block, v.opp_d, np.inf), 0)
    cols = np.arange(v.n)
    a, off = ahead[pick, cols], lat[pick, cols]
    side = np.where(off > 0, -1.0, 1.0)                # pass on the side away from it
    # room to each side along +p / -p: the nearest wall facing that way
    wx, wy = _unit(v.wall_b)
    facing = wx * px + wy * py
    room_plus = np.where(facing > 0.5, v.wall_d, np.inf).min(0)
    room_minus = np.where(facing < -0.5, v.wall_d, np.inf).min(0)
    room = np.where(side > 0, room_plus, room_minus)
    side = np.where(room < PASS_CLEAR - np.abs(off) + 3.0, -side, side)   # 3 m: the boundary margin
    target = off + side * PASS_CLEAR
    tx, ty = np.maximum(a, 0.0) * nx + target * px, np.maximum(a, 0.0) * ny + target * py
    norm = np.maximum(np.hypot(tx, ty), 1e-9)
    return found, (tx / norm, ty / norm)


def _homing(v: OptionView) -> Tuple[np.ndarray, np.ndarray]:
    """Flag carrier: full speed toward the nearest point of the own side (square to the scrimmage),
    going around an able tagger in the way (`_around_blockers`)."""
    x, y = v.toward_own_side()
    blocked, (bx, by) = _around_blockers(v)
    return _command(v.cfg.max_speed, np.where(blocked, bx, x), np.where(blocked, by, y))


def attack(v: OptionView) -> Tuple[np.ndarray, np.ndarray]:
    """Straight for the opponent flag home at max speed; holding the flag, square across the
    scrimmage line to the nearest point of the own side (where the capture happens)."""
    speed, heading = _command(v.cfg.max_speed, *v.opp_home)
    hs, hh = _homing(v)
    return np.where(v.has_flag, hs, speed), np.where(v.has_flag, hh, heading)


def flank(v: OptionView) -> Tuple[np.ndarray, np.ndarray]:
    """Along the nearer side wall toward the opponent's back corner, then in to the flag.

    The lane runs FLANK_LANE m off the nearer side wall (wall 0 or 2); the flanker aims
    FLANK_LOOKAHEAD m ahead along it (so it joins the lane on a diagonal) until it is within
    FLANK_TURN_IN m of level with the opponent flag along the field, then heads straight for the flag.
    Holding the flag it goes home as `attack` does.
    """
    side = np.where(v.wall_d[0] <= v.wall_d[2], 0, 2)
    cols = np.arange(v.n)
    side_d, side_b = v.wall_d[side, cols], v.wall_b[side, cols]
    sx, sy = _unit(side_b)
    ax, ay = _unit(v.wall_b[3])             # along the field toward the opponent back wall
    fx, fy = v.opp_home
    ahead = fx * ax + fy * ay                # how far the flag lies ahead along the field
    along = np.clip(ahead, 0.0, FLANK_LOOKAHEAD)
    lateral = side_d - FLANK_LANE
    lane_x, lane_y = along * ax + lateral * sx, along * ay + lateral * sy
    turn_in = ahead <= FLANK_TURN_IN
    x, y = np.where(turn_in, fx, lane_x), np.where(turn_in, fy, lane_y)
    speed, heading = _command(v.cfg.max_speed, x, y)
    hs, hh = _homing(v)
    return np.where(v.has_flag, hs, speed), np.where(v.has_flag, hh, heading)


def avoid(v: OptionView) -> Tuple[np.ndarray, np.ndarray]:
    """Potential field away from untagged opponents within AVOID_RADIUS m (each pushes with weight
    AVOID_RADIUS/d − 1), turned along the walls: for each wall closer than AVOID_WALL m the part of
    the push into it is removed in proportion to its closeness (all of it at the wall), so a chased
    avoider slides along the boundary instead of running into it. Full speed along the result; with
    no opponent in range it stops (speed 0)."""
    x, y = _repel(v.opp_d, v.opp_b, AVOID_RADIUS, ~v.opp_tagged)
    for k in range(4):
        wx, wy = _unit(v.wall_b[k])
        into = np.maximum(x * wx + y * wy, 0.0) * np.clip(1.0 - v.wall_d[k] / AVOID_WALL, 0.0, 1.0)
        x, y = x - into * wx, y - into * wy
    threat = ((~v.opp_tagged) & (v.opp_d < AVOID_RADIUS)).any(0)
    return _command(np.where(threat, v.cfg.max_speed, 0.0), x, y)


def retreat(v: OptionView) -> Tuple[np.ndarray, np.ndarray]:
    """Off side: full speed square to the scrimmage line (the nearest point of the own side), bent
    away from opponents able to tag (on their side, untagged) within RETREAT_DODGE m, never so far
    that it stops gaining on the line; an able tagger in the way is gone around instead
    (`_around_blockers`). On side: to the own flag home, stopping HOME_STOP m outside
    its keep-out."""
    cfg = v.cfg
    nx, ny = v.toward_own_side()
    dangerous = (~v.opp_tagged) & v.opp_on_side
    rx, ry = _repel(v.opp_d, v.opp_b, RETREAT_DODGE, dangerous)
    x, y = 2.0 * nx + rx, 2.0 * ny + ry
    # keep at least a 45° component toward the line: project back onto the cone if bent too far
    norm = np.hypot(x, y)
    along = (x * nx + y * ny) / np.maximum(norm, 1e-9)
    too_far = along < np.sqrt(0.5)
    if too_far.any():
        px, py = x - (x * nx + y * ny) * nx, y - (x * nx + y * ny) * ny       # part along the line
        pn = np.maximum(np.hypot(px, py), 1e-9)
        x = np.where(too_far, nx + px / pn, x)
        y = np.where(too_far, ny + py / pn, y)
    blocked, (bx, by) = _around_blockers(v)
    x, y = np.where(blocked, bx, x), np.where(blocked, by, y)
    hx, hy = v.home
    home_d = np.hypot(hx, hy)
    stop = home_d <= cfg.flag_keepout + HOME_STOP
    speed = np.where(v.on_side & stop, 0.0, cfg.max_speed)
    return speed, heading_of(np.where(v.on_side, hx, x), np.where(v.on_side, hy, y))


def _nearest_to_home(v: OptionView, eligible: np.ndarray) -> Tuple[np.ndarray, np.ndarray, Vec]:
    """Per game: whether any opponent is eligible, which eligible one is nearest the own flag home,
    and where it is."""
    ox, oy = v.opp
    hx, hy = v.home
    gap = np.where(eligible, np.hypot(ox - hx, oy - hy), np.inf)
    pick = np.argmin(gap, 0)
    cols = np.arange(v.n)
    return eligible.any(0), pick, (ox[pick, cols], oy[pick, cols])


def guard(v: OptionView) -> Tuple[np.ndarray, np.ndarray]:
    """Hold a point between the own flag and the most threatening opponent.

    The threat is an opponent carrying our flag if there is one, else the untagged opponent nearest
    our flag. Against a carrier the guard point sits between it and the scrimmage line (up to
    GUARD_RADIUS m in front of it, square to the line); otherwise GUARD_RADIUS m from the flag toward
    the threat (toward the scrimmage line when no opponent is untagged). The guard drives there at
    GUARD_GAIN·distance m/s, capped at max speed, and stops within a metre.
    """
    cfg = v.cfg
    hx, hy = v.home
    nx, ny = v.toward_own_side()           # into the own half; the line lies along -n
    carrier, _, (cx, cy) = _nearest_to_home(v, v.opp_flag)
    threat, _, (tx, ty) = _nearest_to_home(v, ~v.opp_tagged)
    dx, dy = tx - hx, ty - hy
    dist = np.hypot(dx, dy)
    toward = threat & (dist > 0)            # a threat exactly on the flag: guard toward the line
    safe = np.where(toward, dist, 1.0)
    ux, uy = np.where(toward, dx / safe, -nx), np.where(toward, dy / safe, -ny)
    px, py = hx + GUARD_RADIUS * ux, hy + GUARD_RADIUS * uy
    # carrier: its distance to the line along -n is (carrier - me)·(-n) + my distance on my side
    my_line = np.where(v.on_side, v.scrim_d, -v.scrim_d)
    carrier_line = np.maximum(my_line - (cx * -nx + cy * -ny), 0.0)
    ahead = np.minimum(GUARD_RADIUS, 0.5 * carrier_line)
    px = np.where(carrier, cx - ahead * nx, px)
    py = np.where(carrier, cy - ahead * ny, py)
    gap = np.hypot(px, py)
    speed = np.where(gap < 1.0, 0.0, np.minimum(cfg.max_speed, GUARD_GAIN * gap))
    return speed, heading_of(px, py)


def tag(v: OptionView) -> Tuple[np.ndarray, np.ndarray]:
    """Go for the untagged intruder (an opponent on our side) nearest our flag - a carrier of our
    flag first - at max speed, cutting it off rather than trailing it.

    The intruder is assumed to run at our speed for its goal: our flag home, or (carrying it) the
    nearest point of its own side. If we are ahead of it along that run, we aim at TAG_CUT_OFF of
    the way to the point of the run we reach no later than it does (the perpendicular bisector of
    us and it); if we are behind, we chase it, aiming TAG_LEAD s ahead along its heading at half
    max speed. With no intruder it guards.
    """
    cfg = v.cfg
    intruder = (~v.opp_tagged) & (~v.opp_on_side)
    carrier = intruder & v.opp_flag
    eligible = np.where(carrier.any(0), carrier, intruder)
    found, pick, (ox, oy) = _nearest_to_home(v, eligible)
    cols = np.arange(v.n)
    hx, hy = v.home
    nx, ny = v.toward_own_side()
    is_carrier = v.opp_flag[pick, cols]
    # its run: unit direction u and length; a carrier runs square to the line (along -n)
    to_flag = np.hypot(hx - ox, hy - oy)
    line_gap = np.maximum(np.where(v.on_side, v.scrim_d, -v.scrim_d) - (ox * -nx + oy * -ny), 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        ux = np.where(is_carrier, -nx, (hx - ox) / to_flag)
        uy = np.where(is_carrier, -ny, (hy - oy) / to_flag)
    ux, uy = np.nan_to_num(ux), np.nan_to_num(uy)
    run = np.where(is_carrier, line_gap, to_flag)
    ahead = ux * ox + uy * oy                 # u·(O − me): negative when we are ahead of it
    with np.errstate(invalid="ignore", divide="ignore"):
        meet = (ox * ox + oy * oy) / (-2.0 * ahead)
    cut = ahead < 0
    s_cut = np.where(cut, TAG_CUT_OFF * np.minimum(np.nan_to_num(meet, posinf=0.0), run), 0.0)
    # its heading in my frame: the direction it->me (my bearing + 180) turned by its relative heading
    course = v.opp_b[pick, cols] + 180.0 + v.opp_rel_heading[pick, cols]
    lx, ly = _point(0.5 * cfg.max_speed * TAG_LEAD, course)
    x = np.where(cut, ox + s_cut * ux, ox + lx)
    y = np.where(cut, oy + s_cut * uy, oy + ly)
    speed, heading = _command(cfg.max_speed, x, y)
    gs, gh = guard(v)
    return np.where(found, speed, gs), np.where(found, heading, gh)


def noop(v: OptionView) -> Tuple[np.ndarray, np.ndarray]:
    """Do nothing: speed 0 (the controller coasts to a stop), heading unchanged."""
    return np.zeros(v.n), np.zeros(v.n)


INTRA_OPTION: Dict[str, Callable[[OptionView], Tuple[np.ndarray, np.ndarray]]] = {
    "attack": attack, "flank": flank, "avoid": avoid, "retreat": retreat, "guard": guard,
    "tag": tag, "noop": noop}


def option_commands(cfg: CTFConfig, option: np.ndarray, raw_obs: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Options (N,) int (index into OPTIONS) and raw observations (N, obs_dim) of one agent slot
    -> desired speed m/s (N,) and desired relative heading deg (N,) in (−180, 180].

    Each option is worked out only for the rows that chose it.
    """
    option = np.asarray(option)
    raw = np.asarray(raw_obs, dtype=float)
    if raw.ndim != 2 or raw.shape[1] != cfg.obs_dim:
        raise ValueError(f"option_commands: observations of shape {raw.shape}, expected (N, {cfg.obs_dim})")
    if option.shape != (raw.shape[0],) or option.dtype.kind not in "iu":
        raise ValueError(f"option_commands: options must be ({raw.shape[0]},) integers, got "
                         f"{option.dtype} {option.shape}")
    if option.size and (option.min() < 0 or option.max() >= len(OPTIONS)):
        bad = int(option[(option < 0) | (option >= len(OPTIONS))][0])
        raise ValueError(f"option_commands: option index {bad} is not one of 0..{len(OPTIONS) - 1} {OPTIONS}")
    speed, heading = np.zeros(len(raw)), np.zeros(len(raw))
    for k in np.unique(option):
        rows = np.flatnonzero(option == k)
        view = OptionView(cfg, raw if rows.size == len(raw) else raw[rows])
        speed[rows], heading[rows] = INTRA_OPTION[OPTIONS[k]](view)
    return speed, heading


def commands_to_actions(cfg: CTFConfig, speed: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Discretize commands into the paper's 4 actions: stopped -> 16, within ±DEAD_BAND° -> 4
    (forward), else the side of the turn: 1 (+135°, starboard) or 7 (−135°, port)."""
    turn = np.where(heading > 0, TURN_STARBOARD, TURN_PORT)
    act = np.where(np.abs(heading) <= DEAD_BAND, FORWARD, turn)
    return np.where(speed <= 0.05 * cfg.max_speed, NOOP_ACTION, act).astype(np.intp)


def option_actions(cfg: CTFConfig, option: np.ndarray, raw_obs: np.ndarray) -> np.ndarray:
    """(N,) ACTION_MAP index in {16, 4, 1, 7} each row's option executes (see `commands_to_actions`)."""
    return commands_to_actions(cfg, *option_commands(cfg, option, raw_obs))
