"""pSplashAgent: a SPLASH (or any simulator) policy driving one vehicle of an Aquaticus game, safely.

Every AppTick it observes (the game inputs, through GameTracker, into the simulator's own
observation in the mission's field frame), decides (the policy of the one ``make_policy`` spec:
an options policy picks an option whose intra-option policy gives speed and relative heading; a
heuristic gives its command directly), and acts the way Aquaticus missions expect (field.md A.2):

* ``helm`` mode (default): ``ACTION=CONTROL``, ``RLA_SPEED``, ``RLA_HEADING`` (compass [0, 360)),
  ``RLA_ACTION_COUNT`` for BHV_RLAgent, so the helm and its safety behaviours stay in charge;
* ``direct`` mode: ``DESIRED_SPEED``/``DESIRED_HEADING`` and no ACTION/RLA_*, for bench rigs
  with no helm only (a simulator bench): on a boat it would fight the helm and bypass its safety
  behaviours (field.md A.2.2).

Like the pyquaticus bridge it asks for the flag near the enemy flag (``FLAG_GRAB_REQUEST``) and
drives a flag carrier that is back on its own side straight home. It also posts ``SPLASH_OPTION``,
``POLICY_HEARTBEAT``, ``POLICY_STATUS`` and the model hash (``POLICY_MODEL``, once at start), and
with ``reward = FILE`` the learned reward of the current state (``SPLASH_REWARD``: the mean over
the team's players, as the reward tools score a team's trajectory).

Safety (field.md A.6.3): commands are clamped (speed [0, max], heading [0, 360)) and a NaN/inf
becomes the safe command, logged; nothing is commanded before every required input is fresh; when
NAV_* or a player's report goes stale the app stops acting and posts the safe command; on
SIGINT/SIGTERM, an exception, a lost MOOSDB connection or ktm it posts the safe command once and
exits; it never writes DEPLOY, MOOS_MANUAL_OVERRIDE or the driver's variables (DESIRED_* only in
direct mode); one malformed or unexpected message never costs the rest of its mail. Opt-in
(``boundary_margin``): near the field's edge it hands the boat to a MOOS mode rather than fight
OpRegionRecover, and takes it back further in.
"""
import logging
import math
import time
from collections import Counter, deque
from typing import Any, Deque, List, NamedTuple, Optional, Tuple

import numpy as np

from splash.ctf.actions import action_map, actions_to_commands
from splash.ctf.policy import make_policy

from ..missions.field import FIELDS, Field, FieldError
from ..missions.tracker import GameTracker
from ..moos.app import MOOSApp, Setting, Var, mail_value
from ..moos.moostime import stale_limit

log = logging.getLogger(__name__)

HELM_MAX_SPEED = 2.5          # the Aquaticus helm's speed domain (speed:0:2.5:26)
MODES = ("helm", "direct")
# never written, whatever the mode: the human's switches and the driver's inputs (field.md A.6.3 2)
NEVER_WRITTEN = frozenset({"DEPLOY", "DEPLOY_ALL", "MOOS_MANUAL_OVERRIDE", "MOOS_MANUAL_OVERIDE",
                           "RETURN", "IVPHELM_ALLSTOP", "DESIRED_THRUST", "DESIRED_RUDDER",
                           "REQ_THRUSTER_L", "REQ_THRUSTER_R", "DESIRED_THRUST_L", "DESIRED_THRUST_R"})
COMMAND_VARS = {"helm": ("ACTION", "RLA_SPEED", "RLA_HEADING", "RLA_ACTION_COUNT"),
                "direct": ("DESIRED_SPEED", "DESIRED_HEADING")}
REPORT_VARS = ("FLAG_GRAB_REQUEST", "SPLASH_OPTION", "POLICY_HEARTBEAT", "POLICY_STATUS",
               "POLICY_MODEL", "SPLASH_REWARD", "POLICY_EVENT")
STATUS_PERIOD = 1.0           # MOOS s between POLICY_STATUS posts while nothing changes
GRAB_PERIOD = 1.0             # MOOS s between two FLAG_GRAB_REQUESTs
BOUNDARY_HYSTERESIS = 2.0     # m further in than boundary_margin before the policy drives again
LATENCY_SAMPLES = 100000


class Command(NamedTuple):
    speed: float      # m/s
    heading: float    # compass deg in [0, 360)


def clamp_command(speed: float, heading: float, max_speed: float) -> Tuple[Optional[Command], str]:
    """A command made safe to post: speed clipped to [0, max_speed], heading wrapped to [0, 360).

    Returns (None, why) for a NaN or infinite input, which must be replaced by the safe command.
    """
    try:
        speed, heading = float(speed), float(heading)
    except (TypeError, ValueError):
        return None, "non-numeric command (%r, %r)" % (speed, heading)
    if not (math.isfinite(speed) and math.isfinite(heading)):
        return None, "non-finite command (speed %r, heading %r)" % (speed, heading)
    wrapped = heading % 360.0
    return Command(min(max(speed, 0.0), max_speed), 0.0 if wrapped >= 360.0 else wrapped), ""


def compass_to(x: float, y: float, tx: float, ty: float) -> float:
    """Compass bearing (deg, [0, 360)) from (x, y) to (tx, ty) in MOOS local coordinates."""
    return math.degrees(math.atan2(tx - x, ty - y)) % 360.0


class SplashAgent(MOOSApp):
    """The backseat policy app; see the module docstring."""

    app_name = "pSplashAgent"
    summary = ("Drive one vehicle of an Aquaticus capture-the-flag game with a SPLASH or simulator "
               "policy (helm mode: ACTION/RLA_* for BHV_RLAgent), with staleness and fail-safe checks.")
    default_app_tick = 10
    settings = (
        Setting("vname", "blue_one", "this vehicle's role name (default: the mission's Community)"),
        Setting("boat", "abe", "(optional) the boat's own name, for the log (roles name the game variables)"),
        Setting("players", "blue_one,blue_two,red_one,red_two", "every player's role name; team size from it"),
        Setting("policy", "heuristic:hard", "a make_policy spec: heuristic|attacker|defender:easy|medium|hard, "
                                            "option:<name>, demonstrator, noop, random, or a runtime policy "
                                            "file (BC or RL): its path, policy:<file>, bc:<file>"),
        Setting("policy_sha256", "<sha256 of the policy file>", "(optional) the policy runtime file's SHA-256"),
        Setting("reward", "reward.npz", "(optional) a reward runtime file: post SPLASH_REWARD of the state"),
        Setting("seed", "0", "seed of a stochastic policy"),
        Setting("profile", "splash2024", "simulator profile of the policy (action speeds): splash2024|heron"),
        Setting("tag_cooldown", "30", "the policy's tagging cooldown (s; the observation's scale)"),
        Setting("max_score", "10", "the policy's score cap (the observation's scale)"),
        Setting("field", "popolopen", "field preset (%s), or red_zone/blue_zone/red_flag/blue_flag, or "
                                      "field_nw/field_ang[/field_north]" % "|".join(FIELDS)),
        Setting("red_zone", "pts={80,0:80,80:160,80:160,0}", "(instead of field) red half, MOOS x,y"),
        Setting("blue_zone", "pts={0,0:0,80:80,80:80,0}", "(instead of field) blue half"),
        Setting("red_flag", "x=140,y=40", "(instead of field) red flag home"),
        Setting("blue_flag", "x=20,y=40", "(instead of field) blue flag home"),
        Setting("field_nw", "60,10", "(instead of field) genop NW corner"),
        Setting("field_ang", "245", "(with field_nw) genop width direction, compass deg"),
        Setting("field_north", "red", "(with field_nw) team of the NW end"),
        Setting("field_width", "160", "(with field_nw) field length, m"),
        Setting("field_depth", "80", "(with field_nw) field depth, m"),
        Setting("mode", "helm", "helm (ACTION=CONTROL + RLA_*) or direct (DESIRED_*: bench rigs with no helm)"),
        Setting("max_speed", "2.0", "speed cap of every command, m/s (at most the helm's 2.5)"),
        Setting("safe_speed", "0", "speed of the safe command, m/s"),
        Setting("safe_action", "CONTROL", "ACTION posted with the safe command in helm mode (or a MOOS mode, "
                                          "e.g. DEFEND_E, to hand the boat to the helm's behaviours)"),
        Setting("nav_stale", "1.5", "NAV_X/NAV_Y/NAV_HEADING older than this (MOOS s; more at warp > 1) are stale"),
        Setting("report_stale", "3", "a player's NODE_REPORT older than this (MOOS s; more at warp > 1) is stale"),
        Setting("stale_floor", "0.5", "real s: at time warp W no staleness limit is below W x this "
                                      "(a warped simulation's wall-clock jitter)"),
        Setting("tag_min_interval", "30", "the tag manager's tag_min_interval, s (10 on West Point)"),
        Setting("flag_range", "10", "grab / capture range of the flag manager, m"),
        Setting("auto_return", "true", "drive a flag carrier back on its own side straight home"),
        Setting("boundary_margin", "0", "m; > 0: within this of the field edge, hand the boat to the helm "
                                        "(ACTION = boundary_action) until %g m further in; 0: off" % BOUNDARY_HYSTERESIS),
        Setting("boundary_action", "DEFEND_E", "helm mode: the MOOS mode that takes over near the boundary"),
    )
    subscribes = (
        Var("NAV_X, NAV_Y, NAV_HEADING, NAV_SPEED", "own position (m), compass heading, speed"),
        Var("NODE_REPORT_<NAME>", "every other player's node report (from pNodeReportParse)"),
        Var("FLAG_SUMMARY", "flags and their holders (owner=)"),
        Var("TAGGED_VEHICLES", "who is tagged"),
        Var("CANTAG_SUMMARY", "when each vehicle may tag again (newer tag managers)"),
        Var("BLUE_SCORES, RED_SCORES", "captures per team (newer flag managers)"),
        Var("TAGGED, HAS_FLAG, CANTAG", "own game state, qbridged from the shoreside"),
    )
    publishes = (
        Var("ACTION", "helm mode: CONTROL (selects BHV_RLAgent), or safe_action with the safe command"),
        Var("RLA_SPEED", "helm mode: commanded speed, m/s in [0, max_speed]"),
        Var("RLA_HEADING", "helm mode: commanded compass heading, deg in [0, 360)"),
        Var("RLA_ACTION_COUNT", "helm mode: commands posted so far"),
        Var("DESIRED_SPEED, DESIRED_HEADING", "direct mode only (no helm): the command"),
        Var("FLAG_GRAB_REQUEST", "vname=<vname>, near the enemy flag when no teammate holds one"),
        Var("SPLASH_OPTION", "name of the option chosen (options policies; auto_return when taking over)"),
        Var("POLICY_HEARTBEAT", "count, every tick the policy acted on fresh inputs (for pDeadManPost)"),
        Var("POLICY_STATUS", "state, model hash, inference ms, option, age of every input "
                             "(log it explicitly: pLogger's usual *_STATUS omit drops it)"),
        Var("POLICY_MODEL", "spec=..,sha256=..,reward_sha256=..: posted once at start"),
        Var("SPLASH_REWARD", "with reward = FILE: learned reward of the state, mean over the team's players"),
        Var("POLICY_EVENT", "safety interventions: stale inputs, invalid commands, shutdown"),
    )

    @classmethod
    def example(cls, moos_name: Optional[str] = None) -> str:
        """The ProcessConfig block with the optional lines and other field forms commented out."""
        alternatives = {s.name for s in cls.settings if s.description.startswith(("(instead", "(with", "(opt"))}
        lines = super().example(moos_name).split("\n")
        return "\n".join("  // " + line.strip() if line.strip().split(" ")[0] in alternatives else line
                         for line in lines)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._configure()
        self.state = "waiting"        # waiting (never acted) | acting | stale | stopped
        self.failure = ""
        self.last_command: Optional[Command] = None
        self.last_is_safe = True
        self.action_count = 0
        self.heartbeat = 0
        self.option = ""
        self.inference_ms = 0.0
        self.latencies: Deque[float] = deque(maxlen=LATENCY_SAMPLES)      # wall s, mail -> command
        self.decision_cpu: Deque[float] = deque(maxlen=LATENCY_SAMPLES)   # this thread's CPU s for it
        self.bad_mail = 0
        self.ignored: Counter = Counter()
        self.invalid_commands = 0
        self.problems: List[str] = []
        self.reward_value: Optional[float] = None
        self._mail_at: Optional[float] = None
        self._mail_cpu = 0.0
        self._last_grab = -math.inf
        self._last_status = -math.inf
        self._status_state = ""
        self._was_connected = False
        self.handed_back = False      # near the boundary: the helm's boundary_action drives

    # ---- configuration -----------------------------------------------------------------------
    def _configure(self) -> None:
        c = self.config
        where = "%s ProcessConfig %s" % (self.mission.source if self.mission else "defaults", self.moos_name)

        def number(key: str, default: float, low: float = 0.0) -> float:
            value = c.get_float(key, default)
            if not (math.isfinite(value) and value >= low):
                raise ValueError("%s: %s = %s must be a number >= %g" % (where, key, c.get(key), low))
            return value

        self.vname = (c.get("vname") or self.community or "").strip().lower()
        self.boat = (c.get("boat") or "").strip()
        if not self.vname:
            raise ValueError("%s: no vname and no Community: say which vehicle this is" % where)
        players = [p.strip() for p in (c.get("players") or "blue_one,blue_two,red_one,red_two").split(",")
                   if p.strip()]
        self.mode = (c.get("mode") or "helm").strip().lower()
        if self.mode not in MODES:
            raise ValueError("%s: mode = %s is not one of %s" % (where, self.mode, ", ".join(MODES)))
        self.max_speed = min(number("max_speed", 2.0), HELM_MAX_SPEED)
        safe_speed = min(number("safe_speed", 0.0), self.max_speed)
        self.safe_action = (c.get("safe_action") or "CONTROL").strip()
        floor = number("stale_floor", 0.5)                       # real s
        self.nav_stale = stale_limit(number("nav_stale", 1.5), floor, self.time_warp)
        self.report_stale = stale_limit(number("report_stale", 3.0), floor, self.time_warp)
        self.auto_return = c.get_bool("auto_return", True)
        self.boundary_margin = number("boundary_margin", 0.0)
        self.boundary_action = (c.get("boundary_action") or "DEFEND_E").strip()
        if self.boundary_margin > 0 and self.mode != "helm":
            raise ValueError("%s: boundary_margin hands the boat to the helm: helm mode only" % where)
        flag_range = number("flag_range", 10.0)
        field_keys = ("field", "red_zone", "field_nw")
        try:
            if not any(c.get(k) for k in field_keys) and self.mission is not None \
                    and self.mission.has_process_config("uFldTagManager"):
                self.field = Field.from_mission(self.mission)
            else:
                self.field = Field.from_config(c, self.mission.source if self.mission else "")
        except FieldError as exc:
            raise ValueError(str(exc)) from None
        n_blue = sum("blue" in p.lower() for p in players)
        profile = (c.get("profile") or "splash2024").strip()
        tag_cooldown, max_score = number("tag_cooldown", 30.0), int(number("max_score", 10, 1))
        tag_min_interval = number("tag_min_interval", 30.0)
        try:
            self.cfg = self.field.sim_config(team_size=max(n_blue, 1), profile=profile,
                                             tag_cooldown=tag_cooldown, max_score=max_score)
            self.tracker = GameTracker(self.field, self.cfg, self.vname, players,
                                       tag_min_interval=tag_min_interval, flag_range=flag_range)
        except ValueError as exc:
            raise ValueError("%s: %s" % (where, exc)) from None
        self.flag_range = flag_range
        self.spec = (c.get("policy") or "heuristic:hard").strip()
        try:
            self.policy = make_policy(self.spec, self.cfg, self.tracker.slot, 1, int(number("seed", 0)))
        except (ValueError, OSError) as exc:       # RuntimeFileError is a ValueError
            raise ValueError("%s: policy = %s: %s" % (where, self.spec, exc)) from None
        self.policy.reset()
        # vanilla BC holds its network; options-BC's is its option chooser's
        model = getattr(self.policy, "model", None) or getattr(getattr(self.policy, "chooser", None), "model", None)
        self.model_sha = str(getattr(model, "sha256", "") or "none")
        wanted = (c.get("policy_sha256") or "").strip().lower()
        if wanted and wanted != self.model_sha.lower():
            raise ValueError("%s: policy_sha256 = %s but %s has %s" % (where, wanted, self.spec, self.model_sha))
        self.reward_model = self._load_reward(c.get("reward"), where)
        self._table = action_map(self.cfg)
        self.allowed = frozenset(COMMAND_VARS[self.mode] + REPORT_VARS) - NEVER_WRITTEN
        self._safe_command_speed = safe_speed

    def _load_reward(self, path: Optional[str], where: str) -> Any:
        if not path or not path.strip():
            return None
        try:
            from splash.runtime import layout_mismatch, load_model, obs_layout
        except ImportError as exc:
            raise ValueError("%s: reward = %s needs splash.runtime: %s" % (where, path, exc)) from None
        try:
            model = load_model(path.strip(), kind="reward")
        except (ValueError, OSError) as exc:
            raise ValueError("%s: reward = %s: %s" % (where, path, exc)) from None
        problem = layout_mismatch(model.obs_layout, obs_layout(self.cfg), fields=("names", "team_size"))
        if problem:
            raise ValueError("%s: reward = %s: %s" % (where, path, problem))
        return model

    # ---- MOOS hooks --------------------------------------------------------------------------
    def on_connect(self) -> None:
        for name in self.tracker.variables:
            self.register(name)
        self._was_connected = True

    def on_startup(self) -> bool:
        reward_sha = getattr(self.reward_model, "sha256", None)
        self.post("POLICY_MODEL", "spec=%s,sha256=%s%s%s" % (
            self.spec, self.model_sha, ",reward_sha256=%s" % reward_sha if reward_sha else "",
            ",boat=%s" % self.boat if self.boat else ""))
        self.report_event("policy %s (sha256 %s), %s mode, vehicle %s on %s"
                          % (self.spec, self.model_sha[:12], self.mode, self.vname, self.field.name))
        return True

    def on_new_mail(self, mail: List[Any]) -> bool:
        self._mail_at, self._mail_cpu = time.perf_counter(), time.thread_time()
        now = self.moos_time()
        for msg in mail:
            key = msg.key()
            try:
                value = mail_value(msg)
                if not self.tracker.handle(key, value, min(msg.time(), now), msg.source()):
                    self.ignored[key] += 1
            except Exception as exc:  # noqa: BLE001 - one bad message must not cost the rest of the batch
                self.bad_mail += 1
                self.report_run_warning("skipped %s: %s" % (key, exc))
        return True

    def _tick_once(self) -> bool:
        ok = super()._tick_once()
        if self._was_connected and not self.connected and self.state != "stopped":
            self.fail("lost the MOOSDB connection")
        return ok

    def iterate(self) -> bool:
        try:
            self._iterate()
        except Exception as exc:  # noqa: BLE001 - any failure: safe command once, then exit
            log.exception("%s: iterate failed", self.moos_name)
            self.fail("exception: %s: %s" % (type(exc).__name__, exc))
        return True

    def on_shutdown(self) -> None:
        if self.state in ("acting", "stale") and not self.last_is_safe:
            self.post_safe(self.failure or "shutdown")
        if self.state != "stopped":
            self.post("POLICY_EVENT", "stopped: %s" % (self.failure or "shutdown"))
        self.state = "stopped"

    def run(self) -> int:
        code = super().run()
        return 1 if self.failure else code

    # ---- one tick ----------------------------------------------------------------------------
    def _iterate(self) -> None:
        now = self.moos_time()
        started = self._mail_at if self._mail_at is not None else time.perf_counter()
        started_cpu = self._mail_cpu if self._mail_at is not None else time.thread_time()
        self._mail_at = None
        self.problems = self.tracker.problems(now, self.nav_stale, self.report_stale)
        if self.problems:
            if self.state == "acting":
                self.state = "stale"
                self.post_safe("stale inputs: " + ", ".join(self.problems))
            self._post_policy_status(now)
            return
        if self.state == "stale":
            self.report_event("inputs fresh again: acting")
            self.post("POLICY_EVENT", "inputs fresh again")
        self.state = "acting"
        if self._near_boundary():
            self._post_policy_status(now)
            return
        obs = self.tracker.observation(now)
        own = obs[self.tracker.slot][None, :]
        t0 = time.perf_counter()
        out = np.asarray(self.policy.act(own))
        self.inference_ms = 1000.0 * (time.perf_counter() - t0)
        if out.ndim == 2:                              # (1, 2) speed m/s, relative heading deg
            speed, relative = float(out[0, 0]), float(out[0, 1])
        else:                                          # (1,) ACTION_MAP index
            s, r = actions_to_commands(self._table, out.astype(np.intp))
            speed, relative = float(s[0]), float(r[0])
        self.option = self._option_name()
        nav = self.tracker.nav
        heading = nav["NAV_HEADING"] + relative
        me = self.vname
        if self.auto_return and self.tracker.has_flag(me) and obs[self.tracker.slot, 15] > 0.5:
            home = self.field.flag_home(self.tracker.team)
            speed, heading = self.max_speed, compass_to(nav["NAV_X"], nav["NAV_Y"], *home)
            self.option = "auto_return"
        command, why = clamp_command(speed, heading, self.max_speed)
        if command is None:
            self.invalid_commands += 1
            self.post_safe("invalid command replaced by the safe command: " + why)
        else:
            self.send_command(command)
            self._maybe_grab(now)
        self.latencies.append(time.perf_counter() - started)
        self.decision_cpu.append(time.thread_time() - started_cpu)
        if self.option:
            self.post("SPLASH_OPTION", self.option)
        self.heartbeat += 1
        self.post("POLICY_HEARTBEAT", float(self.heartbeat))
        if self.reward_model is not None:
            team = obs[self.cfg.team_of == self.cfg.team_of[self.tracker.slot]]
            value = float(np.mean(self.reward_model.forward(self.reward_model.normalize(team))))
            if math.isfinite(value):
                self.reward_value = value
                self.post("SPLASH_REWARD", value)
            else:
                self.report_run_warning("reward network gave %r: not posted" % value)
        self._post_policy_status(now)

    def _near_boundary(self) -> bool:
        """Geofence awareness (field.md A.6.3 6): near the edge, hand the boat to a MOOS mode instead
        of fighting OpRegionRecover; take it back 2 m further in. Every change is a POLICY_EVENT."""
        if self.boundary_margin <= 0:
            return False
        nav = self.tracker.nav
        inside = float(self.field.boundary_distance(nav["NAV_X"], nav["NAV_Y"]))
        if not self.handed_back and inside < self.boundary_margin:
            self.handed_back = True
            self.post("ACTION", self.boundary_action)
            self.last_is_safe = True          # the helm's mode drives: nothing of ours to undo
            self.post("POLICY_EVENT", "handed to %s: %.1f m from the boundary" % (self.boundary_action, inside))
            self.report_event("near the boundary: ACTION=%s" % self.boundary_action)
        elif self.handed_back and inside >= self.boundary_margin + BOUNDARY_HYSTERESIS:
            self.handed_back = False
            self.post("POLICY_EVENT", "back in the field (%.1f m from the boundary): policy drives" % inside)
            self.report_event("back in the field: policy drives")
        if self.handed_back:
            self.heartbeat += 1               # alive, deliberately not commanding
            self.post("POLICY_HEARTBEAT", float(self.heartbeat))
        return self.handed_back

    def _option_name(self) -> str:
        last = getattr(self.policy, "last_option", None)
        if last is None:
            return ""
        index = int(np.asarray(last).ravel()[0])
        try:
            from splash.options import OPTIONS
            return OPTIONS[index] if 0 <= index < len(OPTIONS) else str(index)
        except ImportError:
            return str(index)

    def _maybe_grab(self, now: float) -> None:
        """FLAG_GRAB_REQUEST as the bridge sends it: near the enemy flag home, untagged, no flag on
        the team; at most once per GRAB_PERIOD."""
        t = self.tracker
        if t.is_tagged(self.vname) or t.has_flag(self.vname) or t.teammate_has_flag():
            return
        enemy = "red" if t.team == "blue" else "blue"
        fx, fy = self.field.flag_home(enemy)
        if math.hypot(t.nav["NAV_X"] - fx, t.nav["NAV_Y"] - fy) < self.flag_range and \
                now - self._last_grab >= GRAB_PERIOD:
            self._last_grab = now
            self.post("FLAG_GRAB_REQUEST", "vname=" + self.vname)

    # ---- publishing --------------------------------------------------------------------------
    def post(self, name: str, value: Any) -> bool:
        """notify() restricted to what this app may write (never DEPLOY, overrides, driver vars)."""
        if name not in self.allowed:
            raise RuntimeError("%s may not write %s" % (self.app_name, name))
        return self.notify(name, value)

    def send_command(self, command: Command, action: str = "CONTROL") -> None:
        if self.mode == "helm":
            self.action_count += 1
            self.post("ACTION", action)
            self.post("RLA_SPEED", command.speed)
            self.post("RLA_HEADING", command.heading)
            self.post("RLA_ACTION_COUNT", float(self.action_count))
        else:
            self.post("DESIRED_SPEED", command.speed)
            self.post("DESIRED_HEADING", command.heading)
        self.last_command = command
        self.last_is_safe = False

    def safe_command(self) -> Command:
        heading = self.tracker.nav.get("NAV_HEADING", 0.0)
        if self.last_command is not None:
            heading = self.last_command.heading
        command, _ = clamp_command(self._safe_command_speed, heading, self.max_speed)
        return command if command is not None else Command(self._safe_command_speed, 0.0)

    def post_safe(self, why: str) -> None:
        """The safe command, once per intervention, logged as POLICY_EVENT and an appcast event."""
        self.send_command(self.safe_command(), action=self.safe_action or "CONTROL")
        self.last_is_safe = True
        self.handed_back = False      # the safe command took the boat back from any MOOS mode
        self.post("POLICY_EVENT", "safe command: " + why)
        self.report_event("safe command: " + why)
        log.warning("%s: safe command: %s", self.moos_name, why)

    def fail(self, why: str) -> None:
        """Post the safe command once (if a command is out) and ask the app to exit."""
        if self.failure:
            return
        self.failure = why
        self.report_run_warning(why)
        if self.state in ("acting", "stale") and not self.last_is_safe:
            self.post_safe(why)
        self.post("POLICY_EVENT", "stopped: " + why)
        self.state = "stopped"
        self.stop()

    # ---- reports -----------------------------------------------------------------------------
    def latency_percentiles(self) -> Tuple[float, float]:
        """(p50, p99) decision latency in ms, mail taken to command posted."""
        if not self.latencies:
            return math.nan, math.nan
        p50, p99 = np.percentile(np.asarray(self.latencies) * 1000.0, [50, 99])
        return float(p50), float(p99)

    def status_fields(self, now: float) -> List[Tuple[str, str]]:
        cmd = self.last_command
        ages = self.tracker.ages(now)
        fields = [("state", self.state), ("policy", self.spec), ("sha256", self.model_sha[:16]),
                  ("mode", self.mode), ("option", self.option or "-"), ("infer_ms", "%.3f" % self.inference_ms),
                  ("speed", "%.2f" % cmd.speed if cmd else "-"), ("heading", "%.1f" % cmd.heading if cmd else "-"),
                  ("count", str(self.action_count)), ("bad_mail", str(self.bad_mail))]
        fields += [("age_" + name, "%.2f" % age if math.isfinite(age) else "never")
                   for name, age in sorted(ages.items())]
        return fields

    def _post_policy_status(self, now: float) -> None:
        if now - self._last_status >= STATUS_PERIOD or self.state != self._status_state:
            self._last_status, self._status_state = now, self.state
            self.post("POLICY_STATUS", ",".join("%s=%s" % kv for kv in self.status_fields(now)))

    def build_report(self) -> str:
        now = self.moos_time()
        p50, p99 = self.latency_percentiles()
        lines = ["vehicle %s (%s), field %s, %s mode" % (self.vname, self.tracker.team, self.field.name, self.mode),
                 "policy  %s  sha256 %s" % (self.spec, self.model_sha[:16]),
                 "state   %s%s" % (self.state, ": " + ", ".join(self.problems) if self.problems else ""),
                 "option  %s   inference %.2f ms   decision p50 %.2f / p99 %.2f ms" % (
                     self.option or "-", self.inference_ms, p50, p99)]
        if self.last_command is not None:
            lines.append("command speed %.2f heading %.1f (%d posted%s)" % (
                self.last_command.speed, self.last_command.heading, self.action_count,
                ", safe" if self.last_is_safe else ""))
        if self.reward_value is not None:
            lines.append("reward  %.4f" % self.reward_value)
        lines += ["", "input                     age (s)"]
        for name, age in sorted(self.tracker.ages(now).items()):
            lines.append("%-25s %s" % (name, "%.2f" % age if math.isfinite(age) else "never"))
        lines.append("")
        lines.append("bad messages %d, invalid commands %d, other mail %d" % (
            self.bad_mail, self.invalid_commands, sum(self.ignored.values())))
        return "\n".join(lines)


def main() -> None:
    """Console script ``pSplashAgent`` (as pAntler launches it: MISSION [MOOSNAME])."""
    SplashAgent.main()


if __name__ == "__main__":
    main()
