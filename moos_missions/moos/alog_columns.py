"""A whole alog as typed numpy columns, read at C speed for analysis.

Per-line Python (even ``re.findall``) costs about a microsecond a line, too slow for 60 MB
vehicle logs on a Raspberry Pi. So each multi-megabyte chunk is tokenised with numpy: newline
positions, blank/non-blank flips, ``searchsorted`` for each line's first flips, then fixed-width
byte windows (strided views): numbers are parsed from them exactly by integer arithmetic, and
variables and sources become int32 codes by hashing them. Lines this path cannot vouch for
(damaged, comments, very long tokens, a log written with MarkDataType) go through
``alog.line_regex`` one by one, so the result equals ``alog.iter_records`` record for record.
"""
import itertools
from typing import Dict, Iterator, List, Optional, Tuple

import numpy as np
from numpy.lib.stride_tricks import as_strided

from .alog import (BINARY_OPEN, TRUNCATED, ALogHeader, ALogProblem, ALogRecord, PathLike, cut_short, decode,
                   diagnose, line_regex, open_alog, read_header_lines, report_problems, string_value,
                   unterminated)

CHUNK_BYTES = 8 << 20
# widest variable and source the vectorised path takes (others go line by line)
_VAR_W, _SRC_W = 48, 64
_PAD = 64  # spare bytes after a chunk so that every window stays inside the buffer
_SPACE, _DOT, _MINUS, _PLUS = 32, 46, 45, 43
_BINARY_TAG = np.frombuffer(BINARY_OPEN.encode(), dtype=np.uint8)


class ALogColumns:
    """An alog's rows as columns, in file order.

    ``var``/``src``/``aux`` are int32 codes into ``var_names``/``src_names``/``aux_names``
    (first-seen order; ``src`` is the app, ``aux`` what followed its first ':'). ``double`` holds
    double rows' values and NaN elsewhere; ``is_double`` and ``is_binary`` say which rows are
    which. ``strings`` has one str per non-double row, in row order. ``value_chars`` counts each
    value's characters as written (padding and pLogger's trailing space included): the basis of
    MOOS-IvP alogscan's character totals.
    """

    def __init__(self, header: ALogHeader, time: np.ndarray, var: np.ndarray, var_names: List[str],
                 src: np.ndarray, src_names: List[str], aux: np.ndarray, aux_names: List[str],
                 double: np.ndarray, is_double: np.ndarray, is_binary: np.ndarray, strings: List[str],
                 value_chars: np.ndarray, problems: List[ALogProblem]) -> None:
        self.header = header
        self.time = time
        self.var, self.var_names = var, var_names
        self.src, self.src_names = src, src_names
        self.aux, self.aux_names = aux, aux_names
        self.double, self.is_double, self.is_binary = double, is_double, is_binary
        self.strings = strings
        self.value_chars = value_chars
        self.problems = problems

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @property
    def moos_time(self) -> np.ndarray:
        """LOGSTART + time: the posting MOOSTime, the common clock to line up several logs on."""
        return self.time + self.header.logstart

    @property
    def string_rows(self) -> np.ndarray:
        """Row index of each entry of ``strings``."""
        return np.flatnonzero(~self.is_double)

    def var_code(self, name: str) -> int:
        """Code of a variable, or -1 when the log never mentions it."""
        try:
            return self.var_names.index(name)
        except ValueError:
            return -1

    def series(self, name: str) -> Tuple[np.ndarray, np.ndarray]:
        """(time, value) of one variable's double rows, in file order."""
        rows = (self.var == self.var_code(name)) & self.is_double
        return self.time[rows], self.double[rows]

    def take(self, rows: np.ndarray) -> "ALogColumns":
        """A new ALogColumns holding ``rows`` (an index array), in that order."""
        rows = np.asarray(rows, dtype=np.int64)
        text_index = np.cumsum(~self.is_double) - 1
        strings = [self.strings[i] for i in text_index[rows[~self.is_double[rows]]].tolist()]
        return ALogColumns(self.header, self.time[rows], self.var[rows], self.var_names,
                           self.src[rows], self.src_names, self.aux[rows], self.aux_names,
                           self.double[rows], self.is_double[rows], self.is_binary[rows], strings,
                           self.value_chars[rows], self.problems)

    def sorted_by_time(self) -> "ALogColumns":
        """Rows in time order; ties keep file order (as alogsort does)."""
        return self.take(np.argsort(self.time, kind="stable"))

    def without_duplicates(self) -> "ALogColumns":
        """Drop rows repeating an earlier (time, var, src, aux, value), keeping the first.

        pLogger's wildcard re-registration writes such repeats (moos_protocol.md §6.3).
        """
        text_codes = np.zeros(len(self), dtype=np.int64)
        lookup = {s: i for i, s in enumerate(dict.fromkeys(self.strings))}
        text_codes[self.string_rows] = np.fromiter(map(lookup.__getitem__, self.strings),
                                                   dtype=np.int64, count=len(self.strings))
        keys = np.stack([self.time.view(np.int64), self.var, self.src, self.aux,
                         np.where(self.is_double, self.double, 0.0).view(np.int64),
                         text_codes, self.is_double], axis=1)
        _, first = np.unique(keys, axis=0, return_index=True)
        return self.take(np.sort(first))

    def records(self) -> Iterator[ALogRecord]:
        """The rows as ALogRecords (``line`` holds the row index), for code that wants objects."""
        text = iter(self.strings)
        rows = zip(self.time.tolist(), self.var.tolist(), self.src.tolist(), self.aux.tolist(),
                   self.double.tolist(), self.is_double.tolist())
        for i, (t, v, s, a, d, is_double) in enumerate(rows):
            value = d if is_double else string_value(next(text))
            yield ALogRecord(t, self.var_names[v], self.src_names[s], self.aux_names[a], value, i)


class _Codes:
    """Dense int32 codes for byte tokens, in first-seen order, shared by all chunks."""

    def __init__(self) -> None:
        self.index: Dict[bytes, int] = {}

    def of(self, token: bytes) -> int:
        return self.index.setdefault(token, len(self.index))

    def encode_windows(self, windows: np.ndarray) -> np.ndarray:
        """Codes of tokens held NUL-padded in the rows of a uint8 matrix (width a multiple of 8)."""
        words = windows.view(np.uint64)
        digest = words[:, 0] * np.uint64(0x9E3779B97F4A7C15)
        for j in range(1, words.shape[1]):
            digest = (digest ^ words[:, j]) * np.uint64(0xBF58476D1CE4E5B9)
        _, first, inverse = np.unique(digest, return_index=True, return_inverse=True)
        if not (words == words[first[inverse]]).all():  # a hash collision: do it exactly
            _, first, inverse = np.unique(windows.view(f"S{windows.shape[1]}").ravel(),
                                          return_index=True, return_inverse=True)
        order = np.argsort(first, kind="stable")  # first-seen order
        tokens = windows[first[order]].view(f"S{windows.shape[1]}").ravel().tolist()
        index = self.index
        fresh = [t for t in tokens if t not in index]
        index.update(zip(fresh, range(len(index), len(index) + len(fresh))))
        local = np.empty(len(first), dtype=np.int32)
        local[order] = np.fromiter(map(index.__getitem__, tokens), dtype=np.int32, count=len(tokens))
        return local[inverse.ravel()]

    def names(self) -> List[str]:
        return decode(b"\n".join(self.index)).split("\n") if self.index else []


def _windows(buf: np.ndarray, starts: np.ndarray, lengths: np.ndarray, width: int) -> np.ndarray:
    """A row of ``width`` bytes from each start, NUL past each length (for hashing tokens)."""
    view = as_strided(buf, shape=(len(buf) - width + 1, width), strides=(1, 1))
    return view[starts] * (np.arange(width) < lengths[:, None])


def _round8(n: int) -> int:
    return max(8, (n + 7) // 8 * 8)


_NUM_W = 16  # widest number token taken here (wider ones go to the regex): two 8-byte words
_POW10_INT = 10 ** np.arange(_NUM_W + 1, dtype=np.int64)
_POW10 = 10.0 ** np.arange(_NUM_W + 1)
_EXACT = 2 ** 53
_U64 = np.uint64
_BYTE_SUM = _U64(0x0101010101010101)  # w * this >> 56: the sum of w's bytes (if it fits a byte)


def _place_weights(first_column: int) -> np.uint64:
    """A multiplier whose top product byte is the decimals after a single 1-byte in a word.

    Byte j of a little-endian word holds column first_column + j; a '.' there leaves
    _NUM_W - 1 - column decimals, and ``(1 << 8j) * weights >> 56`` is byte 7 - j of weights.
    """
    return _U64(sum((_NUM_W - 1 - first_column - j) << (8 * (7 - j)) for j in range(8)))


_DECIMALS_LO, _DECIMALS_HI = _place_weights(0), _place_weights(8)


def _eight_digits(word: np.ndarray) -> np.ndarray:
    """The value of 8 digit bytes (0-9, the first byte most significant) in little-endian words."""
    word = ((word & _U64(0x0F0F0F0F0F0F0F0F)) * _U64(2561)) >> _U64(8)
    word = ((word & _U64(0x00FF00FF00FF00FF)) * _U64(6553601)) >> _U64(16)
    return ((word & _U64(0x0000FFFF0000FFFF)) * _U64(42949672960001)) >> _U64(32)


def _numbers(buf: np.ndarray, start: np.ndarray, end: np.ndarray, plus: bool) -> Tuple[np.ndarray, np.ndarray]:
    """Which tokens ``buf[start:end]`` (at most _NUM_W long) are MI numbers, and their values.

    A token is a number if it is an optional sign, then digits with at most one '.', and at
    least one digit. Values are exactly what ``float()`` gives: the digits, right-aligned in two
    8-byte words, make an integer mantissa (SWAR: three multiplies per word) that is divided by a
    power of ten; both are exact below 2**53, so the one IEEE division is correctly rounded
    (Clinger's fast path). Larger mantissas go through numpy's own parser.
    """
    first = buf[start]
    negative = first == _MINUS
    signed = negative | (first == _PLUS) if plus else negative
    view = as_strided(buf, shape=(len(buf) - _NUM_W + 1, _NUM_W), strides=(1, 1))
    rows = view[end - _NUM_W]  # right-aligned: the token ends at the last column
    lead = (_NUM_W - (end - start) + signed).astype(np.int8)  # columns before the digits
    inside = np.arange(_NUM_W, dtype=np.int8) >= lead[:, None]
    digit = rows - np.uint8(48)  # wraps for anything below '0'
    is_dot = rows == _DOT
    dot = (is_dot & inside).view(np.uint64)
    bad = ((digit > 9) & ~is_dot & inside).view(np.uint64)
    dots = ((dot[:, 0] * _BYTE_SUM) >> _U64(56)) + ((dot[:, 1] * _BYTE_SUM) >> _U64(56))
    ok = ((bad[:, 0] | bad[:, 1]) == 0) & (dots <= 1) & (end - start - signed - dots.astype(np.int64) >= 1)
    decimals = (((dot[:, 0] * _DECIMALS_LO) >> _U64(56)) + ((dot[:, 1] * _DECIMALS_HI) >> _U64(56))).astype(np.int64)
    decimals *= dots == 1
    digit *= inside & ~is_dot
    words = digit.view(np.uint64)
    merged = (_eight_digits(words[:, 0]) * _U64(100000000) + _eight_digits(words[:, 1])).astype(np.int64)
    fraction = merged % _POW10_INT[decimals]
    mantissa = np.where(dots == 1, (merged - fraction) // 10 + fraction, merged)
    values = mantissa / _POW10[decimals]
    wide = ok & (mantissa >= _EXACT)
    if wide.any():  # rebuild those tokens without the sign and let numpy parse them
        text = np.where(inside[wide], rows[wide], np.uint8(_SPACE))
        values[wide] = text.view(f"S{_NUM_W}").ravel().astype(np.float64)
    return ok, np.where(negative, -values, values)


class _Chunk:
    """The rows of one chunk, vectorised where possible, merged back in line order."""

    def __init__(self, n: int) -> None:
        self.time = np.zeros(n)
        self.var = np.zeros(n, dtype=np.int32)
        self.src = np.zeros(n, dtype=np.int32)
        self.double = np.full(n, np.nan)
        self.is_double = np.zeros(n, dtype=bool)
        self.is_binary = np.zeros(n, dtype=bool)  # candidates; confirmed once decoded
        self.chars = np.zeros(n, dtype=np.int64)
        self.valid = np.zeros(n, dtype=bool)
        self.strings: List[str] = []


def _parse_chunk(chunk: bytes, first_line: int, match, var_codes: _Codes, src_codes: _Codes,  # noqa: ANN001
                 vectorise: bool, found: List[ALogProblem]) -> _Chunk:
    """Parse whole lines (``chunk`` ends with a newline); append damaged lines to ``found``."""
    buf = np.frombuffer(b" " * _PAD + chunk + b" " * _PAD, dtype=np.uint8)
    low = np.flatnonzero(buf < _SPACE)  # newlines, and the rare tab, CR or NUL
    newline = buf[low] == 10
    ends = low[newline]
    starts = np.concatenate(([_PAD], ends[:-1] + 1))
    out = _Chunk(len(ends))
    fast = np.zeros(len(ends), dtype=bool)
    string_parts: List[Tuple[np.ndarray, List[bytes]]] = []
    if vectorise and len(ends):
        fast = _fill_fast(out, buf, chunk, starts, ends, low[~newline], var_codes, src_codes, string_parts)
    slow = np.flatnonzero(~fast)
    if len(slow):
        lines = list(map(chunk.__getitem__, map(slice, (starts[slow] - _PAD).tolist(), (ends[slow] - _PAD).tolist())))
        string_parts.append(_fill_slow(out, lines, slow.tolist(), first_line, match, var_codes, src_codes, found))
    out.strings = _merge_strings(string_parts)
    return out


def _fill_fast(out: _Chunk, buf: np.ndarray, chunk: bytes, starts: np.ndarray, ends: np.ndarray,
               control: np.ndarray, var_codes: _Codes, src_codes: _Codes,
               string_parts: List[Tuple[np.ndarray, List[bytes]]]) -> np.ndarray:
    """Fill every line numpy can vouch for; return the mask of those lines."""
    blank = buf <= _SPACE
    flips = np.flatnonzero(blank[1:] != blank[:-1]) + 1
    flips = np.concatenate((flips, np.full(9, len(buf))))
    # tok: time start/end, var start/end, source start/end, value start, first value token end,
    # the start of anything after it
    tok = flips[np.searchsorted(flips, starts)[:, None] + np.arange(9)]
    t_len, v_len, s_len = tok[:, 1] - tok[:, 0], tok[:, 3] - tok[:, 2], tok[:, 5] - tok[:, 4]
    ok = (tok[:, 0] == starts) & (tok[:, 5] < ends) & (t_len <= _NUM_W) & (v_len <= _VAR_W) & (s_len <= _SRC_W)
    ok[np.searchsorted(ends, control)] = False  # tabs, CRs, NULs: the regex's business
    rows = np.arange(len(ends))
    rows, tok, line_end = _keep(ok, rows, tok, ends)
    is_time, time = _numbers(buf, tok[:, 0], tok[:, 1], plus=False)
    is_time &= (buf[tok[:, 0]] != _MINUS) | ((buf[tok[:, 0] + 1] >= 48) & (buf[tok[:, 0] + 1] <= 57))
    value_start = np.minimum(tok[:, 6], line_end)
    value_end = np.minimum(tok[:, 7], line_end)
    one_token = (tok[:, 8] > line_end) & (value_end > value_start)
    first = buf[value_start]
    maybe = one_token & (((first >= 48) & (first <= 57)) | (first == _DOT) | (first == _MINUS) | (first == _PLUS))
    unsure = maybe & (value_end - value_start > _NUM_W)
    rows, tok, line_end, time, value_start, value_end, maybe = _keep(
        is_time & ~unsure, rows, tok, line_end, time, value_start, value_end, maybe)
    fast = np.zeros(len(ends), dtype=bool)
    if not len(rows):
        return fast
    at = slice(None) if len(rows) == len(ends) else rows  # scatter only when some lines left
    is_double = np.zeros(len(rows), dtype=bool)
    numeric, number = _numbers(buf, value_start[maybe], value_end[maybe], plus=True)
    is_double[np.flatnonzero(maybe)[numeric]] = True
    out.double[rows[is_double]] = number[numeric]
    out.time[at] = time
    var_w = _round8(int((tok[:, 3] - tok[:, 2]).max()))
    out.var[at] = var_codes.encode_windows(_windows(buf, tok[:, 2], tok[:, 3] - tok[:, 2], var_w))
    src_w = _round8(int((tok[:, 5] - tok[:, 4]).max()))
    out.src[at] = src_codes.encode_windows(_windows(buf, tok[:, 4], tok[:, 5] - tok[:, 4], src_w))
    out.is_double[at] = is_double
    out.chars[at] = line_end - value_start
    out.valid[at] = True
    fast[at] = True
    text = ~is_double
    s_from, s_to = value_start[text], line_end[text]
    s_to = s_to - ((buf[s_to - 1] == _SPACE) & (s_to > s_from))  # pLogger's trailing space
    text_rows = rows[text]
    maybe_binary = np.flatnonzero(buf[s_from] == _BINARY_TAG[0])
    if len(maybe_binary):
        tag = as_strided(buf, shape=(len(buf) - len(_BINARY_TAG) + 1, len(_BINARY_TAG)), strides=(1, 1))
        out.is_binary[text_rows[maybe_binary]] = (tag[s_from[maybe_binary]] == _BINARY_TAG).all(axis=1)
    pieces = list(map(chunk.__getitem__, map(slice, (s_from - _PAD).tolist(), (s_to - _PAD).tolist())))
    string_parts.append((text_rows, pieces))
    return fast


def _keep(mask: np.ndarray, *arrays: np.ndarray) -> Tuple[np.ndarray, ...]:
    """The rows of each array where ``mask`` holds (the arrays themselves when it always does)."""
    if mask.all():
        return arrays
    return tuple(a[mask] for a in arrays)


def _fill_slow(out: _Chunk, lines: List[bytes], rows: List[int], first_line: int, match,  # noqa: ANN001
               var_codes: _Codes, src_codes: _Codes, found: List[ALogProblem]) -> Tuple[np.ndarray, List[bytes]]:
    """Lines the vectorised path left (or all, for MarkDataType logs): the regex, one by one."""
    text_rows: List[int] = []
    pieces: List[bytes] = []
    for i, line in zip(rows, lines):
        m = match(line)
        if m is None:
            if line.strip() and not line.startswith(b"%"):
                found.append(ALogProblem(first_line + i, diagnose(line), decode(line[:80])))
            continue
        time, var, src, double_raw, text = m.groups()
        out.time[i] = float(time)
        out.var[i] = var_codes.of(var)
        out.src[i] = src_codes.of(src)
        out.valid[i] = True
        if double_raw is not None:
            out.double[i] = float(double_raw)
            out.is_double[i] = True
            out.chars[i] = len(double_raw)
        else:
            out.chars[i] = len(text)
            out.is_binary[i] = text.startswith(_BINARY_TAG.tobytes())
            text_rows.append(i)
            pieces.append(text[:-1] if text.endswith(b" ") else text)
    return np.array(text_rows, dtype=np.int64), pieces


def _merge_strings(parts: List[Tuple[np.ndarray, List[bytes]]]) -> List[str]:
    """Decode the string pieces of a chunk (one join, one decode, one split) in row order."""
    if not parts:
        return []
    if len(parts) == 1:
        pieces = parts[0][1]
    else:
        rows = np.concatenate([p[0] for p in parts])
        flat = list(itertools.chain.from_iterable(p[1] for p in parts))
        pieces = [flat[i] for i in np.argsort(rows, kind="stable").tolist()]
    if not pieces:
        return []
    return decode(b"\n".join(pieces)).split("\n")


def _chunks(stream, size: int, tail: bytes, cut: List[BaseException], rest: List[bytes]) -> Iterator[bytes]:  # noqa: ANN001
    """Whole-line chunks of about ``size`` bytes starting with ``tail``.

    A last line without its newline (cut short while pLogger wrote it) goes to ``rest``; a
    compressed stream that ends early ends the chunks, its error going to ``cut``.
    """
    while True:
        try:
            block = stream.read(size)
        except TRUNCATED as exc:
            cut.append(exc)
            block = b""
        if not block:
            if tail.endswith(b"\n"):
                yield tail
            elif tail:
                rest.append(tail)
            return
        block = tail + block
        end = block.rfind(b"\n") + 1
        tail = block[end:]
        if end:
            yield block[:end]


def read_columns(path: PathLike, problems: Optional[List[ALogProblem]] = None,
                 chunk_bytes: int = CHUNK_BYTES) -> ALogColumns:
    """Read a whole ``.alog`` or ``.alog.gz`` into typed columns, in file order.

    Damaged lines are skipped and listed in ``ALogColumns.problems`` (and appended to
    ``problems`` if given; without a list they are summarised in one warning).
    """
    found: List[ALogProblem] = []
    var_codes, src_codes = _Codes(), _Codes()
    parts: List[_Chunk] = []
    cut: List[BaseException] = []
    rest: List[bytes] = []
    with open_alog(path) as stream:
        try:
            header, first, header_problems = read_header_lines(stream)
            found.extend(header_problems)
        except TRUNCATED as exc:
            header, first = ALogHeader(), b""
            cut.append(exc)
        match = line_regex(header).match
        line = header.lines + 1
        for chunk in _chunks(stream, chunk_bytes, first, cut, rest):
            vectorise = not header.datatype_marking
            part = _parse_chunk(chunk, line, match, var_codes, src_codes, vectorise, found)
            parts.append(part)
            line += len(part.valid)
    found.extend(unterminated(line, text) for text in rest)
    found.extend(cut_short(line + len(rest), exc) for exc in cut)
    report_problems(problems, found, str(path))
    return _assemble(header, parts, var_codes, src_codes, found)


def _assemble(header: ALogHeader, parts: List[_Chunk], var_codes: _Codes, src_codes: _Codes,
              found: List[ALogProblem]) -> ALogColumns:
    whole = [bool(p.valid.all()) for p in parts]

    def column(name: str, dtype: type) -> np.ndarray:
        arrays = [getattr(p, name) if all_valid else getattr(p, name)[p.valid]
                  for p, all_valid in zip(parts, whole)]
        return np.concatenate(arrays) if arrays else np.zeros(0, dtype=dtype)

    strings = list(itertools.chain.from_iterable(p.strings for p in parts))
    # helm sources carry the iteration (pHelmIvP:261:waypt_grab), so tokens are many: split
    # each distinct one once (split_source's rule, str.partition at C speed), then map token
    # codes to app and aux codes
    names = src_codes.names()
    apps, _, auxes = zip(*map(str.partition, names, itertools.repeat(":"))) if names else ((), (), ())
    app_names, aux_names = list(dict.fromkeys(apps)), list(dict.fromkeys(auxes))
    app_code = {name: i for i, name in enumerate(app_names)}
    aux_code = {name: i for i, name in enumerate(aux_names)}
    app_of = np.fromiter(map(app_code.__getitem__, apps), dtype=np.int32, count=len(apps))
    aux_of = np.fromiter(map(aux_code.__getitem__, auxes), dtype=np.int32, count=len(auxes))
    src = column("src", np.int32)
    is_double = column("is_double", bool)
    is_binary = column("is_binary", bool)
    if is_binary.any():  # a window starting <MOOS_BINARY>: keep those whose placeholder parses
        text_index = np.cumsum(~is_double) - 1
        rows = np.flatnonzero(is_binary)
        is_binary[rows] = [not isinstance(string_value(strings[i]), str) for i in text_index[rows].tolist()]
    return ALogColumns(header, column("time", np.float64), column("var", np.int32), var_codes.names(),
                       app_of[src], app_names, aux_of[src], aux_names,
                       column("double", np.float64), is_double, is_binary, strings,
                       column("chars", np.int64), found)

