"""The game's events from its logs, for both generations of Aquaticus game managers.

Rules and formats: real_ctf_game/README.md §3-§6. The shoreside log is the reference (only it has
TAG_RESULT_*, FLAG_RESET, FLAG_GRAB_REPORT, goal posts); without it the vehicles' bridged copies
(TAGGED_VEHICLES, FLAG_SUMMARY, TAGGED/HAS_FLAG from the managers) give the states. States are
turned into transitions, so variables that are really posted twice (TAGGED_<V>=false, UNTAG_REQUEST)
make one event. Captures come from score variables where they exist (the newer managers'
BLUE_SCORES/RED_SCORES), else from goal posts (CTF_GOAL), else from a flag carrier losing its flag
with no tag, boundary tag or FLAG_RESET of it just before: the only other way a flag is lost.
"""
from dataclasses import asdict, dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from moos_missions.missions import field, gamevars

from .rows import LogRows

TEAMS = ("blue", "red")
TAG_MANAGER = "uFldTagManager"
KINDS = ("grab", "denied_grab", "tag", "boundary_tag", "untag", "capture", "flag_reset", "intervention")
# a tag result and the TAGGED_<V>=true it causes carry the same time; allow for clock jitter
_MATCH_S = 1.0
# a tagged carrier's HAS_FLAG=false follows its FLAG_RESET by 0.2-0.5 s (§3.6)
_EXPLAIN_S = 1.5
# a helm speed this far (m/s) below a commanded RLA_SPEED no older than CAP_FRESH_S, for CAP_MIN_S
CAP_MARGIN, CAP_FRESH_S, CAP_MIN_S = 0.3, 2.0, 1.0
# what a live policy app posts (POLICY_STATUS at least every MOOS second; the first one logged is used),
# and the gap that means it is not alive
POLICY_ALIVE_VARS = ("POLICY_STATUS", "POLICY_HEARTBEAT")
POLICY_SILENT_S = 3.0


@dataclass
class Event:
    """One game event: ``time`` in s since the game's clock origin, ``role`` who did it."""

    time: float
    kind: str
    role: str
    team: str
    detail: str
    where: str = ""

    def as_json(self) -> Dict[str, object]:
        out = asdict(self)
        out["time"] = round(self.time, 3)
        return out


def team_of(role: str) -> str:
    """'blue' / 'red' from a role name (``blue_one``); '' when it names neither (``all``, '')."""
    try:
        return field.team_of(role)
    except ValueError:
        return ""


def opponent(team: str) -> str:
    return {"blue": "red", "red": "blue"}.get(team, "")


@dataclass
class StateSeries:
    """A boolean state per role as (time, value) change points; ``origin`` says what it came from."""

    changes: Dict[str, List[Tuple[float, bool]]]
    origin: str

    def value_at(self, role: str, times: np.ndarray) -> np.ndarray:
        """The state at each time (False before the first change)."""
        points = self.changes.get(role, [])
        if not points:
            return np.zeros(len(times), dtype=bool)
        t = np.array([p[0] for p in points])
        v = np.array([p[1] for p in points])
        idx = np.searchsorted(t, times, side="right") - 1
        return np.where(idx >= 0, v[np.maximum(idx, 0)], False)

    def rises(self) -> List[Tuple[float, str]]:
        return [(t, r) for r, pts in self.changes.items() for t, v in pts if v]

    def falls(self) -> List[Tuple[float, str]]:
        return [(t, r) for r, pts in self.changes.items() for t, v in pts if not v]


def _transitions(samples: Sequence[Tuple[float, bool]]) -> List[Tuple[float, bool]]:
    out: List[Tuple[float, bool]] = []
    state = False
    for t, value in sorted(samples, key=lambda s: s[0]):
        if value != state:
            out.append((t, value))
            state = value
    return out


def _bool(text: str) -> Optional[bool]:
    low = text.strip().lower()
    return True if low == "true" else False if low == "false" else None


class EventBuilder:
    """Builds the events and the tagged / has-flag states of one game; collects warnings."""

    def __init__(self, shore: Optional[LogRows], vehicles: Dict[str, LogRows], roles: Sequence[str]) -> None:
        self.shore = shore
        self.vehicles = vehicles
        self.roles = list(roles)
        self.warnings: List[str] = []

    # -- reading helpers --------------------------------------------------------------------

    def _parsed(self, rows: LogRows, var: str, parse, sources: Optional[Sequence[str]] = None):  # noqa: ANN001
        """(time, parsed value, where, source app) of a variable's string rows, optionally only
        those posted by ``sources``; bad values become warnings naming the file and line."""
        all_rows = rows.rows(var)
        t, values, lines = rows.strings(var)
        srcs = rows.sources(all_rows[~rows.cols.is_double[all_rows]])
        out = []
        for time, text, line, src in zip(t.tolist(), values, lines.tolist(), srcs):
            if sources is not None and src not in sources:
                continue
            try:
                out.append((time, parse(text), f"{rows.file}:{line}", src))
            except ValueError as exc:
                self.warnings.append(f"{rows.file}:{line}: {var} {text!r}: {exc}; line ignored")
        return out

    def _bool_var(self, rows: LogRows, var: str, sources: Optional[Sequence[str]] = None):  # noqa: ANN001
        def parse(text: str) -> bool:
            value = _bool(text)
            if value is None:
                raise ValueError("not true/false")
            return value
        return self._parsed(rows, var, parse, sources)

    # -- states ----------------------------------------------------------------------------

    def tagged(self) -> StateSeries:
        """Tagged state per role: TAGGED_<V> on the shoreside, else TAGGED_VEHICLES, else TAGGED."""
        if self.shore is not None and any(len(self.shore.rows(f"TAGGED_{r.upper()}")) for r in self.roles):
            return StateSeries({r: _transitions([(t, v) for t, v, *_ in
                                                 self._bool_var(self.shore, f"TAGGED_{r.upper()}")])
                                for r in self.roles}, "TAGGED_<V> (shoreside)")
        lists = self._name_lists()
        if lists:
            return StateSeries({r: _transitions([(t, r in names) for t, names in lists]) for r in self.roles},
                               "TAGGED_VEHICLES")
        return StateSeries({r: _transitions([(t, v) for t, v, *_ in
                                             self._bool_var(rows, "TAGGED", ["uFldTagManager"])])
                            for r, rows in self.vehicles.items()}, "TAGGED (vehicle logs)")

    def _name_lists(self) -> List[Tuple[float, List[str]]]:
        for rows in ([self.shore] if self.shore is not None else []) + list(self.vehicles.values()):
            found = self._parsed(rows, "TAGGED_VEHICLES", gamevars.parse_names)
            if found:
                return [(t, names) for t, names, *_ in found]
        return []

    def has_flag(self) -> StateSeries:
        """Has-flag per role: HAS_FLAG_<V> on the shoreside, else FLAG_SUMMARY owners, else HAS_FLAG."""
        if self.shore is not None and any(len(self.shore.rows(f"HAS_FLAG_{r.upper()}")) for r in self.roles):
            return StateSeries({r: _transitions([(t, v) for t, v, *_ in
                                                 self._bool_var(self.shore, f"HAS_FLAG_{r.upper()}")])
                                for r in self.roles}, "HAS_FLAG_<V> (shoreside)")
        for rows in ([self.shore] if self.shore is not None else []) + list(self.vehicles.values()):
            found = self._parsed(rows, "FLAG_SUMMARY", _holders)
            if found:
                return StateSeries({r: _transitions([(t, r in holders) for t, holders, *_ in found])
                                    for r in self.roles}, "FLAG_SUMMARY owner")
        return StateSeries({r: _transitions([(t, v) for t, v, *_ in
                                             self._bool_var(rows, "HAS_FLAG", ["uFldFlagManager"])])
                            for r, rows in self.vehicles.items()}, "HAS_FLAG (vehicle logs)")

    # -- events ----------------------------------------------------------------------------

    def build(self) -> Tuple[List[Event], StateSeries, StateSeries]:
        tagged, has_flag = self.tagged(), self.has_flag()
        events: List[Event] = []
        tags = self._tags()
        events += tags
        events += self._boundary_tags(tagged, tags)
        events += [Event(t, "untag", r, team_of(r), f"{r} untagged at its flag") for t, r in tagged.falls()]
        for t, r in has_flag.rises():
            events.append(Event(t, "grab", r, team_of(r), f"{r} grabbed the {opponent(team_of(r))} flag"))
        events += self._denied_grabs()
        resets = self._flag_resets()
        events += resets
        events += self._captures(has_flag, events, resets)
        events += self._interventions(tagged)
        events.sort(key=lambda e: (e.time, KINDS.index(e.kind)))
        return events, tagged, has_flag

    def _tags(self) -> List[Event]:
        if self.shore is None:
            return []
        events = []
        for var in self.shore.variables:
            if not var.startswith("TAG_RESULT_") or var == "TAG_RESULT_VERBOSE":
                continue
            for t, res, where, _ in self._parsed(self.shore, var, gamevars.parse_tag_result):
                if res.tagged and res.tagged != "none":
                    events.append(Event(t, "tag", res.src, res.team or team_of(res.src),
                                        f"{res.src} tagged {res.tagged}", where))
        return events

    def _boundary_tags(self, tagged: StateSeries, tags: List[Event]) -> List[Event]:
        """A TAGGED_<V> rise that no logged tag result explains: a tag whose TAG_RESULT line pLogger
        missed, or the tag manager's own boundary tag.

        pLogger's wildcard logging subscribes to a new variable up to a MOOS second after its first
        post and then gets only its latest value, so the first TAG_RESULT_<TAGGER> of a game (soon
        overwritten by ``rejected=freq``) can be missing. The same tick's TAG_RESULT_VERBOSE (the
        target nearest the requester) or the tag manager's VIEW_COMMS_PULSE (``<tagger>2<target>``)
        names the tagger; a boundary tag posts ONFIELD_<V>=false in that tick instead (and
        uFldNodeComms' relay pulses look like the tag manager's: only its own count). Without a
        shoreside log there are no tag results: such tags are listed as tags by an unknown tagger,
        for the other team."""
        out = []
        by_target: Dict[str, List[float]] = {}
        for e in tags:
            by_target.setdefault(e.detail.split(" tagged ")[-1], []).append(e.time)
        witnesses = self._tag_witnesses() if self.shore is not None else []
        off_field: Dict[str, List[float]] = {}  # ONFIELD_<V>=false: the boundary tag's own mark
        for r in self.roles if self.shore is not None else []:
            off_field[r] = [t for t, on, *_ in self._bool_var(self.shore, f"ONFIELD_{r.upper()}", [TAG_MANAGER])
                            if not on]
        for t, r in tagged.rises():
            if self.shore is None:
                out.append(Event(t, "tag", "", opponent(team_of(r)), f"(unknown) tagged {r}"))
                continue
            if any(abs(t - s) <= _MATCH_S for s in by_target.get(r, [])):
                continue
            near = [w for w in witnesses if w[2] == r and abs(w[0] - t) <= _MATCH_S]
            if near and not any(abs(t - s) <= _MATCH_S for s in off_field.get(r, [])):
                _, tagger, _, what, where = min(near, key=lambda w: (w[3] != "TAG_RESULT_VERBOSE", abs(w[0] - t)))
                out.append(Event(t, "tag", tagger, team_of(tagger),
                                 f"{tagger} tagged {r} (its TAG_RESULT is not in the log; from {what})", where))
            else:
                out.append(Event(t, "boundary_tag", r, team_of(r), f"tag_manager tagged {r} (out of bounds)"))
        return out

    def _tag_witnesses(self) -> List[Tuple[float, str, str, str, str]]:
        """(time, tagger, target, variable, where) from the posts a successful request tag makes
        beside its TAG_RESULT: TAG_RESULT_VERBOSE's nearest target and VIEW_COMMS_PULSE's label."""
        assert self.shore is not None
        out = []
        for t, parsed, where, _ in self._parsed(self.shore, "TAG_RESULT_VERBOSE", _verbose_or_none, [TAG_MANAGER]):
            if parsed is not None and parsed[2]:
                out.append((t, parsed[1], parsed[2][0][0], "TAG_RESULT_VERBOSE", where))
        # uFldNodeComms draws its relays as VIEW_COMMS_PULSEs too (label <from>2<to>): only the tag manager's
        for t, pairs, where, _ in self._parsed(self.shore, "VIEW_COMMS_PULSE", _pulse_pairs, [TAG_MANAGER]):
            out += [(t, a, b, "VIEW_COMMS_PULSE", where) for a, b in pairs if a in self.roles and b in self.roles]
        return [w for w in out if team_of(w[1]) and team_of(w[1]) == opponent(team_of(w[2]))]

    def _denied_grabs(self) -> List[Event]:
        if self.shore is None:
            return []
        requests = self._parsed(self.shore, "FLAG_GRAB_REQUEST", gamevars.parse_vname)
        out = []
        t_req = np.array([r[0] for r in requests])
        for t, text, where, _ in self._parsed(self.shore, "FLAG_GRAB_REPORT", str):
            if not text.lower().startswith("nothing grabbed"):
                continue
            k = int(np.searchsorted(t_req, t, side="right")) - 1
            who = requests[k][1] if k >= 0 else ""
            reason = text.split("-", 1)[-1].strip()
            out.append(Event(t, "denied_grab", who, team_of(who), f"grab by {who or '(unknown)'} denied: {reason}",
                             where))
        return out

    def _flag_resets(self) -> List[Event]:
        if self.shore is None:
            return []
        out = []
        for t, vname, where, src in self._parsed(self.shore, "FLAG_RESET", _reset_target):
            out.append(Event(t, "flag_reset", vname, team_of(vname), f"flag reset for {vname} by {src}", where))
        return out

    def _captures(self, has_flag: StateSeries, events: List[Event], resets: List[Event]) -> List[Event]:
        scored = self._score_captures(has_flag)
        if scored is not None:
            return scored
        goals = self._goal_captures()
        if goals is not None:
            return goals
        # inference: a lost flag that no tag, boundary tag or FLAG_RESET of the carrier explains
        explain: Dict[str, List[float]] = {}
        for e in events:
            if e.kind in ("tag", "boundary_tag"):
                explain.setdefault(e.detail.split(" tagged ")[-1].split(" ")[0], []).append(e.time)
        for e in resets:
            explain.setdefault(e.role, []).append(e.time)
        out = []
        for t, r in has_flag.falls():
            near = explain.get(r, []) + explain.get("all", [])
            if not any(-0.05 <= t - s <= _EXPLAIN_S for s in near):
                out.append(Event(t, "capture", r, team_of(r), f"{r} captured the {opponent(team_of(r))} flag "
                                                              f"(inferred: flag lost with no tag or reset)"))
        return out

    def _score_captures(self, has_flag: StateSeries) -> Optional[List[Event]]:
        logs = ([self.shore] if self.shore is not None else []) + list(self.vehicles.values())
        for rows in logs:
            series = {team: rows.doubles(f"{team.upper()}_SCORES") for team in TEAMS}
            if not any(len(t) for t, _ in series.values()):
                continue
            out = []
            falls = has_flag.falls()
            for team, (t, v) in series.items():
                prev = 0.0
                for time, score in zip(t.tolist(), v.tolist()):
                    for _ in range(int(round(score - prev))):
                        carrier = min((f for f in falls if team_of(f[1]) == team and abs(f[0] - time) <= _MATCH_S),
                                      key=lambda f: abs(f[0] - time), default=(time, ""))
                        out.append(Event(time, "capture", carrier[1], team,
                                         f"{carrier[1] or team} captured (score {team} {score:g})"))
                    prev = max(prev, score)
            return out
        return None

    def _goal_captures(self) -> Optional[List[Event]]:
        if self.shore is None or not len(self.shore.rows("CTF_GOAL")):
            return None
        return [Event(t, "capture", g.vname, g.vteam or team_of(g.vname), f"{g.vname} captured the {g.flag} flag", where)
                for t, g, where, _ in self._parsed(self.shore, "CTF_GOAL", gamevars.parse_goal)]


    def _interventions(self, tagged: StateSeries) -> List[Event]:
        """Safety interventions on the vehicles while deployed: the policy app's POLICY_EVENT posts, the
        helm holding the boat below the commanded speed (BHV_MaxSpeed near contacts, field.md A.2.1),
        and a policy app gone silent."""
        out = []
        for role, rows in self.vehicles.items():
            said = self._parsed(rows, "POLICY_EVENT", str)
            playing = _deployed(rows, np.array([t for t, *_ in said]))
            for (t, text, where, _), on in zip(said, playing.tolist()):
                if on:  # the safe command at shutdown, after PAUSE, is no intervention in the game
                    out.append(Event(t, "intervention", role, team_of(role), f"{role}: {text.strip()}", where))
            out += _speed_caps(role, rows, tagged)
            out += self._silences(role, rows)
        return out

    def _silences(self, role: str, rows: LogRows) -> List[Event]:
        """The policy app stopped posting while the boat was deployed: killed, hung or starved.

        A live pSplashAgent posts POLICY_STATUS at least every MOOS second, stale or not (where the
        log omits it, POLICY_HEARTBEAT, posted while it acts); one that dies without a word (SIGKILL,
        a hang) leaves only the gap, and uProcessWatch's ``Process [pSplashAgent] is missing.``, which
        names the app when its log has it. A gap of POLICY_SILENT_S or more is an intervention
        (BHV_RLAgent's nostarve stops the boat), up to the end of the log if it never came back."""
        alive = next((rows.rows(v) for v in POLICY_ALIVE_VARS if len(rows.rows(v))), None)
        if alive is None:
            return []
        t = rows.time[alive]
        apps = sorted(set(rows.sources(alive)))
        missing = [(when, text, where) for when, text, where, _ in self._parsed(rows, "PROC_WATCH_EVENT", str)
                   if "missing" in text and any(f"[{a}]" in text for a in apps)]
        said_why = [when for when, *_ in self._parsed(rows, "POLICY_EVENT", str)]
        end = float(rows.time[-1])
        last = t[-1:] if end - t[-1] >= POLICY_SILENT_S else t[:0]
        starts = np.concatenate([t[:-1][np.diff(t) >= POLICY_SILENT_S], last])
        out = []
        for start in starts.tolist():
            k = int(np.searchsorted(t, start, side="right"))
            back = float(t[k]) if k < len(t) else None
            if not _deployed(rows, np.array([start]))[0] or \
                    any(-1.0 <= when - start <= POLICY_SILENT_S for when in said_why):
                continue  # not playing, or it said why (a stop, or stale inputs: that POLICY_EVENT is listed)
            said = [m for m in missing if start <= m[0] <= (back if back is not None else end)]
            length = (back if back is not None else end) - start
            detail = (f"{role}: the policy ({'/'.join(apps)}) went silent for {length:.1f} s"
                      if back is not None else f"{role}: the policy ({'/'.join(apps)}) went silent for the "
                                               f"last {length:.1f} s of the log")
            if said:
                detail += f"; uProcessWatch: {said[0][1].strip()}"
            out.append(Event(start, "intervention", role, team_of(role), detail, said[0][2] if said else ""))
        return out


def _speed_caps(role: str, rows: LogRows, tagged: StateSeries) -> List[Event]:
    """Runs of at least CAP_MIN_S where the helm's DESIRED_SPEED stays CAP_MARGIN below a fresh
    RLA_SPEED while the boat is deployed and untagged (tagged, the RL behaviour is off by design)."""
    tc, commanded = rows.doubles("RLA_SPEED")
    td, desired = rows.doubles("DESIRED_SPEED")
    if len(tc) == 0 or len(td) == 0:
        return []
    k = np.searchsorted(tc, td, side="right") - 1
    fresh = (k >= 0) & (td - tc[np.maximum(k, 0)] <= CAP_FRESH_S)
    asked = np.where(fresh, commanded[np.maximum(k, 0)], np.nan)
    capped = fresh & (desired < asked - CAP_MARGIN) & ~tagged.value_at(role, td) & _deployed(rows, td)
    out = []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], capped.astype(int), [0]])))
    for start, stop in zip(edges[::2], edges[1::2]):
        length = td[stop - 1] - td[start]
        if length >= CAP_MIN_S:
            out.append(Event(float(td[start]), "intervention", role, team_of(role),
                             f"{role}: helm held the speed at {desired[start]:.2f} m/s below the commanded "
                             f"{asked[start]:.2f} m/s for {length:.1f} s"))
    return out


def _deployed(rows: LogRows, times: np.ndarray) -> np.ndarray:
    """DEPLOY=true and no MOOS_MANUAL_OVERRIDE=true at each time (everywhere if DEPLOY is not logged)."""
    out = np.ones(len(times), dtype=bool)
    for var, wanted in (("DEPLOY", True), ("MOOS_MANUAL_OVERRIDE", False)):
        t, values, _ = rows.strings(var)
        if len(t):
            state = np.array([_bool(v) is True for v in values])
            k = np.searchsorted(t, times, side="right") - 1
            on = np.where(k >= 0, state[np.maximum(k, 0)], False)
            out &= on if wanted else ~on
    return out


def _verbose_or_none(text: str):  # noqa: ANN202 - Optional[(event, src, ranges)]
    """A TAG_RESULT_VERBOSE, or None for its other kind of line (``Failed VTag Post: ...``)."""
    if "src=" not in text:
        return None
    return gamevars.parse_tag_verbose(text)


def _pulse_pairs(text: str) -> List[Tuple[str, str]]:
    """VIEW_COMMS_PULSE ``label=<tagger>2<target>``: every (tagger, target) split of the label."""
    label = gamevars.parse_pairs(text, "VIEW_COMMS_PULSE").get("label", "").lower()
    return [(label[:i], label[i + 1:]) for i, ch in enumerate(label) if ch == "2" and 0 < i < len(label) - 1]


def _reset_target(text: str) -> str:
    """FLAG_RESET ``vname=<v>`` or ``all``."""
    return gamevars.parse_vname(text, "FLAG_RESET")


def _holders(text: str) -> Dict[str, str]:
    """FLAG_SUMMARY -> {holder: label of the flag it holds}."""
    return gamevars.flag_holders(gamevars.parse_flag_summary(text))


def summarize(events: Sequence[Event], roles: Dict[str, str]) -> Dict[str, object]:
    """The counts of the events table (tags by the tagger's team, boundary tags by the tagged's)."""
    def count(kind: str) -> Dict[str, int]:
        return {team: sum(1 for e in events if e.kind == kind and e.team == team) for team in TEAMS}
    return {"captures": count("capture"), "grabs": count("grab"), "tags": count("tag"),
            "boundary_tags": count("boundary_tag"), "denied_grabs": count("denied_grab"),
            "untags": count("untag"), "flag_resets": count("flag_reset"), "interventions": count("intervention"),
            "roles": dict(roles), "events": [e.as_json() for e in events]}
