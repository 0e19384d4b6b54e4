"""MOOS-IvP ``alogscan``: a per-variable summary of an alog, printed exactly as alogscan prints it.

Operators know alogscan's table, and its numbers are the check that our reader sees what MI's
tools see, so this reproduces its rules (moos_protocol.md §6.4-6.5), including the odd ones:

* only lines whose time starts with a digit and whose value is not blank count (negative times,
  continuation lines and empty strings are skipped);
* a variable's Start/Stop are the times of its first and last line *in file order*;
* Chars adds up len(var) + len(source) + len(value as written, padding included);
* the source shown is the app, plus ``:<behaviour>`` for pHelmIvP (its aux minus the iteration);
* a source joins a variable's list unless it is a *substring* of the list so far;
* the default order is by first source then variable name (``--sort=proc``).
"""
from typing import Dict, List, NamedTuple, Optional, Tuple

import numpy as np

from .alog import PathLike
from .alog_columns import ALogColumns, read_columns

SORT_KEYS = ("proc", "vars", "start", "stop", "chars", "lines")


class VarSummary(NamedTuple):
    """One row of the report."""

    var: str
    lines: int
    chars: int
    start: float
    stop: float
    sources: str  # comma separated, first-seen order


class ScanReport(NamedTuple):
    """alogscan's numbers for one file, variables in first-seen order."""

    variables: List[VarSummary]

    @property
    def total_chars(self) -> int:
        return sum(v.chars for v in self.variables)

    @property
    def start(self) -> float:
        return min((v.start for v in self.variables), default=0.0)

    @property
    def stop(self) -> float:
        return max([0.0] + [v.stop for v in self.variables])

    @property
    def data_rate(self) -> float:
        """Characters per second over the logged span."""
        span = self.stop - self.start
        return self.total_chars / span if span > 0 else 0.0


def helm_source(src: str, aux: str) -> str:
    """The source as alogscan shows it: ``pHelmIvP:<bhv>`` for the helm, the bare app otherwise."""
    if src != "pHelmIvP" or not aux:
        return src
    if ":" in aux:
        behaviour = aux.split(":", 1)[1]
        return f"{src}:{behaviour}" if behaviour else src
    return f"{src}:{aux}"


def scan_columns(cols: ALogColumns, aux: bool = True) -> ScanReport:
    """Summarise already-read columns; ``aux=False`` is alogscan's ``--noaux`` (bare app names)."""
    # value_chars is 0 exactly when nothing but blanks followed the source
    counted = ~np.signbit(cols.time) & (cols.value_chars > 0)
    rows = np.flatnonzero(counted)
    # each distinct (app, aux) pair named once: helm auxes carry the iteration, so pairs are many
    n_aux = max(1, len(cols.aux_names))
    pairs, pair_of_row = np.unique(cols.src[rows].astype(np.int64) * n_aux + cols.aux[rows], return_inverse=True)
    apps, auxes = np.divmod(pairs, n_aux)
    shown = [helm_source(cols.src_names[s], cols.aux_names[a]) if aux else cols.src_names[s]
             for s, a in zip(apps.tolist(), auxes.tolist())]
    shown_names = sorted(set(shown))
    shown_code = {name: i for i, name in enumerate(shown_names)}
    source = np.fromiter(map(shown_code.__getitem__, shown), dtype=np.int64, count=len(shown))[pair_of_row.ravel()]
    var = cols.var[rows]
    n_vars = len(cols.var_names)
    name_len = np.array([len(v) for v in cols.var_names], dtype=np.int64)
    source_len = np.array([len(v) for v in shown_names], dtype=np.int64)
    chars = name_len[var] + source_len[source] + cols.value_chars[rows]
    lines = np.bincount(var, minlength=n_vars)
    char_sum = np.bincount(var, weights=chars, minlength=n_vars)
    first, last = _first_and_last(var, n_vars)
    times = cols.time[rows]
    # each (variable, source) pair once, in file order: the substring rule then acts as on lines
    pair_first, _ = _first_and_last(var.astype(np.int64) * max(1, len(shown_names)) + source,
                                    n_vars * max(1, len(shown_names)))
    sources: Dict[int, str] = {}
    for i in np.sort(pair_first[pair_first < len(var)]).tolist():
        v, name = int(var[i]), shown_names[int(source[i])]
        listed = sources.get(v)
        if listed is None:
            sources[v] = name
        elif name not in listed:
            sources[v] = listed + "," + name
    seen = np.flatnonzero(lines)
    order = seen[np.argsort(first[seen], kind="stable")]
    return ScanReport([
        VarSummary(cols.var_names[v], int(lines[v]), int(char_sum[v]), float(times[first[v]]),
                   float(times[last[v]]), sources[v])
        for v in order.tolist()])


def _first_and_last(codes: np.ndarray, n: int) -> Tuple[np.ndarray, np.ndarray]:
    """The first and last row of each code in 0..n-1 (len(codes) and -1 for codes never seen), in O(rows)."""
    rows = np.arange(len(codes))
    first, last = np.full(n, len(codes)), np.full(n, -1)
    np.minimum.at(first, codes, rows)
    np.maximum.at(last, codes, rows)
    return first, last


def scan(path: PathLike, aux: bool = True) -> ScanReport:
    """Read an alog (or .alog.gz) and summarise it as alogscan does."""
    return scan_columns(read_columns(path, problems=[]), aux=aux)


def sorted_variables(report: ScanReport, key: str = "proc", reverse: bool = False) -> List[VarSummary]:
    """The rows in one of alogscan's orders (all stable, as its bubble sorts are)."""
    if key not in SORT_KEYS:
        raise ValueError(f"sort key {key!r}: expected one of {', '.join(SORT_KEYS)}")
    keyfunc = {
        "proc": lambda v: v.sources.split(",", 1)[0] + v.var,
        "vars": lambda v: v.var,
        "start": lambda v: v.start,
        "stop": lambda v: v.stop,
        "chars": lambda v: v.chars,
        "lines": lambda v: v.lines,
    }[key]
    return sorted(report.variables, key=keyfunc, reverse=reverse)


def _width(largest: float, extra: int, floor: int) -> int:
    """alogscan's column width: int(log10(largest)) + extra, at least floor."""
    if largest <= 0:
        return floor
    return max(floor, int(np.floor(np.log10(largest))) + extra)


def format_report(report: ScanReport, name: str, key: str = "proc", reverse: bool = False,
                  loglist: bool = False, rate_only: bool = False) -> str:
    """The text alogscan prints for a file it was given as ``name``."""
    out = [f"Scanning {name}"]
    if not report.variables:
        out.append("Empty log file - exiting.")
        return "\n".join(out) + "\n"
    rows = sorted_variables(report, key, reverse)
    if not rate_only:
        w_name = max(len(v.var) for v in rows)
        w_lines = _width(max(v.lines for v in rows), 2, 5)
        w_chars = _width(max(v.chars for v in rows), 4, 5)
        w_start = _width(max([0.0] + [v.start for v in rows]), 4, 6)
        w_stop = _width(report.stop, 4, 6)

        def line(*cells: str) -> str:
            var, lines, chars, start, stop, sources = cells
            return (f"{var:<{w_name}} {lines:>{w_lines}} {chars:>{w_chars}}  {start:>{w_start}}  "
                    f"{stop:>{w_stop}}  {sources}")

        out.append("")
        out.append(line("Variable Name", "Lines", "Chars", " Start", "  Stop", "Sources"))
        out.append(line("-------------", "-----", "-----", "------", "------", "-------"))
        for v in rows:
            out.append(line(v.var, str(v.lines), f"{v.chars:,}", f"{v.start:.2f}", f"{v.stop:.2f}", v.sources))
        out.append("-" * 50)
        out.append(f"Total variables: {len(rows)}")
        out.append(f"Start/Stop Time: {report.start:.2f} / {report.stop:.2f}")
    rate = report.data_rate
    out.append(f"Data Rate (chars/sec): {rate:.2f}  ({rate / 1000:.2f}K/sec)")
    if loglist:
        out.extend(["", "", f"List of Logged variables ({len(rows)})", "-" * 33])
        out.extend(f"  Log = {v.var}" for v in rows)
    return "\n".join(out) + "\n"


def scan_text(path: PathLike, name: Optional[str] = None, **options: object) -> str:
    """Scan ``path`` and format the report; ``name`` is the file name to print (default: path)."""
    return format_report(scan(path, aux=bool(options.pop("aux", True))), str(path) if name is None else name,
                         **options)  # type: ignore[arg-type]
