"""Formats of the variables a MOOSDB publishes about itself (moos_protocol.md §3.6, Appendix B.5).

Tools such as uMS, pLogger and our field tools parse these strings, so the layouts follow what the
real core-moos DB wrote in captured sessions, down to the trailing commas and column widths.
"""
import time
from typing import Dict, Iterable, Sequence, Tuple

DB_TIME = "DB_TIME"
DB_UPTIME = "DB_UPTIME"
DB_CLIENTS = "DB_CLIENTS"
DB_EVENT = "DB_EVENT"
DB_QOS = "DB_QOS"
DB_RWSUMMARY = "DB_RWSUMMARY"
DB_VARSUMMARY = "DB_VARSUMMARY"

DOUBLE_VARIABLES = (DB_TIME, DB_UPTIME)
STRING_VARIABLES = (DB_CLIENTS, DB_EVENT, DB_QOS, DB_RWSUMMARY, DB_VARSUMMARY)
# the writer the real DB shows for its own placeholders before their first refresh
PLACEHOLDER_WRITER = "MOOSDB#1"
NEVER_WRITTEN = "(write pending)"


class LatencyStats:
    """Notify latencies (ms) of one async client from its timing messages, for DB_QOS.

    max/min run over every sample; recent and average leave out the first one, which includes the
    connection set-up, so a client with a single sample shows ``0:x:x:0`` as the real DB does.
    """

    __slots__ = ("recent", "maximum", "minimum", "_sum", "_count")

    def __init__(self) -> None:
        self.recent = 0.0
        self.maximum = 0.0
        self.minimum = 1e9
        self._sum = 0.0
        self._count = 0

    def add(self, latency_ms: float) -> None:
        self.maximum = max(self.maximum, latency_ms)
        self.minimum = min(self.minimum, latency_ms)
        if self._count:
            self.recent = latency_ms
            self._sum += latency_ms
        self._count += 1

    @property
    def average(self) -> float:
        return self._sum / (self._count - 1) if self._count > 1 else 0.0

    def __str__(self) -> str:
        return f"{self.recent:g}:{self.maximum:g}:{self.minimum:g}:{self.average:g}"


def clients_text(names_newest_first: Iterable[str]) -> str:
    """DB_CLIENTS: every name followed by a comma (``beta_sync,alpha_async,``)."""
    return "".join(f"{name}," for name in names_newest_first)


def qos_text(stats: Dict[str, LatencyStats]) -> str:
    """DB_QOS: ``name=recent:max:min:avg,`` per client, sorted by name."""
    return "".join(f"{name}={stats[name]}," for name in sorted(stats))


def rw_summary_text(entries: Sequence[Tuple[str, Sequence[str], Sequence[str]]]) -> str:
    """DB_RWSUMMARY: ``name=sub1:sub2&pub1:pub2`` per (name, subscribed, published), comma-joined."""
    return ",".join(f"{name}={':'.join(subs)}&{':'.join(pubs)}" for name, subs, pubs in entries)


def proc_summary_text(name: str, subscribed: Sequence[str], published: Sequence[str]) -> str:
    """PROC_SUMMARY reply: ``name:SUBSCRIBED=,a,b,PUBLISHED=,c,d``."""
    subs = "".join(f",{s}" for s in subscribed)
    pubs = "".join(f",{p}" for p in published)
    return f"{name}:SUBSCRIBED={subs},PUBLISHED={pubs}"


def value_text(data_type: str, double: float, string: bytes) -> str:
    """The value column of DB_VARSUMMARY: doubles to 1 decimal, long strings cut, binary sized."""
    if data_type == "D":
        return f"{double:.1f}"
    if data_type == "B":
        return f"*binary* {_size_text(len(string))}"
    if data_type == "S":
        text = string.decode("utf-8", "replace")
        return text if len(text) <= 25 else text[:22] + "..."
    return ""


def _size_text(n: int) -> str:
    if n < 1024:
        return f"{n} B"
    if n < 1024 ** 2:
        return f"{n / 1024:.3f} KB"
    return f"{n / 1024 ** 2:.3f} MB"


def clock_text(wall_time: float) -> str:
    """Local wall-clock ``HH:MM:SS.mmm``."""
    stamp = time.localtime(wall_time)
    return time.strftime("%H:%M:%S", stamp) + f".{int(wall_time * 1000) % 1000:03d}"


def var_summary_line(name: str, wall_time: float, writer: str, rate_hz: float, data_type: str,
                     value: str) -> str:
    """One DB_VARSUMMARY line: name, time and writer in 21-character columns, rate, type, value."""
    return f"{name:<20} {clock_text(wall_time):<20} {writer:<20} {rate_hz:.1f} Hz {data_type}  {value}"

