"""One log's rows on the game clock: de-duplicated, time-sorted, looked up by variable.

pLogger's wildcard logging repeats lines and bridged messages keep their posting time, so rows are
de-duplicated on (time, var, source, value) and sorted (real_ctf_game/README.md §6.1). Times become
seconds since the game's clock origin (``FieldGame.t0``: the shoreside LOGSTART), so every log of a
game lines up on LOGSTART + t. The file line of each row is kept so bad values can be named.
"""
from typing import Dict, Iterator, List, Tuple

import numpy as np

from moos_missions.moos.alog_columns import ALogColumns

from .discover import FieldLog


class LogRows:
    """A FieldLog's rows in time order, with per-variable lookups."""

    def __init__(self, log: FieldLog, t0: float) -> None:
        cols = log.columns
        assert cols is not None
        self.log = log
        self.file = log.alog
        line_of_row = _line_numbers(cols)
        keep = cols.first_of_duplicates()
        order = keep[np.argsort(cols.time[keep], kind="stable")]
        self.cols: ALogColumns = cols.take(order)
        self.line = line_of_row[order]
        self.time = self.cols.time + (cols.header.logstart - t0)
        self._text_index = np.cumsum(~self.cols.is_double) - 1
        self._rows: Dict[int, np.ndarray] = {}
        codes = self.cols.var
        if len(codes):
            by_code = np.argsort(codes, kind="stable")
            bounds = np.flatnonzero(np.diff(codes[by_code])) + 1
            for group in np.split(by_code, bounds):
                self._rows[int(codes[group[0]])] = group

    @property
    def variables(self) -> List[str]:
        return [self.cols.var_names[c] for c in self._rows]

    def rows(self, var: str) -> np.ndarray:
        """Row indices (time order) of one variable; empty when never logged."""
        return self._rows.get(self.cols.var_code(var), np.zeros(0, dtype=np.int64))

    def doubles(self, var: str) -> Tuple[np.ndarray, np.ndarray]:
        """(time, value) of a variable's double rows."""
        rows = self.rows(var)
        rows = rows[self.cols.is_double[rows]]
        return self.time[rows], self.cols.double[rows]

    def strings(self, var: str) -> Tuple[np.ndarray, List[str], np.ndarray]:
        """(time, values, file lines) of a variable's string rows."""
        rows = self.rows(var)
        rows = rows[~self.cols.is_double[rows]]
        return self.time[rows], list(self.cols.strings[self._text_index[rows]]), self.line[rows]

    def sources(self, rows: np.ndarray) -> List[str]:
        """The app (without aux) that posted each row."""
        names = self.cols.src_names
        return [names[c] for c in self.cols.src[rows].tolist()]

    def value_strings(self) -> Iterator[str]:
        """Every row's value as text (doubles as MOOS prints them), in row order."""
        text = iter(self.cols.strings)
        for is_double, value in zip(self.cols.is_double.tolist(), self.cols.double.tolist()):
            yield repr(value) if is_double else next(text)

    def where(self, row: int) -> str:
        return f"{self.file}:{int(self.line[row])}"


def _line_numbers(cols: ALogColumns) -> np.ndarray:
    """File line of each row: header lines, then one line per row, skipping the damaged ones."""
    n = len(cols)
    bad = np.array(sorted({p.line for p in cols.problems}), dtype=np.int64)
    first = cols.header.lines + 1
    candidates = np.arange(first, first + n + len(bad), dtype=np.int64)
    if len(bad):
        candidates = candidates[~np.isin(candidates, bad)]
    return candidates[:n]
