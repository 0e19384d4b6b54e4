"""The game as one vehicle sees it: MOOS mail in, the simulator's observation out.

:class:`GameTracker` keeps the latest of every game input a backseat app receives (NAV_*, the other
players' NODE_REPORT_<NAME>, FLAG_SUMMARY, TAGGED_VEHICLES, CANTAG_SUMMARY, BLUE_/RED_SCORES and
the vehicle's own TAGGED, HAS_FLAG, CANTAG) with the MOOS time it was posted, says which required
inputs are missing or stale, and builds the game state in the field frame for
:meth:`Field.observe`. It handles both game-manager generations (data/real_ctf_game/README.md):

* tagged: TAGGED_VEHICLES for everyone; the vehicle's own TAGGED from the tag manager (not the one
  its helm also writes) wins for itself when newer; before any TAGGED_VEHICLES, a report's MODE
  ``...:TAGGED``.
* has_flag: FLAG_SUMMARY ``owner=`` for everyone; the own HAS_FLAG when newer.
* cooldown: CANTAG_SUMMARY (newer managers) for everyone; otherwise the own CANTAG (false from the
  moment it is posted until true), others ready. The tag manager's ``tag_min_interval`` is scaled
  onto the observation's cooldown range (see gamevars.cooldown_from_cantag).
* captures: BLUE_SCORES/RED_SCORES when posted; otherwise counted from FLAG_SUMMARY: a flag whose
  holder lets go while within the capture range of its own flag home was scored (a tag happens in
  the other half, far from there).
"""
import math
from typing import Dict, List, Optional, Sequence, Set, Tuple

import numpy as np

from splash.ctf.config import CTFConfig

from . import gamevars as gv
from .field import Field, Player, slot_order, team_of

NAV_VARS = ("NAV_X", "NAV_Y", "NAV_HEADING")
CAPTURE_MARGIN = 5.0    # m beyond the flag range within which letting go of a flag counts as a capture


class GameTracker:
    """Latest game inputs of vehicle ``me`` among ``players``; see the module docstring."""

    def __init__(self, field: Field, cfg: CTFConfig, me: str, players: Sequence[str],
                 tag_min_interval: float = 30.0, flag_range: float = 10.0) -> None:
        self.field, self.cfg = field, cfg
        self.names = slot_order(players)
        self.me = me.lower()
        if self.me not in self.names:
            raise ValueError("vehicle %r is not one of the players %s" % (me, ", ".join(self.names)))
        teams = [team_of(n) for n in self.names]
        if teams.count("blue") != cfg.team_size or teams.count("red") != cfg.team_size:
            raise ValueError("players %s: expected %d blue and %d red"
                             % (", ".join(self.names), cfg.team_size, cfg.team_size))
        self.slot = self.names.index(self.me)
        self.team = team_of(self.me)
        self.others = [n for n in self.names if n != self.me]
        self.tag_min_interval = float(tag_min_interval)
        self.flag_range = float(flag_range)
        self._report_vars = {"NODE_REPORT_" + n.upper(): n for n in self.others}
        self.posted: Dict[str, float] = {}                # input name -> MOOS time of its latest post
        self.nav: Dict[str, float] = {}
        self.reports: Dict[str, gv.NodeReport] = {}
        self.tagged_vehicles: Optional[Set[str]] = None
        self.holders: Dict[str, str] = {}                 # holder -> label of the flag held
        self.cantag_times: Optional[Dict[str, float]] = None
        self.scores: Dict[str, Optional[float]] = {"blue": None, "red": None}
        self.counted: Dict[str, int] = {"blue": 0, "red": 0}
        self._own_tagged: Optional[Tuple[bool, float]] = None
        self._tv_time = -math.inf
        self._own_flag: Optional[Tuple[bool, float]] = None
        self._fs_time = -math.inf
        self._cantag_false_since: Optional[float] = None

    # ---- mail --------------------------------------------------------------------------------
    @property
    def variables(self) -> List[str]:
        """Every variable the tracker reads (what to register for)."""
        return (list(NAV_VARS) + ["NAV_SPEED"] + list(self._report_vars) +
                ["FLAG_SUMMARY", "TAGGED_VEHICLES", "CANTAG_SUMMARY", "BLUE_SCORES", "RED_SCORES",
                 "TAGGED", "HAS_FLAG", "CANTAG"])

    def required(self) -> List[str]:
        """Inputs that must have arrived (and, but for FLAG_SUMMARY, be fresh) before acting."""
        return list(NAV_VARS) + list(self._report_vars) + ["FLAG_SUMMARY"]

    def handle(self, key: str, value: object, when: float, source: str = "") -> bool:
        """Take one message (posted at MOOS time ``when`` by app ``source``); False if not a game input.

        A malformed value raises gamevars.GameVarError and changes nothing. TAGGED written by the
        vehicle's own helm (its endflags, e.g. ``waypt_grab``'s TAGGED=true after a grab request) is
        the helm's bookkeeping, not the tag manager's verdict, and is not taken.
        """
        if key == "TAGGED" and source.startswith("pHelmIvP"):
            return False
        if key in NAV_VARS or key == "NAV_SPEED":
            self.nav[key] = gv.parse_number(value, key)
        elif key in self._report_vars:
            report = gv.parse_node_report(str(value), key)
            if report.name != self._report_vars[key]:
                raise gv.GameVarError(key, "NAME=%s is not %s" % (report.name, self._report_vars[key]))
            self.reports[report.name] = report
        elif key == "FLAG_SUMMARY":
            self._flags(gv.parse_flag_summary(str(value), key))
            self._fs_time = when
        elif key == "TAGGED_VEHICLES":
            self.tagged_vehicles = set(gv.parse_names(str(value), key))
            self._tv_time = when
        elif key == "CANTAG_SUMMARY":
            self.cantag_times = gv.parse_cantag_summary(str(value), key)
        elif key in ("BLUE_SCORES", "RED_SCORES"):
            self.scores[key.split("_")[0].lower()] = gv.parse_number(value, key)
        elif key == "TAGGED":
            self._own_tagged = (gv.parse_bool(value, key), when)
        elif key == "HAS_FLAG":
            self._own_flag = (gv.parse_bool(value, key), when)
        elif key == "CANTAG":
            can = gv.parse_bool(value, key)
            if not can and self._cantag_false_since is None:
                self._cantag_false_since = when
            elif can:
                self._cantag_false_since = None
        else:
            return False
        self.posted[key] = when
        return True

    def _flags(self, flags: List[gv.FlagSpec]) -> None:
        holders = gv.flag_holders(flags)
        for holder, label in self.holders.items():
            if holders.get(holder) != label and holder in self.names:
                pos = self._position(holder)
                home = self.field.flag_home(team_of(holder))
                if pos is not None and math.hypot(pos[0] - home[0], pos[1] - home[1]) \
                        <= self.flag_range + CAPTURE_MARGIN:
                    self.counted[team_of(holder)] += 1
        self.holders = holders

    # ---- state -------------------------------------------------------------------------------
    def ages(self, now: float) -> Dict[str, float]:
        """Age (MOOS s) of every required input and of every other input seen (inf: never)."""
        ages = {name: math.inf for name in self.required()}
        ages.update({name: max(0.0, now - t) for name, t in self.posted.items()})
        return ages

    def problems(self, now: float, nav_limit: float, report_limit: float) -> List[str]:
        """Required inputs missing or older than their limit, as ``NAME (age s)``; [] = all fresh."""
        bad = []
        ages = self.ages(now)
        for name in self.required():
            age = ages[name]
            limit = math.inf if name == "FLAG_SUMMARY" else nav_limit if name in NAV_VARS else report_limit
            if not math.isfinite(age):
                bad.append("%s (never)" % name)
            elif age > limit:
                bad.append("%s (%.1f s)" % (name, age))
        return bad

    def _position(self, name: str) -> Optional[Tuple[float, float]]:
        if name == self.me:
            return (self.nav["NAV_X"], self.nav["NAV_Y"]) if "NAV_X" in self.nav and "NAV_Y" in self.nav else None
        report = self.reports.get(name)
        return (report.x, report.y) if report is not None else None

    def is_tagged(self, name: str) -> bool:
        if name == self.me and self._own_tagged is not None and self._own_tagged[1] >= self._tv_time:
            return self._own_tagged[0]
        if self.tagged_vehicles is not None:
            return name in self.tagged_vehicles
        report = self.reports.get(name)
        return bool(report is not None and report.tagged)

    def has_flag(self, name: str) -> bool:
        if name == self.me and self._own_flag is not None and self._own_flag[1] >= self._fs_time:
            return self._own_flag[0]
        return name in self.holders

    def _cooldown(self, name: str, now: float) -> float:
        full = self.cfg.tag_cooldown
        if self.cantag_times is not None:
            return gv.cooldown_from_cantag(self.cantag_times.get(name), now, full, self.tag_min_interval)
        if name == self.me and self._cantag_false_since is not None:
            waited = max(0.0, now - self._cantag_false_since)
            return full * min(1.0, waited / self.tag_min_interval) if self.tag_min_interval > 0 else full
        return full

    def captures(self) -> Dict[str, int]:
        """Team captures: the posted scores where there are any, else those counted from FLAG_SUMMARY."""
        if self.scores["blue"] is None and self.scores["red"] is None:
            return dict(self.counted)
        return {team: int(round(self.scores[team] or 0.0)) for team in ("blue", "red")}

    def players(self, now: float) -> List[Player]:
        """Every player's state (NAV_* for this vehicle, node reports for the others), slot order.

        Raises ValueError naming what is missing when an input has never arrived.
        """
        out = []
        for name in self.names:
            if name == self.me:
                missing = [v for v in NAV_VARS if v not in self.nav]
                if missing:
                    raise ValueError("no %s yet" % ", ".join(missing))
                x, y, heading = (self.nav[v] for v in NAV_VARS)
                speed = self.nav.get("NAV_SPEED", 0.0)
            else:
                report = self.reports.get(name)
                if report is None:
                    raise ValueError("no NODE_REPORT_%s yet" % name.upper())
                x, y, heading, speed = report.x, report.y, report.heading, report.speed
            out.append(Player(name, x, y, heading, speed, self.is_tagged(name), self.has_flag(name),
                              self._cooldown(name, now)))
        return out

    def observation(self, now: float) -> np.ndarray:
        """(n_agents, obs_dim) raw observations of every player, slot order (own row: ``self.slot``)."""
        obs, _ = self.field.observe_players(self.cfg, self.players(now), self.captures())
        return obs

    def teammate_has_flag(self) -> bool:
        return any(team_of(h) == self.team and h != self.me for h in self.holders)
