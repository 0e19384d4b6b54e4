"""Text formats of the Aquaticus game variables: one parser (and formatter) per format, for the
whole project (the backseat app, the simulated game managers, the log tools).

The formats are those the real game managers post (data/real_ctf_game/README.md §4, field.md B.2,
A.3.5-A.3.7): node reports and ``FLAG_SUMMARY`` are comma lists of ``KEY=value`` pairs (flags
joined by `` # ``), ``TAGGED_VEHICLES`` a comma list of names, ``CANTAG_SUMMARY`` a comma list of
``name=utc``, requests ``vname=<name>``, booleans ``true``/``false`` in any case, scores doubles.
Values arrive with MOOS's trailing blanks; names are compared in lower case, as the managers do.
A malformed value raises :class:`GameVarError` naming the variable and the field, so a caller can
skip that one message and keep the rest of its mail.
"""
import math
from typing import Dict, Iterable, List, NamedTuple, Optional, Sequence, Tuple, Union

Point = Tuple[float, float]


class GameVarError(ValueError):
    """A game variable whose value does not parse; says which variable and which field."""

    def __init__(self, var: str, message: str, value: object = None) -> None:
        text = "%s: %s" % (var, message)
        if value is not None:
            shown = str(value)
            text += " in %r" % (shown if len(shown) <= 120 else shown[:117] + "...")
        super().__init__(text)
        self.var = var


# ---- generic pieces -------------------------------------------------------------------------

def parse_pairs(text: str, var: str = "value", sep: str = ",") -> Dict[str, str]:
    """``KEY=value,KEY=value`` -> dict (keys as written, values stripped); an item without ``=``
    is an error, an empty string an empty dict."""
    pairs: Dict[str, str] = {}
    text = text.strip()
    if not text:
        return pairs
    for item in text.split(sep):
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or not key:
            raise GameVarError(var, "item %r is not KEY=value" % item.strip(), text)
        pairs[key] = value.strip()
    return pairs


def format_pairs(pairs: Iterable[Tuple[str, object]], sep: str = ",") -> str:
    return sep.join("%s=%s" % (k, format_number(v) if isinstance(v, float) else v) for k, v in pairs)


def format_number(value: float) -> str:
    """A number the MOOS way: trimmed, no fixed decimals (``140``, ``139.08``)."""
    text = ("%.6f" % value).rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _float(var: str, field: str, text: Optional[str]) -> float:
    if text is None:
        raise GameVarError(var, "field %s is missing" % field)
    try:
        value = float(text)
    except ValueError:
        raise GameVarError(var, "field %s=%r is not a number" % (field, text)) from None
    if not math.isfinite(value):
        raise GameVarError(var, "field %s=%r is not finite" % (field, text))
    return value


def parse_bool(text: Union[str, float], var: str = "value") -> bool:
    """``true``/``false`` in any case (pZoneTrackOpponents writes ``TRUE``); also 1/0 doubles."""
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        if text in (0, 1):
            return bool(text)
        raise GameVarError(var, "%r is not a boolean" % text)
    word = str(text).strip().lower()
    if word in ("true", "1", "yes"):
        return True
    if word in ("false", "0", "no"):
        return False
    raise GameVarError(var, "%r is not true or false" % str(text).strip())


def format_bool(value: bool) -> str:
    return "true" if value else "false"


def parse_number(value: Union[str, float], var: str = "value") -> float:
    """A double sent as a double or as text (``BLUE_SCORES``, ``RED_SCORES``, ``UFMG_HEARTBEAT``)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if not math.isfinite(value):
            raise GameVarError(var, "%r is not finite" % value)
        return float(value)
    return _float(var, "value", str(value).strip())


# ---- names and requests ---------------------------------------------------------------------

def parse_names(text: str, var: str = "TAGGED_VEHICLES") -> List[str]:
    """``TAGGED_VEHICLES``: comma-separated names (possibly empty) -> lower-case list."""
    names = [n.strip().lower() for n in text.strip().split(",")] if text.strip() else []
    if any(not n or "=" in n for n in names):
        raise GameVarError(var, "not a comma list of vehicle names", text)
    return names


def format_names(names: Iterable[str]) -> str:
    """Sorted lower-case names, as uFldTagManager posts them."""
    return ",".join(sorted(n.lower() for n in names))


def parse_vname(text: str, var: str = "vname") -> str:
    """``vname=<name>`` (TAG_REQUEST, FLAG_GRAB_REQUEST, UNTAG_REQUEST, FLAG_RESET) -> lower name
    (``all`` for FLAG_RESET=all). Extra pairs are allowed; ``vname`` must be there."""
    stripped = text.strip()
    if stripped.lower() == "all":
        return "all"
    pairs = {k.lower(): v for k, v in parse_pairs(stripped, var).items()}
    name = pairs.get("vname", "").strip().lower()
    if not name:
        raise GameVarError(var, "field vname is missing", text)
    return name


def format_vname(name: str) -> str:
    return "vname=" + name.lower()


def parse_cantag_summary(text: str, var: str = "CANTAG_SUMMARY") -> Dict[str, float]:
    """``name=utc,...`` -> {name: UTC time after which it may tag again}; empty: all may tag."""
    return {k.strip().lower(): _float(var, k.strip(), v) for k, v in parse_pairs(text, var).items()}


def format_cantag_summary(times: Dict[str, float]) -> str:
    return ",".join("%s=%.2f" % (name.lower(), times[name]) for name in sorted(times))


def cooldown_from_cantag(cantag_utc: Optional[float], now_utc: float, cooldown_max: float,
                         interval: Optional[float] = None) -> float:
    """Tagging cooldown as the observation counts it (0 just after a tag, ``cooldown_max`` ready)
    from the UTC time the vehicle may tag again; None (not listed) is ready.

    ``interval`` is the tag manager's ``tag_min_interval``: the recharged fraction
    1 - remaining/interval is scaled onto the observation's [0, cooldown_max], so "ready" means
    ready on both sides. Without it (or equal to ``cooldown_max``) this is the bridge's formula
    clamp(cooldown_max - remaining, 0, cooldown_max) (field.md B.4), which saturates or shifts
    when the two intervals differ (B.5).
    """
    if cantag_utc is None:
        return float(cooldown_max)
    remaining = max(0.0, cantag_utc - now_utc)
    if interval is None or interval == cooldown_max:
        return float(min(max(cooldown_max - remaining, 0.0), cooldown_max))
    fraction = 1.0 - remaining / interval if interval > 0 else 1.0
    return float(cooldown_max * min(max(fraction, 0.0), 1.0))


# ---- node reports ---------------------------------------------------------------------------

class NodeReport(NamedTuple):
    """One NODE_REPORT (any of NODE_REPORT_LOCAL, NODE_REPORT, NODE_REPORT_<V>): the fields the
    game needs, typed, and every field as written in ``fields``."""

    name: str         # lower case
    x: float
    y: float
    speed: float      # SPD, m/s
    heading: float    # HDG, compass deg
    group: str        # team, lower case ('' if absent)
    mode: str         # MODE as written ('' if absent)
    time: Optional[float]  # TIME, warped MOOS time (None if absent)
    fields: Dict[str, str]

    @property
    def tagged(self) -> Optional[bool]:
        """From the helm mode string (``...:TAGGED`` / ``...:UNTAGGED``); None if it says neither."""
        last = self.mode.rsplit(":", 1)[-1].upper() if self.mode else ""
        return True if last == "TAGGED" else False if last == "UNTAGGED" else None


def parse_node_report(text: str, var: str = "NODE_REPORT") -> NodeReport:
    """Parse by key (the field set varies by version): NAME, X, Y, SPD, HDG required; GROUP, MODE,
    TIME optional."""
    fields = {k.upper(): v for k, v in parse_pairs(text, var).items()}
    name = fields.get("NAME", "").lower()
    if not name:
        raise GameVarError(var, "field NAME is missing", text)
    when = fields.get("TIME")
    return NodeReport(
        name=name, x=_float(var, "X", fields.get("X")), y=_float(var, "Y", fields.get("Y")),
        speed=_float(var, "SPD", fields.get("SPD")), heading=_float(var, "HDG", fields.get("HDG")),
        group=fields.get("GROUP", "").lower(), mode=fields.get("MODE", ""),
        time=_float(var, "TIME", when) if when not in (None, "") else None, fields=fields)


NODE_REPORT_ORDER = ("NAME", "X", "Y", "SPD", "HDG", "COG", "DEP", "LAT", "LON", "TYPE", "COLOR",
                     "GROUP", "MODE", "ALLSTOP", "INDEX", "YAW", "TIME", "LENGTH")


def format_node_report(name: str, x: float, y: float, speed: float, heading: float,
                       group: str = "", mode: str = "", time: Optional[float] = None,
                       **extra: object) -> str:
    """A NODE_REPORT in pNodeReporter's field order (extra fields by their upper-case keys)."""
    values: Dict[str, object] = {k.upper(): v for k, v in extra.items()}
    values.update(NAME=name, X=format_number(round(x, 2)), Y=format_number(round(y, 2)),
                  SPD=format_number(round(speed, 2)), HDG=format_number(round(heading, 2)))
    if group:
        values["GROUP"] = group
    if mode:
        values["MODE"] = mode
    if time is not None:
        values["TIME"] = "%.2f" % time
    order = [k for k in NODE_REPORT_ORDER if k in values] + [k for k in values if k not in NODE_REPORT_ORDER]
    return format_pairs((k, values[k]) for k in order)


# ---- flags ----------------------------------------------------------------------------------

class FlagSpec(NamedTuple):
    """One flag of FLAG_SUMMARY: ``label`` is its team, ``owner`` the holder (None if at home)."""

    label: str
    x: float
    y: float
    owner: Optional[str]
    range: Optional[float]
    fields: Dict[str, str]


def parse_flag_summary(text: str, var: str = "FLAG_SUMMARY") -> List[FlagSpec]:
    """``x=..,y=..,...,[owner=<v>,]label=<team> # x=..`` -> one FlagSpec per flag."""
    flags = []
    for k, record in enumerate(r for r in text.split("#") if r.strip()):
        fields = {key.lower(): v for key, v in parse_pairs(record, var).items()}
        label = fields.get("label", "").lower()
        if not label:
            raise GameVarError(var, "flag %d has no label" % k, text)
        owner = fields.get("owner", "").lower() or None
        rng = fields.get("range")
        flags.append(FlagSpec(label, _float(var, "flag %d x" % k, fields.get("x")),
                              _float(var, "flag %d y" % k, fields.get("y")), owner,
                              _float(var, "flag %d range" % k, rng) if rng else None, fields))
    return flags


def flag_holders(flags: Sequence[FlagSpec]) -> Dict[str, str]:
    """{holder name: label of the flag it holds} (PQ: ``owner=`` marks a holder)."""
    return {f.owner: f.label for f in flags if f.owner}


def format_flag_summary(flags: Sequence[FlagSpec]) -> str:
    """The uFldFlagManager string: ``owner=`` just before ``label=``, flags joined by `` # ``."""
    out = []
    for f in flags:
        fields = {k: v for k, v in f.fields.items() if k not in ("x", "y", "owner", "label", "range")}
        pairs: List[Tuple[str, object]] = [("x", format_number(f.x)), ("y", format_number(f.y))]
        if "width" in fields:
            pairs.append(("width", fields.pop("width")))
        if f.range is not None:
            pairs.append(("range", format_number(f.range)))
        pairs += list(fields.items())
        if f.owner:
            pairs.append(("owner", f.owner))
        pairs.append(("label", f.label))
        out.append(format_pairs(pairs))
    return " # ".join(out)


# ---- geometry strings -----------------------------------------------------------------------

def parse_point(text: str, var: str = "point") -> Point:
    """``x=140,y=40`` (extra pairs ignored) or ``140,40`` -> (x, y)."""
    stripped = text.strip()
    if "=" not in stripped:
        parts = stripped.split(",")
        if len(parts) != 2:
            raise GameVarError(var, "not x,y or x=..,y=..", text)
        return _float(var, "x", parts[0].strip()), _float(var, "y", parts[1].strip())
    fields = {k.lower(): v for k, v in parse_pairs(stripped, var).items()}
    return _float(var, "x", fields.get("x")), _float(var, "y", fields.get("y"))


def parse_pts(text: str, var: str = "pts") -> List[Point]:
    """``pts={x,y:x,y:...}`` (or the bare ``x,y:x,y``; trailing ``,label=...`` ignored) -> points."""
    body = text.strip()
    if body.lower().startswith("pts"):
        open_at, close_at = body.find("{"), body.find("}")
        if open_at < 0 or close_at < open_at:
            raise GameVarError(var, "pts={...} is not closed", text)
        body = body[open_at + 1:close_at]
    points = []
    for k, item in enumerate(p for p in body.split(":") if p.strip()):
        parts = item.split(",")
        if len(parts) != 2:
            raise GameVarError(var, "vertex %d %r is not x,y" % (k, item.strip()), text)
        points.append((_float(var, "vertex %d x" % k, parts[0].strip()),
                       _float(var, "vertex %d y" % k, parts[1].strip())))
    if not points:
        raise GameVarError(var, "no vertices", text)
    return points


def format_pts(points: Sequence[Point]) -> str:
    return "pts={%s}" % ":".join("%s,%s" % (format_number(x), format_number(y)) for x, y in points)


# ---- mission hash ---------------------------------------------------------------------------

def parse_mission_hash(text: str, var: str = "MISSION_HASH") -> Tuple[str, Optional[float]]:
    """``mhash=261213-1246Y-RUDE-HUGO,utc=1797165980.76`` -> (mhash, unwarped UTC or None)."""
    fields = {k.lower(): v for k, v in parse_pairs(text, var).items()}
    mhash = fields.get("mhash", "")
    if not mhash:
        raise GameVarError(var, "field mhash is missing", text)
    utc = fields.get("utc")
    return mhash, _float(var, "utc", utc) if utc else None


# ---- tag results and goal posts (added for the field tools, h11) ----------------------------

class TagResult(NamedTuple):
    """TAG_RESULT_<TAGGER>: ``tagged`` is the target or 'none'; '' when the request was ``rejected``
    (freq, zone, selftagged)."""

    event: int
    src: str
    team: str
    tagged: str
    rejected: str


def parse_tag_result(text: str, var: str = "TAG_RESULT") -> TagResult:
    """``event=9,src=red_two,team=red,tagged=blue_two`` or ``...,rejected=freq|zone|selftagged``."""
    pairs = {k.lower(): v for k, v in parse_pairs(text, var).items()}
    if not pairs.get("src"):
        raise GameVarError(var, "field src is missing", text)
    if "tagged" not in pairs and "rejected" not in pairs:
        raise GameVarError(var, "neither tagged= nor rejected=", text)
    event = pairs.get("event", "-1")
    if not event.lstrip("-").isdigit():
        raise GameVarError(var, "field event=%r is not an integer" % event, text)
    return TagResult(int(event), pairs["src"].lower(), pairs.get("team", "").lower(),
                     pairs.get("tagged", "").lower(), pairs.get("rejected", ""))


class Goal(NamedTuple):
    """A goal post (the real game's CTF_GOAL): who scored, for which team, with which flag."""

    vname: str
    vteam: str
    flag: str
    time: Optional[float]   # the flag manager's warped MOOSTime


def parse_goal(text: str, var: str = "CTF_GOAL") -> Goal:
    """``vname=BLUE_ONE,vteam=blue,flag=red,time=17971660282.76`` ($VNAME is upper case there)."""
    pairs = {k.lower(): v for k, v in parse_pairs(text, var).items()}
    if not pairs.get("vname"):
        raise GameVarError(var, "field vname is missing", text)
    when = pairs.get("time")
    return Goal(pairs["vname"].lower(), pairs.get("vteam", "").lower(), pairs.get("flag", "").lower(),
                _float(var, "time", when) if when else None)


# ---- game-manager formats the simulated managers write (h10) --------------------------------

def format_tag_result(event: int, src: str, team: str, tagged: Optional[str] = None,
                      rejected: Optional[str] = None) -> str:
    """TAG_RESULT_<TAGGER>: ``event=N,src=..,team=..,tagged=<target|none>`` or ``...,rejected=<why>``."""
    if (tagged is None) == (rejected is None):
        raise ValueError("format_tag_result: give exactly one of tagged and rejected")
    tail = ("tagged", tagged) if tagged is not None else ("rejected", rejected)
    return format_pairs([("event", int(event)), ("src", src.lower()), ("team", team.lower()), tail])


def format_tag_verbose(event: int, src: str, ranges: Sequence[Tuple[str, float]]) -> str:
    """TAG_RESULT_VERBOSE: ``event=N,src=..,ranges=name:12.4#name:8.1`` (1 decimal, may be empty)."""
    return "event=%d,src=%s,ranges=%s" % (event, src.lower(), "#".join("%s:%.1f" % (n, r) for n, r in ranges))


def parse_tag_verbose(text: str, var: str = "TAG_RESULT_VERBOSE") -> Tuple[int, str, List[Tuple[str, float]]]:
    """``event=N,src=..,ranges=name:12.4#name:8.1`` -> (event, src, [(name, range)]), nearest first."""
    pairs = {k.lower(): v for k, v in parse_pairs(text, var).items()}
    event = pairs.get("event", "")
    if not pairs.get("src") or not event.lstrip("-").isdigit():
        raise GameVarError(var, "needs event=N and src=", text)
    ranges = []
    for item in filter(None, pairs.get("ranges", "").split("#")):
        name, _, dist = item.partition(":")
        ranges.append((name.strip().lower(), _float(var, "ranges", dist)))
    return int(event), pairs["src"].lower(), sorted(ranges, key=lambda r: r[1])


def format_tag_release(name: str, since_start: float) -> str:
    """TAG_RELEASE_<V> / TAG_RELEASE_VERBOSE: ``vname=..,time=<s since the tag manager started>``."""
    return "vname=%s,time=%.5f" % (name.lower(), since_start)


def format_grab_report(grabbed: Optional[str] = None, reason: Optional[str] = None) -> str:
    """FLAG_GRAB_REPORT: ``grabbed=<flag label>`` or ``Nothing grabbed - <reason>``."""
    return "grabbed=%s" % grabbed if grabbed is not None else "Nothing grabbed - %s" % reason


def format_goal(vname: str, vteam: str, flag: str, time: float) -> str:
    """CTF_GOAL (the goal post): ``vname=<UPPER>,vteam=..,flag=..,time=<MOOSTime, 2 decimals>``."""
    return "vname=%s,vteam=%s,flag=%s,time=%.2f" % (vname.upper(), vteam.lower(), flag.lower(), time)
