"""Render and start a Heron or shoreside mission with the launch conventions of field.md A.3.2/A.3.4.

The tables are the charles-2025 ``launch_vehicle.sh`` ones: role -> MOOS port and pShare port
(red_one 9011/9311 ... blue_three 9017/9317), boat -> ``192.168.N.100`` backseat and ``192.168.N.1``
frontseat (abe 14 ... pip 23); the shore's pShare listens on 9300. Every game variable uses the role
(``Community = <role>``); the boat name only reaches IPs and log names (``LOG_<BOAT>_<ROLE>_...``).
On a boat a shore IP is always required (the script's ``localhost`` default silently isolates a boat);
with ``--sim`` every address defaults to this host, so one machine can host a whole game. A time
warp other than 1 is refused without ``--sim``.
"""
import os
import re
from typing import Dict, List, NamedTuple, Optional

from moos_missions.moos.nsplug import render

from moos_missions.missions.field import FIELDS, Field, return_point, start_poses, team_of
from moos_missions.missions.gamevars import format_pts
from splash.ctf.policy import spec_file, with_file

from .realmoos import locate

TEMPLATES = os.path.join(os.path.dirname(os.path.dirname(__file__)), "missions", "templates")
BOATS = {"abe": 14, "ben": 15, "cal": 16, "deb": 17, "eve": 18, "fin": 19, "max": 20, "ned": 21,
         "oak": 22, "pip": 23}
ROLES = {"red_one": 9011, "red_two": 9012, "red_three": 9013,
         "blue_one": 9015, "blue_two": 9016, "blue_three": 9017}
SHORE_MOOS_PORT = 9000
SHORE_PSHARE_PORT = 9300
LOOPBACK = "localhost"    # a one-machine simulation: every community on this host
_MODE_ACTION = re.compile(r"^\s*ACTION\s*=\s*(\S+)\s*$")


class LaunchError(ValueError):
    """A launch request that breaks the conventions; says which option."""


class Rendered(NamedTuple):
    files: Dict[str, str]   # written path -> what it is
    command: List[str]      # what would be started
    macros: Dict[str, str]


def _check_ip(ip: str, what: str) -> str:
    parts = ip.split(".")
    if ip != "localhost" and (len(parts) != 4 or not all(p.isdigit() and 0 <= int(p) <= 255 for p in parts)):
        raise LaunchError("%s %r is not an IPv4 address" % (what, ip))
    return ip


def _field(field_name: str) -> Field:
    if field_name not in FIELDS:
        raise LaunchError("--field %s is not one of %s" % (field_name, ", ".join(FIELDS)))
    return FIELDS[field_name]()


def _field_macros(field_name: str) -> Dict[str, str]:
    fld = _field(field_name)
    return {"RED_ZONE": format_pts(fld.red_zone), "BLUE_ZONE": format_pts(fld.blue_zone),
            "RED_FLAG": "x=%g,y=%g" % fld.red_flag, "BLUE_FLAG": "x=%g,y=%g" % fld.blue_flag,
            "REGION": format_pts([(round(x, 2), round(y, 2)) for x, y in fld.region()]), "FIELD": field_name}


def check_warp(warp: float, sim: bool) -> None:
    if warp <= 0:
        raise LaunchError("--warp %g must be positive" % warp)
    if warp != 1 and not sim:
        raise LaunchError("--warp %g without --sim: a real boat runs at time warp 1 (field.md A.6.3 item 9)" % warp)


def engine_for(engine: Optional[str]) -> str:
    """``pantler`` when MOOS-IvP is on PATH or under REAL_MOOS (or asked for), else ``python``."""
    found = locate().which("pAntler") is not None
    if engine is None:
        return "pantler" if found else "python"
    if engine == "pantler" and not found:
        raise LaunchError("--engine pantler: pAntler is not on PATH nor under REAL_MOOS (install MOOS-IvP "
                          "or use --engine python)")
    return engine


def bhv_actions(text: str) -> List[str]:
    """The ACTION values whose modes a rendered .bhv defines (``ACTION = X`` inside ``set MODE``)."""
    actions, in_mode = [], False
    for line in text.splitlines():
        stripped = line.split("//")[0].strip()
        if stripped.startswith("set MODE"):
            in_mode = True
        elif in_mode and stripped.startswith("}"):
            in_mode = False
        elif in_mode:
            found = _MODE_ACTION.match(stripped)
            if found:
                actions.append(found.group(1))
    return actions


def policy_path(policy: str) -> str:
    """A spec naming a runtime file that exists here (``file.npz``, ``bc:file.npz``, ``policy:file``)
    with the path made absolute: pAntler may start pSplashAgent in another directory."""
    path = spec_file(policy)
    if not path or not os.path.exists(path) or os.path.isabs(path):
        return policy
    return os.path.abspath(path) if path == policy.strip() else with_file(policy, os.path.abspath(path))


def render_vehicle(outdir: str, boat: str, role: str, shore: Optional[str], policy: str, sim: bool = False,
                   warp: float = 1.0, field_name: str = "charles-2025", lat_origin: float = 42.358436,
                   long_origin: float = -71.087448, logpath: str = "./logs", start: Optional[str] = None,
                   players: str = "blue_one,blue_two,red_one,red_two", nostarve: float = 2.0,
                   policy_timeout: float = 3.0, safe_action: str = "DEFEND_E", ip: Optional[str] = None,
                   behavior_dirs: Optional[str] = None, return_pos: Optional[str] = None,
                   profile: Optional[str] = None, seed: Optional[int] = None, player: bool = True,
                   port: Optional[int] = None, pshare_port: Optional[int] = None,
                   shore_pshare: int = SHORE_PSHARE_PORT) -> Rendered:
    """Write ``targ_<role>.moos`` and ``targ_<role>.bhv`` into ``outdir``.

    On a boat the IPs are the boat's (``192.168.N.100``) and a shore IP is required; with ``sim``
    they default to this host (``localhost``), so every community of a game can share one machine.
    The start pose is the simulator's fixed start for the role on this field unless ``start`` is
    given; RETURN brings the boat to :func:`return_point` unless ``return_pos`` is given.
    ``behavior_dirs`` (else the located stack's, see :mod:`.realmoos`) is rendered into the helm.
    """
    boat, role = boat.lower(), role.lower()
    if boat not in BOATS:
        raise LaunchError("--boat %s is not one of %s" % (boat, ", ".join(BOATS)))
    if role not in ROLES:
        raise LaunchError("--role %s is not one of %s" % (role, ", ".join(ROLES)))
    if not shore:
        if not sim:
            raise LaunchError("--shore is required: the shoreside's IP (the vehicles must always be given one)")
        shore = LOOPBACK
    check_warp(warp, sim)
    roles = [p.strip().lower() for p in players.split(",") if p.strip()]
    if role not in roles:
        raise LaunchError("--role %s is not among --players %s" % (role, players))
    n = BOATS[boat]
    team = team_of(role)
    fld = _field(field_name)
    if start is None:
        try:
            x, y, h = start_poses(fld, roles)[role]
        except ValueError as exc:
            raise LaunchError("--players %s: %s" % (players, exc)) from None
        start = "x=%.2f,y=%.2f,heading=%.1f" % (x, y, h)
    if return_pos is None:
        return_pos = "x=%.2f,y=%.2f" % return_point(fld, role)
    own_ip = _check_ip(ip, "--ip") if ip else (LOOPBACK if sim else "192.168.%d.100" % n)
    vport = ROLES[role] if port is None else int(port)
    macros = dict(_field_macros(field_name), VNAME=boat, RNAME=role, VTEAM=team, VPORT=str(vport),
                  PSHARE_PORT=str(vport + 300 if pshare_port is None else pshare_port), IP_ADDR=own_ip,
                  FSEAT_IP="192.168.%d.1" % n, SHORE_IP=_check_ip(shore, "--shore"),
                  SHORE_PSHARE=str(shore_pshare), WARP="%g" % warp,
                  LAT_ORIGIN="%.6f" % lat_origin, LONG_ORIGIN="%.6f" % long_origin, LOGPATH=logpath,
                  POLICY=policy_path(policy), PLAYERS=",".join(roles), START_POS=start, START_ACTION="CONTROL",
                  NOSTARVE="%g" % nostarve, POLICY_TIMEOUT="%g" % policy_timeout, SAFE_ACTION=safe_action,
                  CFT="x=%g,y=%g" % fld.flag_home(team), RETURN_POS=return_pos)
    dirs = behavior_dirs or ":".join(locate().behavior_dirs)
    if dirs:
        macros["BEHAVIOR_DIRS"] = dirs
    if sim:
        macros["SIM"] = "yes"
    if player:
        macros["PLAYER"] = "yes"
    if profile:
        macros["PROFILE"] = profile
    if seed is not None:
        macros["SEED"] = str(int(seed))
    texts = {dest: render(os.path.join(TEMPLATES, src), macros, strict=True).text
             for src, dest in (("meta_vehicle.moos", "targ_%s.moos" % role), ("meta_vehicle.bhv", "targ_%s.bhv" % role))}
    modes = bhv_actions(texts["targ_%s.bhv" % role])
    if safe_action not in modes:
        raise LaunchError("--safe-action %s: targ_%s.bhv defines no mode for it; its ACTIONs are %s"
                          % (safe_action, role, ", ".join(modes)))
    os.makedirs(outdir, exist_ok=True)
    files = {}
    for dest, text in texts.items():
        path = os.path.join(outdir, dest)
        with open(path, "w") as f:
            f.write(text)
        files[path] = "meta_vehicle" + os.path.splitext(dest)[1]
    moos = os.path.join(outdir, "targ_%s.moos" % role)
    return Rendered(files, ["pAntler", moos], macros)


def render_shoreside(outdir: str, ip: Optional[str], warp: float = 1.0, sim: bool = False,
                     field_name: str = "charles-2025", lat_origin: float = 42.358436,
                     long_origin: float = -71.087448, logpath: str = "./logs", tag_interval: float = 30.0) -> Rendered:
    """Write ``targ_shoreside.moos`` into ``outdir`` (``ip`` defaults to this host with ``sim``)."""
    check_warp(warp, sim)
    if not ip:
        if not sim:
            raise LaunchError("--ip is required: the shoreside's own IP, where the boats' pShare reaches it")
        ip = LOOPBACK
    macros = dict(_field_macros(field_name), SHORE_IP=_check_ip(ip, "--ip"), WARP="%g" % warp,
                  LAT_ORIGIN="%.6f" % lat_origin, LONG_ORIGIN="%.6f" % long_origin, LOGPATH=logpath,
                  TAG_INTERVAL="%g" % tag_interval)
    os.makedirs(outdir, exist_ok=True)
    path = os.path.join(outdir, "targ_shoreside.moos")
    with open(path, "w") as f:
        f.write(render(os.path.join(TEMPLATES, "meta_shoreside.moos"), macros, strict=True).text)
    return Rendered({path: "meta_shoreside.moos"}, ["pAntler", path], macros)


def render_python(outdir: str, community: str, macros: Dict[str, str], players: str, policy: str,
                  seed: int = 0) -> Rendered:
    """The same launch run by our Python community: the simulated-game mission of that role (or the
    shoreside), on the conventional ports, talking to the shore's MOOSDB at ``SHORE_IP:9000``."""
    from moos_missions.missions.game import TEMPLATES as SIM_TEMPLATES
    host = macros["SHORE_IP"] if community == "shoreside" else macros["IP_ADDR"]
    m = dict(macros, HOST="127.0.0.1" if host == "localhost" else host,
             LOGDIR=os.path.abspath(macros.get("LOGPATH", "./logs")), SHORE_PORT=str(SHORE_MOOS_PORT),
             PLAYER="pSplashAgent", POLICY=policy, PLAYERS=players, SEED=str(seed), DEPLOY_AT="5",
             GAME_TIME="0", NODES=str(len(players.split(","))))
    if community == "shoreside":
        src, dest = "sim_shoreside.moos", "targ_shoreside.python.moos"
        m.setdefault("TAG_INTERVAL", "30")
    else:
        src, dest = "sim_vehicle.moos", "targ_%s.python.moos" % community
        fld = FIELDS[m["FIELD"]]()
        team = team_of(community)
        m.update(CFXT="x=%g,y=%g" % fld.flag_home("red" if team == "blue" else "blue"))
    path = os.path.join(outdir, dest)
    os.makedirs(outdir, exist_ok=True)
    with open(path, "w") as f:
        f.write(render(os.path.join(SIM_TEMPLATES, src), m, strict=True).text)
    return Rendered({path: src}, ["(python community)", path], m)
