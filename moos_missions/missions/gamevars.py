"""Parsers of the Aquaticus game variables (real_ctf_game/README.md §4), one per format.

Values are MOOS strings as logged or mailed. Every parser raises ``ValueError`` naming what is
wrong, so callers can say which file and line held it. Python 3.9, no dependencies.
"""
from typing import Dict, List, NamedTuple, Optional


def parse_csp(value: str) -> Dict[str, str]:
    """``key=value,key=value`` (MOOS's comma-separated pairs) -> dict; keys keep their case.

    A piece without ``=`` is an error; empty pieces (a trailing comma) are skipped.
    """
    out: Dict[str, str] = {}
    for piece in value.strip().split(","):
        piece = piece.strip()
        if not piece:
            continue
        key, sep, val = piece.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"{piece!r} is not key=value")
        out[key.strip()] = val.strip()
    return out


class NodeReport(NamedTuple):
    """The fields of a NODE_REPORT(_LOCAL/_<V>) the tools use; ``time`` is warped MOOSTime."""

    name: str
    x: float
    y: float
    speed: float
    heading: float
    group: str
    mode: str
    time: Optional[float]
    lat: Optional[float]
    lon: Optional[float]


def _number(pairs: Dict[str, str], key: str, required: bool = True) -> Optional[float]:
    text = pairs.get(key)
    if text is None:
        if required:
            raise ValueError(f"no {key}=")
        return None
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{key}={text!r} is not a number") from None


def parse_node_report(value: str) -> NodeReport:
    """A node report (§4.4): NAME, X, Y, SPD, HDG required; GROUP, MODE, TIME, LAT, LON optional."""
    pairs = parse_csp(value)
    if not pairs.get("NAME"):
        raise ValueError("no NAME=")
    return NodeReport(pairs["NAME"].lower(), _number(pairs, "X"), _number(pairs, "Y"),  # type: ignore[arg-type]
                      _number(pairs, "SPD"), _number(pairs, "HDG"),  # type: ignore[arg-type]
                      pairs.get("GROUP", "").lower(), pairs.get("MODE", ""), _number(pairs, "TIME", False),
                      _number(pairs, "LAT", False), _number(pairs, "LON", False))


def parse_flag_summary(value: str) -> List[Dict[str, str]]:
    """FLAG_SUMMARY: one ``key=value`` spec per flag, joined by ``#``; ``owner=`` only while held."""
    flags = [parse_csp(part) for part in value.split("#") if part.strip()]
    for spec in flags:
        if "label" not in spec:
            raise ValueError(f"a flag without label= ({spec})")
    return flags


def flag_owners(value: str) -> Dict[str, str]:
    """FLAG_SUMMARY -> {flag label: owner} for the flags being held."""
    return {spec["label"]: spec["owner"].lower() for spec in parse_flag_summary(value) if spec.get("owner")}


def parse_name_list(value: str) -> List[str]:
    """TAGGED_VEHICLES and the like: comma-separated lower-case names, possibly empty."""
    return [name.strip().lower() for name in value.split(",") if name.strip()]


class TagResult(NamedTuple):
    """TAG_RESULT_<TAGGER> (§4.2): ``tagged`` is the target, 'none', or '' when ``rejected``."""

    event: int
    src: str
    team: str
    tagged: str
    rejected: str


def parse_tag_result(value: str) -> TagResult:
    """``event=9,src=red_two,team=red,tagged=blue_two`` or ``…,rejected=freq|zone|selftagged``."""
    pairs = parse_csp(value)
    if "src" not in pairs:
        raise ValueError("no src=")
    if "tagged" not in pairs and "rejected" not in pairs:
        raise ValueError("neither tagged= nor rejected=")
    try:
        event = int(pairs.get("event", "-1"))
    except ValueError:
        raise ValueError(f"event={pairs['event']!r} is not an integer") from None
    return TagResult(event, pairs["src"].lower(), pairs.get("team", "").lower(),
                     pairs.get("tagged", "").lower(), pairs.get("rejected", ""))


def parse_vname(value: str) -> str:
    """``vname=<v>`` (TAG_REQUEST, FLAG_GRAB_REQUEST, UNTAG_REQUEST, FLAG_RESET, TAG_RELEASE_*) -> v."""
    pairs = parse_csp(value)
    if not pairs.get("vname"):
        raise ValueError("no vname=")
    return pairs["vname"].lower()


class Goal(NamedTuple):
    """A goal post such as the real game's CTF_GOAL: who scored, for which team, with which flag."""

    vname: str
    vteam: str
    flag: str
    time: Optional[float]


def parse_goal(value: str) -> Goal:
    """``vname=BLUE_ONE,vteam=blue,flag=red,time=17971660282.76`` ($VNAME is upper case there)."""
    pairs = parse_csp(value)
    if not pairs.get("vname"):
        raise ValueError("no vname=")
    return Goal(pairs["vname"].lower(), pairs.get("vteam", "").lower(), pairs.get("flag", "").lower(),
                _number(pairs, "time", False))


def parse_mission_hash(value: str) -> str:
    """MISSION_HASH ``mhash=261213-1246Y-RUDE-HUGO,utc=…`` -> the hash."""
    pairs = parse_csp(value)
    if not pairs.get("mhash"):
        raise ValueError("no mhash=")
    return pairs["mhash"]
