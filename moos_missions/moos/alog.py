"""pLogger ``.alog`` files: a streaming record reader and a fast columnar reader.

An alog line is ``TIME VAR SOURCE VALUE`` (moos_protocol.md §6.3): TIME is seconds since the
header's LOGSTART, SOURCE is ``app`` or ``app:aux``, and VALUE is everything after the source's
padding. pLogger prints doubles fixed-point padded to 12 columns and strings raw with one
trailing space, so a value is a double exactly when it looks numeric the way MOOS-IvP's
lib_logutils decides it (§6.4). Files are not time-ordered and repeat lines (pLogger
re-registration), so the reader keeps file order and offers sorting and de-duplication
separately. Damaged lines (truncated, a multi-line value's continuation, garbage) are reported
with their line numbers and never stop the good lines from being read.

This module is the format and the streaming reader; ``alog_columns`` is the fast columnar
reader, which agrees with this one record for record.
"""
import gzip
import itertools
import math
import os
import re
import warnings
import zlib
from typing import IO, Iterator, List, NamedTuple, Optional, Tuple, Union

PathLike = Union[str, "os.PathLike[str]"]

BINARY_OPEN = "<MOOS_BINARY>"
_BINARY_RE = re.compile(r"<MOOS_BINARY>File=(.*),Offset=(\d+),Bytes=(\d+)</MOOS_BINARY>$")
_ENCODING = "utf-8"
_ERRORS = "surrogateescape"  # MOOS strings are bytes; keep undecodable ones round-trippable

# Fields are separated by runs of blanks; like MI's parser we split on space and tab, and we also
# treat the other control bytes as blanks so that the numpy reader can test ``byte <= 0x20``.
_SEP = rb"[\x00-\x09\x0b-\x20]+"
_TOKEN = rb"([^\x00-\x20]+)"
# MI's numeric rule: digits, at most one '.', an optional leading sign; no exponent.
_NUM = rb"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)"
_HEAD = rb"(-?[0-9]+(?:\.[0-9]*)?)" + _SEP + _TOKEN + _SEP + _TOKEN + _SEP
# groups: time, var, source, double as written (with its padding), string value
_LINE_PLAIN = _HEAD + rb"(?:(" + _NUM + rb" *)|([^\n]*))$"
# with MarkDataType=true pLogger prefixes values with D: or S:
_LINE_MARKED = _HEAD + rb"(?:D:(" + _NUM + rb" *)|(?:S:)?([^\n]*))$"


class BinaryRef(NamedTuple):
    """Where a binary message's payload sits in the session's ``.blog`` file."""

    file: str
    offset: int
    nbytes: int


class ALogRecord(NamedTuple):
    """One logged message. ``value`` is a float (double), str (string) or BinaryRef (binary)."""

    time: float
    var: str
    src: str
    src_aux: str
    value: Union[float, str, BinaryRef]
    line: int

    @property
    def kind(self) -> str:
        """MOOS data type letter: 'D', 'S' or 'B'."""
        if isinstance(self.value, float):
            return "D"
        return "B" if isinstance(self.value, BinaryRef) else "S"


class ALogProblem(NamedTuple):
    """A line the reader could not use, with the reason and the start of its text."""

    line: int
    reason: str
    text: str

    def __str__(self) -> str:
        return f"line {self.line}: {self.reason}: {self.text!r}"


class ALogHeader(NamedTuple):
    """The ``%%`` block pLogger writes first (§6.2), and how many lines it took.

    ``logstart`` is 0.0 when the header has none, NaN when it is not a number.
    """

    log_file: str = ""
    opened_on: str = ""
    logstart: float = 0.0
    datatype_marking: bool = False
    lines: int = 0


# what reading a damaged or cut-short .alog.gz raises (a log copied while pLogger was writing)
TRUNCATED = (EOFError, zlib.error, gzip.BadGzipFile)


def cut_short(line: int, exc: BaseException) -> ALogProblem:
    """The problem reported when a compressed log ends early; the lines before it are kept."""
    return ALogProblem(line, "the compressed file ends early, the rest is lost (%s)" % exc, "")


def unterminated(line: int, text: bytes) -> ALogProblem:
    """The problem reported for a last line without its newline: cut short while being written,
    so its value may be incomplete; it is dropped rather than trusted."""
    return ALogProblem(line, "last line has no newline (cut short while being written)", decode(text[:80]))


def open_alog(path: PathLike) -> IO[bytes]:
    """Open an alog for binary reading, un-gzipping ``.alog.gz`` (or any gzip stream) on the fly."""
    raw = open(path, "rb")
    if raw.peek(2)[:2] == b"\x1f\x8b":
        raw.close()
        return gzip.open(path, "rb")  # type: ignore[return-value]
    return raw


def parse_header(lines: List[bytes]) -> Tuple[ALogHeader, List[ALogProblem]]:
    """The header fields of the leading ``%`` lines (LOGSTART is never taken from the date).

    A LOGSTART that is not a number gives NaN and a problem naming its line.
    """
    log_file, opened_on, logstart, marking = "", "", 0.0, False
    problems = []
    for number, raw in enumerate(lines, 1):
        text = raw.decode(_ENCODING, _ERRORS).rstrip("\r\n")
        body = text.lstrip("%").strip()
        if body.startswith("LOG FILE:"):
            log_file = body[len("LOG FILE:"):].strip()
        elif body.startswith("FILE OPENED ON"):
            opened_on = body[len("FILE OPENED ON"):].strip()
        elif body.startswith("LOGSTART"):
            try:
                logstart = float(body.split()[1])
            except (IndexError, ValueError):
                logstart = math.nan
                problems.append(ALogProblem(number, "header: LOGSTART is not a number", text[:80]))
        elif body.startswith("DATATYPE MARKING ON"):
            marking = True
    return ALogHeader(log_file, opened_on, logstart, marking, len(lines)), problems


def read_header_lines(stream: IO[bytes]) -> Tuple[ALogHeader, bytes, List[ALogProblem]]:
    """Consume the leading ``%`` lines: the header, the bytes read past it, and its problems."""
    lines: List[bytes] = []
    while True:
        line = stream.readline()
        if not line.startswith(b"%"):
            header, problems = parse_header(lines)
            return header, line, problems
        lines.append(line)


def line_regex(header: ALogHeader) -> "re.Pattern[bytes]":
    """The regex matching one data line (without its newline) of a log with this header.

    Groups: time, var, source, double as written (padding included) or None, string value.
    """
    return re.compile(_LINE_MARKED if header.datatype_marking else _LINE_PLAIN)


def diagnose(line: bytes) -> str:
    """Why a non-blank, non-comment line is not a data line."""
    if not line[:1].isdigit() and not (line[:1] == b"-" and line[1:2].isdigit()):
        return "does not start with a time (continuation of a multi-line value, or damaged)"
    if len(line.split()) < 3:
        return "incomplete line: needs TIME VAR SOURCE VALUE"
    return "time is not a number"


def split_source(token: str) -> Tuple[str, str]:
    """``app:aux`` -> (app, aux), split at the first ':' as MI's getSourceNameNoAux does."""
    src, _, aux = token.partition(":")
    return src, aux


def string_value(text: str) -> Union[str, BinaryRef]:
    """A string value, or the BinaryRef its ``<MOOS_BINARY>`` placeholder stands for."""
    if text.startswith(BINARY_OPEN):
        match = _BINARY_RE.match(text)
        if match:
            return BinaryRef(match.group(1), int(match.group(2)), int(match.group(3)))
    return text


def decode(token: bytes) -> str:
    """Bytes from a log as str; undecodable bytes survive as surrogates."""
    return token.decode(_ENCODING, _ERRORS)


def report_problems(problems: Optional[List[ALogProblem]], found: List[ALogProblem], where: str) -> None:
    if problems is not None:
        problems.extend(found)
    elif found:
        shown = ", ".join(str(p.line) for p in found[:10])
        more = "" if len(found) <= 10 else f" (+{len(found) - 10} more)"
        warnings.warn(f"{where}: skipped {len(found)} damaged line(s): {shown}{more}", stacklevel=3)


def iter_records(path: PathLike, problems: Optional[List[ALogProblem]] = None) -> Iterator[ALogRecord]:
    """Yield the alog's records in file order, one line at a time (constant memory).

    Damaged lines are appended to ``problems`` if given, otherwise summarised in one warning at
    the end; reading always continues past them.
    """
    found: List[ALogProblem] = []
    lineno = 0
    with open_alog(path) as stream:
        try:
            header, first, header_problems = read_header_lines(stream)
            found.extend(header_problems)
            match = line_regex(header).match
            lineno = header.lines
            for raw in itertools.chain((first,), stream) if first else ():
                lineno += 1
                if not raw.endswith(b"\n"):
                    found.append(unterminated(lineno, raw))
                    break
                line = raw[:-1]
                m = match(line)
                if m is None:
                    if line.strip() and not line.startswith(b"%"):
                        found.append(ALogProblem(lineno, diagnose(line), decode(line[:80])))
                    continue
                time, var, src_token, double_raw, text = m.groups()
                src, aux = split_source(decode(src_token))
                if double_raw is not None:
                    value: Union[float, str, BinaryRef] = float(double_raw)
                else:
                    value = string_value(decode(text[:-1] if text.endswith(b" ") else text))
                yield ALogRecord(float(time), decode(var), src, aux, value, lineno)
        except TRUNCATED as exc:
            found.append(cut_short(lineno + 1, exc))
    report_problems(problems, found, str(path))


BANNER_ROW = "%" * 59


def format_header(log_file: str, logstart: float, opened_on: str = "Thu Jan  1 00:00:00 1970",
                  datatype_marking: bool = False) -> str:
    """The header block pLogger opens every log with (§6.2): LOGSTART with 16 significant digits.

    ``opened_on`` defaults to the epoch date core-moos has printed since 2014.
    """
    lines = [BANNER_ROW, f"%% LOG FILE:       {log_file}", f"%% FILE OPENED ON  {opened_on}",
             f"%% LOGSTART        {logstart:>20.16g}"]
    if datatype_marking:
        lines.append("%% DATATYPE MARKING ON")
    lines.append(BANNER_ROW)
    return "\n".join(lines) + "\n"


def format_value(value: Union[float, str, BinaryRef], precision: int = 5) -> str:
    """VALUE as pLogger writes it: doubles fixed-point padded to 12, strings with a trailing space."""
    if isinstance(value, BinaryRef):
        return f"{BINARY_OPEN}File={value.file},Offset={value.offset},Bytes={value.nbytes}</MOOS_BINARY>"
    if isinstance(value, float):
        return f"{value:<12.{precision}f} "
    return f"{value} "


def format_line(time: float, var: str, source: str, value: Union[float, str, BinaryRef],
                precision: int = 5, mark_type: bool = False) -> str:
    """One alog line (newline included): TIME (5 decimals, 15 wide), VAR (20), SOURCE (15), VALUE.

    ``mark_type`` prefixes the value with ``D:`` or ``S:`` as pLogger's MarkDataType does.
    """
    mark = ("D:" if isinstance(value, float) else "S:") if mark_type else ""
    return f"{time:<15.5f} {var:<20} {source:<15} {mark}{format_value(value, precision)}\n"


def read_header(path: PathLike) -> ALogHeader:
    """Only the header: cheap, for LOGSTART when lining up several logs."""
    with open_alog(path) as stream:
        return read_header_lines(stream)[0]
