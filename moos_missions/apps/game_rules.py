"""The Aquaticus game rules as the real tag and flag managers applied them, free of MOOS.

``TagRules`` (uFldTagManager) and ``FlagRules`` (uFldFlagManager) take what the managers read (node
reports, requests, the tagged list) and return the posts the real apps make, as ordered
``(variable, value)`` lists, in the formats of logs/real_ctf_game/README.md §3-4. Keeping the rules
apart from the apps lets a test replay a real log's request sequence through them and compare the
replies line by line, and lets the MOOS apps stay thin. Both generations are posted: the 2018-2022
variables (TAG_RESULT_*, CANTAG_<V>, FLAG_GRAB_REPORT, CTF_GOAL ...) and the newer ones that
pyquaticus's bridge reads (CANTAG_SUMMARY, BLUE_SCORES / RED_SCORES).
"""
import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

from moos_missions.missions.gamevars import (GameVarError, format_cantag_summary, format_goal,
                                              format_grab_report, format_names, format_number,
                                              format_tag_release, format_tag_result, format_tag_verbose,
                                              parse_names, parse_node_report)

Post = Tuple[str, object]
Point = Tuple[float, float]

HEARTBEAT_PERIOD = 15.0  # MOOS s between UFMG_HEARTBEAT posts
ONFIELD_PERIOD = 10.0  # MOOS s between ONFIELD_<V> re-posts


def inside(poly: Sequence[Point], x: float, y: float) -> bool:
    """Point in polygon (edges count as inside), for axis-aligned and rotated zones alike."""
    n = len(poly)
    hit = False
    for i in range(n):
        (x1, y1), (x2, y2) = poly[i], poly[(i + 1) % n]
        cross = (x2 - x1) * (y - y1) - (y2 - y1) * (x - x1)
        if (min(x1, x2) - 1e-9 <= x <= max(x1, x2) + 1e-9 and min(y1, y2) - 1e-9 <= y <= max(y1, y2) + 1e-9
                and abs(cross) <= 1e-9 * max(1.0, math.hypot(x2 - x1, y2 - y1))):
            return True  # on an edge
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            hit = not hit
    return hit


def _num(value: float) -> str:
    """Numbers as the managers print them: trimmed, at most 2 decimals (140, 132.46)."""
    return format_number(round(value, 2))


@dataclass
class Node:
    """What the managers keep of one vehicle: name (lower case), team, last position."""

    name: str
    team: str
    x: float = 0.0
    y: float = 0.0


def node_from_report(text: str) -> Optional[Node]:
    """A Node from a NODE_REPORT string; None if it does not parse or has no GROUP (the managers
    know a vehicle only from reports that carry its team)."""
    try:
        report = parse_node_report(text)
    except GameVarError:
        return None
    return Node(report.name, report.group, report.x, report.y) if report.group else None


class TagRules:
    """uFldTagManager: tag requests, boundary tags, untags (README §3 items 1-3)."""

    def __init__(self, zones: Dict[str, Sequence[Point]], tag_range: float = 10.0,
                 tag_min_interval: float = 10.0, start_time: float = 0.0) -> None:
        self.zones = {team.lower(): list(poly) for team, poly in zones.items()}
        self.tag_range = tag_range
        self.tag_min_interval = tag_min_interval
        self.start_time = start_time
        self.nodes: Dict[str, Node] = {}
        self.tagged: Dict[str, bool] = {}
        self.tagged_by: Dict[str, str] = {}
        self.last_tag: Dict[str, float] = {}
        self.onfield: Dict[str, bool] = {}
        self.cantag: Dict[str, bool] = {}
        self.event = 0
        self.tags: Dict[str, int] = {}  # successful tags per team (request and boundary alike)
        self._last_onfield_post = -1e300
        self._last_cantag_summary: Optional[str] = None

    # -- inputs --------------------------------------------------------------------------------

    def node_report(self, text: str) -> List[Post]:
        node = node_from_report(text)
        if node is None:
            return []
        known = self.nodes.get(node.name)
        if known is None:
            self.nodes[node.name] = node
            self.tagged.setdefault(node.name, False)
        else:
            known.x, known.y, known.team = node.x, node.y, node.team
        return []

    def in_zone(self, team: str, x: float, y: float) -> bool:
        poly = self.zones.get(team)
        return poly is not None and inside(poly, x, y)

    def request(self, vname: str, now: float) -> List[Post]:
        """TAG_REQUEST=vname=<V>: the checks in order, then the closest enemy in V's zone."""
        me = self.nodes.get(vname.strip().lower())
        if me is None:
            return []
        self.event += 1
        reply = "TAG_RESULT_" + me.name.upper()

        def result(**outcome: str) -> Post:
            return reply, format_tag_result(self.event, me.name, me.team, **outcome)

        if self.tagged.get(me.name):
            return [result(rejected="selftagged")]
        if now - self.last_tag.get(me.name, -1e300) < self.tag_min_interval:
            return [result(rejected="freq")]
        if not self.in_zone(me.team, me.x, me.y):
            return [result(rejected="zone")]
        ranges = []
        for other in self.nodes.values():
            if other.team != me.team and not self.tagged.get(other.name) \
                    and self.in_zone(me.team, other.x, other.y):
                ranges.append((other.name, math.hypot(other.x - me.x, other.y - me.y)))
        posts: List[Post] = [("TAG_RESULT_VERBOSE", format_tag_verbose(self.event, me.name, ranges))]
        if not ranges or min(r for _, r in ranges) > self.tag_range:
            return posts + [result(tagged="none")]
        target = min(ranges, key=lambda item: item[1])[0]
        self.last_tag[me.name] = now
        posts += self._tag(target, me.name, me.team)
        posts.append(result(tagged=target))
        return posts + self._lists(now)

    def _tag(self, target: str, tagger: str, team: Optional[str]) -> List[Post]:
        self.tagged[target] = True
        self.tagged_by[target] = tagger
        if team is not None:
            self.tags[team] = self.tags.get(team, 0) + 1
        up = target.upper()
        return [("FLAG_RESET", "vname=" + target), ("TAGGED_" + up, "true"),
                ("LED_TAGGED_" + up, "true"), ("SAY_MOOS_ALL", "file=tag_post_%s.wav" % target),
                ("SAY_MOOS", "file=tag_post_%s.wav" % target)]

    def untag(self, vname: str, now: float) -> List[Post]:
        """UNTAG_REQUEST=vname=<V> (the flag manager's home_post): release V if tagged."""
        name = vname.strip().lower()
        if not self.tagged.get(name):
            return []
        self.tagged[name] = False
        up = name.upper()
        release = format_tag_release(name, now - self.start_time)
        return [("SAY_MOOS_ALL", "file=sounds/untag_post_%s.wav" % name),
                ("SAY_MOOS", "file=sounds/untag_post_%s.wav" % name),
                ("TAG_RELEASE_VERBOSE", release), ("TAG_RELEASE_" + up, release),
                ("TAGGED_" + up, "false"), ("TAGGED_" + up, "false"),
                ("LED_TAGGED_" + up, "false")] + self._lists(now)

    # -- every tick ----------------------------------------------------------------------------

    def tick(self, now: float) -> List[Post]:
        """Boundary tags, ONFIELD/CANTAG on change (ONFIELD also every 10 s), the tagged lists."""
        posts: List[Post] = []
        for node in self.nodes.values():
            on = any(inside(poly, node.x, node.y) for poly in self.zones.values())
            if not on and not self.tagged.get(node.name):
                posts += self._tag(node.name, "tag_manager", None)  # scores for no team
            if self.onfield.get(node.name) != on:
                self.onfield[node.name] = on
                posts.append(("ONFIELD_" + node.name.upper(), "true" if on else "false"))
        if now - self._last_onfield_post >= ONFIELD_PERIOD:
            self._last_onfield_post = now
            posts += [("ONFIELD_" + n.upper(), "true" if on else "false")
                      for n, on in sorted(self.onfield.items())]
        return posts + self._lists(now)

    def may_tag_at(self, name: str) -> float:
        return self.last_tag.get(name, -1e300) + self.tag_min_interval

    def _lists(self, now: float) -> List[Post]:
        posts: List[Post] = []
        for name in sorted(self.nodes):
            can = not self.tagged.get(name) and now >= self.may_tag_at(name)
            if self.cantag.get(name) != can:
                self.cantag[name] = can
                posts.append(("CANTAG_" + name.upper(), "true" if can else "false"))
        summary = format_cantag_summary({n: self.may_tag_at(n) for n in self.nodes if now < self.may_tag_at(n)})
        if summary != self._last_cantag_summary:
            self._last_cantag_summary = summary
            posts.append(("CANTAG_SUMMARY", summary))
        return posts + [("TAGGED_VEHICLES", format_names(n for n, t in self.tagged.items() if t))]


@dataclass
class Flag:
    """One flag: its label is its team; ``owner`` is the vehicle holding it ('' at home)."""

    label: str
    x: float
    y: float
    range: float = 10.0
    width: float = 3.0
    owner: str = ""

    def spec(self, color: Optional[str] = None, marker: bool = False) -> str:
        parts = ["x=%s" % _num(self.x), "y=%s" % _num(self.y), "width=%s" % _num(self.width),
                 "range=%s" % _num(self.range), "primary_color=%s" % (color or self.label)]
        if marker:
            parts.append("secondary_color=black")
        parts.append("type=circle")
        if self.owner:
            parts.append("owner=" + self.owner)
        parts.append("label=" + self.label)
        return ",".join(parts)


@dataclass
class FlagRules:
    """uFldFlagManager: grabs, captures (goal posts and scores), resets, untag-at-home posts."""

    flags: List[Flag]
    start_time: float = 0.0
    nodes: Dict[str, Node] = field(default_factory=dict)
    tagged: set = field(default_factory=set)
    scores: Dict[str, int] = field(default_factory=dict)
    grabs: Dict[str, int] = field(default_factory=dict)
    near: Dict[str, bool] = field(default_factory=dict)
    at_home: Dict[str, bool] = field(default_factory=dict)
    _last_heartbeat: float = -1e300

    def flag_of(self, team: str) -> Optional[Flag]:
        return next((f for f in self.flags if f.label == team), None)

    def held_by(self, name: str) -> Optional[Flag]:
        return next((f for f in self.flags if f.owner == name), None)

    def summary(self) -> str:
        return " # ".join(f.spec() for f in self.flags)

    def startup(self) -> List[Post]:
        for f in self.flags:
            self.scores.setdefault(f.label, 0)
        return self._flag_posts() + self._score_posts()

    def _flag_posts(self) -> List[Post]:
        return [("%s_FLAG_GRABBED" % f.label.upper(), "true" if f.owner else "false")
                for f in self.flags] + [("FLAG_SUMMARY", self.summary())]

    def _score_posts(self) -> List[Post]:
        return [("%s_SCORES" % team.upper(), float(n)) for team, n in sorted(self.scores.items())]

    # -- inputs --------------------------------------------------------------------------------

    def node_report(self, text: str) -> List[Post]:
        node = node_from_report(text)
        if node is not None:
            self.nodes[node.name] = node
        return []

    def tagged_vehicles(self, text: str) -> None:
        self.tagged = set(parse_names(text))

    def grab(self, vname: str, community: str) -> List[Post]:
        """FLAG_GRAB_REQUEST=vname=<V>, from community ``community`` (must be V)."""
        name = vname.strip().lower()
        node = self.nodes.get(name)
        reason = ""
        if not name or (community and community.lower() != name):
            reason = "invalid_vehicle_name"
        elif node is None:
            reason = "name_unknown_to_flag_manager"
        elif self.held_by(name) is not None:
            reason = "%s_already_has_a_flag" % name
        elif name in self.tagged:
            reason = "%s_is_tagged" % name
        if reason:
            return self._deny(name, reason, reason)
        candidates = [f for f in self.flags if f.label != node.team and not f.owner
                      and math.hypot(f.x - node.x, f.y - node.y) <= f.range]
        if not candidates:
            return self._deny(name, "no one in range", "no_one_in_range")
        flag = min(candidates, key=lambda f: math.hypot(f.x - node.x, f.y - node.y))
        flag.owner = name
        self.grabs[node.team] = self.grabs.get(node.team, 0) + 1
        return ([("HAS_FLAG_" + name.upper(), "true"),
                 ("SAY_MOOS", "file=sounds/grab_post_%s.wav" % name),
                 ("SAY_MOOS_ALL", "file=sounds/grab_post_%s.wav" % name),
                 ("LED_HAVE_FLAG_" + name.upper(), "true")] + self._flag_posts()
                + [("VIEW_MARKER", flag.spec("white", marker=True)),
                   ("FLAG_GRAB_REPORT", format_grab_report(grabbed=flag.label))])

    @staticmethod
    def _deny(name: str, reason: str, sound: str) -> List[Post]:
        wav = "file=sounds/deny_post_%s.wav" % sound
        posts: List[Post] = [("SAY_MOOS", wav)]
        if name:
            posts.append(("SAY_MOOS_" + name.upper(), wav))
        return posts + [("FLAG_GRAB_REPORT", format_grab_report(reason=reason))]

    def reset(self, text: str) -> List[Post]:
        """FLAG_RESET=vname=<V> (V's flag goes home) or FLAG_RESET=all."""
        key, _, value = text.partition("=")
        value = value.strip().lower()
        if key.strip().lower() == "all" or value == "all":
            held = [f for f in self.flags if f.owner]
            if not held:
                return []
            for f in held:
                f.owner = ""
            return [("HAS_FLAG_ALL", "false")] + self._flag_posts()
        flag = self.held_by(value)
        if flag is None:
            return []
        flag.owner = ""
        return self._lose(value, flag) + self._flag_posts()

    def _lose(self, name: str, flag: Flag) -> List[Post]:
        wav = "file=sounds/lose_post_%s.wav" % flag.label
        return [("HAS_FLAG_" + name.upper(), "false"), ("SAY_MOOS", wav), ("SAY_MOOS_ALL", wav),
                ("VIEW_MARKER", flag.spec(marker=True)), ("LED_HAVE_FLAG_SYSTEM", "false")]

    # -- every tick ----------------------------------------------------------------------------

    def tick(self, now: float) -> List[Post]:
        """Captures, untag-at-home, in-flag-zone LEDs, heartbeat."""
        posts: List[Post] = []
        for node in list(self.nodes.values()):
            own = self.flag_of(node.team)
            if own is None:
                continue
            d_home = math.hypot(own.x - node.x, own.y - node.y)
            held = self.held_by(node.name)
            if held is not None and d_home < own.range:
                posts += self._capture(node, held, now)
            home = node.name in self.tagged and d_home < own.range  # strictly inside, as the real manager
            if home and not self.at_home.get(node.name):
                posts += [("UNTAG_REQUEST", "vname=" + node.name)] * 2
                posts.append(("FLAG_RESET", "vname=" + node.name))
            self.at_home[node.name] = home
            near = any(f.label != node.team and math.hypot(f.x - node.x, f.y - node.y) <= f.range
                       for f in self.flags)
            if self.near.get(node.name, False) != near:
                self.near[node.name] = near
                wav = "file=sounds/%s.wav" % ("shipbell" if near else "buzzer")
                posts += [("SAY_MOOS", wav), ("SAY_MOOS_" + node.name.upper(), wav),
                          ("LED_IN_FLAG_ZONE_" + node.name.upper(), "true" if near else "false")]
        if now - self._last_heartbeat >= HEARTBEAT_PERIOD:
            self._last_heartbeat = now
            posts.append(("UFMG_HEARTBEAT", float(round(now % 100000.0))))
        return posts

    def _capture(self, node: Node, flag: Flag, now: float) -> List[Post]:
        flag.owner = ""
        self.scores[node.team] = self.scores.get(node.team, 0) + 1
        up = node.name.upper()
        goal = "file=sounds/goal_post_%s.wav" % node.team
        return (self._lose(node.name, flag)
                + [("SAY_MOOS", goal), ("SAY_MOOS_ALL", goal), ("LED_HAVE_FLAG_" + up, "false"),
                   ("CTF_GOAL", format_goal(node.name, node.team, flag.label, now))]
                + self._flag_posts() + self._score_posts())
