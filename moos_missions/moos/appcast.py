"""AppCasts: the status report MOOS-IvP apps post as ``APPCAST`` for uMAC and pMarineViewer.

An appcast is one string of ``param=value`` sections joined by ``!@#``; multi-line parts (the
report body, warnings, events) join their lines with ``!@``. The viewers split on those separators
and ignore sections they do not know, so section order is free. Viewers ask for appcasts with
``APPCAST_REQ = node=<community>,app=<name>,duration=<s>,key=<viewer>,thresh=<any|run_warning>``;
an app appcasts while any request is unexpired (at most 30 s), on its first iteration, and whenever
a configuration warning is new.
"""
from collections import OrderedDict, deque
from typing import Deque, Dict, List, NamedTuple, Optional

OUTER = "!@#"
INNER = "!@"
MAX_EVENTS = 8
MAX_RUN_WARNINGS = 10  # distinct texts; later ones are counted as "Other Run Warnings"
MAX_CONFIG_WARNINGS = 100
MAX_REQUEST_DURATION = 30.0
OTHER_RUN_WARNINGS = "Other Run Warnings"


class AppCast:
    """What one app reports: a free-form body, warnings and recent events."""

    def __init__(self, proc: str = "", node: str = "", max_events: int = MAX_EVENTS) -> None:
        self.proc = proc
        self.node = node
        self.iteration = 0
        self.messages = ""
        self.config_warnings: List[str] = []
        self.events: Deque[str] = deque(maxlen=max_events)
        self.run_warnings: Dict[str, int] = OrderedDict()
        self.run_warning_total = 0

    def event(self, text: str, timestamp: Optional[float] = None) -> None:
        """Remember an event; ``timestamp`` is seconds since app start, shown as ``[12.34]: ``."""
        self.events.append(text if timestamp is None else "[%.2f]: %s" % (timestamp, text))

    def config_warning(self, text: str) -> None:
        if text and len(self.config_warnings) <= MAX_CONFIG_WARNINGS:
            self.config_warnings.append(text)

    def run_warning(self, text: str) -> None:
        """Count a runtime warning; identical texts share one line with a count."""
        if not text:
            return
        if text not in self.run_warnings and len(self.run_warnings) >= MAX_RUN_WARNINGS:
            text = OTHER_RUN_WARNINGS
        self.run_warnings[text] = self.run_warnings.get(text, 0) + 1
        self.run_warning_total += 1

    def retract_run_warning(self, text: str) -> bool:
        """Withdraw a warning that no longer holds; True if it was there."""
        count = self.run_warnings.pop(text, None)
        if count is None:
            return False
        self.run_warning_total = max(0, self.run_warning_total - count)
        return True

    def to_string(self) -> str:
        """The APPCAST value."""
        parts = ["proc=" + self.proc]
        if self.node:
            parts.append("node=" + self.node)
        parts.append("iter=%d" % self.iteration)
        body = self.messages.split("\n")
        if body and body[-1] == "":
            body.pop()
        parts.append("messages=" + "".join(line + INNER for line in body))
        if self.config_warnings:
            parts.append("config_warnings=" + INNER.join(self.config_warnings))
        parts.append("events_total=%d" % len(self.events))
        if self.events:
            parts.append("events=" + INNER.join(self.events))
        parts.append("run_warning_total=%d" % self.run_warning_total)
        if self.run_warnings:
            parts.append("run_warnings=" + INNER.join("%d:%s" % (count, text) for text, count
                                                       in self.run_warnings.items()))
        return OUTER.join(parts)

    @classmethod
    def parse(cls, value: str) -> "AppCast":
        """Rebuild an appcast from an APPCAST value, as uMAC does (unknown sections ignored)."""
        cast = cls(max_events=1000)
        for section in value.split(OUTER):
            param, _, text = section.partition("=")
            param, text = param.strip(), text.strip()
            items = [item.strip() for item in text.split(INNER)] if text else []
            if param == "proc":
                cast.proc = text
            elif param == "node":
                cast.node = text
            elif param == "iter":
                cast.iteration = int(text) if text.isdigit() else 0
            elif param == "messages":
                chunks = text.split(INNER)
                if text.endswith(INNER):
                    chunks.pop()
                cast.messages = "".join(chunk + "\n" for chunk in chunks) if text else ""
            elif param == "config_warnings":
                cast.config_warnings = [i for i in items if i]
            elif param == "events":
                cast.events.extend(i for i in items if i)
            elif param == "run_warning_total":
                cast.run_warning_total = int(text) if text.isdigit() else 0
            elif param == "run_warnings":
                for item in items:
                    count, _, warning = item.partition(":")
                    count = count.strip()
                    cast.run_warnings[warning.strip()] = int(count) if count.isdigit() else 0
        return cast

    def report(self) -> str:
        """The appcast as an AppCasting app prints it on its terminal."""
        title = "%s %s" % (self.proc, self.node)
        tail = "%d/%d(%d)" % (len(self.config_warnings), self.run_warning_total, self.iteration)
        lines = ["=" * 62, title + " " * max(0, 62 - len(title) - len(tail)) + tail, "=" * 62]
        if self.config_warnings:
            lines.append("Configuration Warnings: %d" % len(self.config_warnings))
            lines += [" [%d of %d]: %s" % (i, len(self.config_warnings), w)
                      for i, w in enumerate(self.config_warnings, 1)]
            lines.append("")
        if self.run_warning_total:
            lines.append("Runtime Warnings: %d" % self.run_warning_total)
            lines += [" [%d]: %s" % (count, text) for text, count in self.run_warnings.items()]
            lines.append("")
        lines.append(self.messages)
        if self.events:
            lines += ["=" * 67, "Most Recent Events (%d):" % len(self.events), "=" * 67]
            lines += list(reversed(self.events))
        return "\n".join(lines)


class AppCastRequest(NamedTuple):
    """One parsed ``APPCAST_REQ``."""

    node: str
    app: str
    duration: float
    key: str
    thresh: str


def _fields(value: str) -> Dict[str, str]:
    fields = {}
    for pair in value.split(","):
        param, _, text = pair.partition("=")
        fields[param.strip().upper()] = text.strip()
    return fields


def _duration(fields: Dict[str, str], default: float) -> float:
    try:
        duration = float(fields.get("DURATION", default))
    except ValueError:
        duration = default
    return min(max(duration, 0.0), MAX_REQUEST_DURATION)


def parse_request(value: str) -> Optional[AppCastRequest]:
    """Parse an APPCAST_REQ value; None when it has no ``key`` (such requests are ignored)."""
    fields = _fields(value)
    if not fields.get("KEY"):
        return None
    return AppCastRequest(fields.get("NODE", ""), fields.get("APP", ""), _duration(fields, 0.0),
                          fields["KEY"], fields.get("THRESH", "any") or "any")


def loadcast_duration(value: str, default: float) -> float:
    """MOOS seconds a LOADCAST_REQ keeps ITER_GAP/ITER_LEN coming: its ``duration=`` or ``default``."""
    return _duration(_fields(value), default)


class AppCastRequests:
    """The unexpired requests addressed to one app, keyed by the asking viewer."""

    def __init__(self, node: str, app: str) -> None:
        self.node = node
        self.app = app
        self._requests: Dict[str, AppCastRequest] = {}
        self._started: Dict[str, float] = {}

    def handle(self, value: str, now: float) -> bool:
        """Take an APPCAST_REQ; True if it was for this app (``node``/``app`` match or ``all``)."""
        request = parse_request(value)
        if request is None or request.node not in (self.node, "all") \
                or request.app not in (self.app, "all"):
            return False
        self._requests[request.key] = request
        self._started[request.key] = now
        return True

    def wanted(self, now: float, new_run_warning: bool) -> bool:
        """True while some viewer's request is live (``run_warning`` ones only on a new warning)."""
        for key, request in self._requests.items():
            if now - self._started[key] < request.duration:
                if request.thresh == "any" or (request.thresh == "run_warning"
                                               and new_run_warning):
                    return True
        return False
