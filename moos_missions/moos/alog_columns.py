"""A whole alog as typed numpy columns, read at C speed for analysis.

Per-line Python (even ``re.findall``) costs about a microsecond a line, too slow for 60 MB
vehicle logs on a Raspberry Pi. So each multi-megabyte chunk is tokenised with numpy: newline
positions, blank/non-blank flips, ``searchsorted`` for each line's first flips, then 8-byte
words read in place: numbers are parsed from them exactly by integer arithmetic (SWAR), and
variables, apps and auxes become int32 codes through a small direct-mapped table of the words
(only tokens not in it reach ``np.unique`` and a dict). String values stay byte ranges of the
chunk until asked for (``StringColumn``). Lines this path cannot vouch for (damaged, comments,
very long tokens, a log written with MarkDataType) go through ``alog.line_regex`` one by one,
so the result equals ``alog.iter_records`` record for record.
"""
import contextlib
from typing import IO, Dict, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np

from .alog import (BINARY_OPEN, TRUNCATED, ALogHeader, ALogProblem, ALogRecord, PathLike, cut_short, decode,
                   diagnose, line_regex, open_alog, read_header_lines, report_problems, string_value,
                   unterminated)

CHUNK_BYTES = 8 << 20
# widest variable and source the vectorised path takes (others go line by line)
_VAR_W, _SRC_W = 48, 64
_PAD = 64  # spaces around a chunk so that every 8-byte word read stays inside the buffer
_SPACE, _DOT, _MINUS, _PLUS = 32, 46, 45, 43
_BINARY_TAG = BINARY_OPEN.encode()
_U64 = np.uint64


class StringColumn(Sequence[str]):
    """The string values of an alog, in row order, decoded only when asked for.

    Each value is a byte range of the chunk it was read from: analysis such as alogscan never
    looks at most strings, and building a str per line cost a quarter of the whole read.
    Indexing with an int gives a str; with a slice or an index array, another StringColumn;
    iterating decodes in batches (one join, decode and split each). The chunks stay in memory
    as long as any column made from them does.
    """

    _BATCH = 1 << 16

    def __init__(self, buffers: Sequence[Union[bytes, bytearray]], chunk: np.ndarray, start: np.ndarray,
                 stop: np.ndarray) -> None:
        self._buffers = buffers
        self._chunk, self._start, self._stop = chunk, start, stop

    def __len__(self) -> int:
        return int(self._chunk.shape[0])

    def __getitem__(self, index):  # type: ignore[override]  # noqa: ANN001, ANN204
        if isinstance(index, (int, np.integer)):
            i = int(index)
            return decode(bytes(self._buffers[int(self._chunk[i])][int(self._start[i]):int(self._stop[i])]))
        return StringColumn(self._buffers, self._chunk[index], self._start[index], self._stop[index])

    def __iter__(self) -> Iterator[str]:
        for lo in range(0, len(self), self._BATCH):
            yield from self._decode(slice(lo, lo + self._BATCH))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Sequence) or isinstance(other, (str, bytes)):
            return NotImplemented
        return len(self) == len(other) and list(self) == list(other)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"StringColumn({len(self)} strings)"

    def _decode(self, rows: slice) -> List[str]:
        buffers = self._buffers
        pieces = [buffers[c][s:e] for c, s, e in zip(self._chunk[rows].tolist(), self._start[rows].tolist(),
                                                      self._stop[rows].tolist())]
        return decode(b"\n".join(pieces)).split("\n") if pieces else []


class ALogColumns:
    """An alog's rows as columns, in file order.

    ``var``/``src``/``aux`` are int32 codes into ``var_names``/``src_names``/``aux_names``
    (first-seen order; ``src`` is the app, ``aux`` what followed its first ':'). ``double`` holds
    double rows' values and NaN elsewhere; ``is_double`` and ``is_binary`` say which rows are
    which. ``strings`` has one str per non-double row, in row order (a ``StringColumn``: decoded
    on access). ``value_chars`` counts each value's characters as written (padding and
    pLogger's trailing space included): the basis of MOOS-IvP alogscan's character totals.
    """

    def __init__(self, header: ALogHeader, time: np.ndarray, var: np.ndarray, var_names: List[str],
                 src: np.ndarray, src_names: List[str], aux: np.ndarray, aux_names: List[str],
                 double: np.ndarray, is_double: np.ndarray, is_binary: np.ndarray, strings: StringColumn,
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
        strings = self.strings[text_index[rows[~self.is_double[rows]]]]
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
        return self.take(self.first_of_duplicates())

    def first_of_duplicates(self) -> np.ndarray:
        """Row indices, in file order, of the rows ``without_duplicates`` keeps."""
        if not len(self):
            return np.zeros(0, dtype=np.int64)
        texts = list(self.strings)
        lookup = {s: i for i, s in enumerate(dict.fromkeys(texts))}
        text_codes = np.zeros(len(self), dtype=np.int64)
        text_codes[self.string_rows] = np.fromiter(map(lookup.__getitem__, texts), dtype=np.int64, count=len(texts))
        keys = np.stack([self.time.view(np.int64), self.var, self.src, self.aux,
                         np.where(self.is_double, self.double, 0.0).view(np.int64),
                         text_codes, self.is_double], axis=1)
        _, first = np.unique(keys, axis=0, return_index=True)
        return np.sort(first)

    def records(self) -> Iterator[ALogRecord]:
        """The rows as ALogRecords (``line`` holds the row index), for code that wants objects."""
        text = iter(self.strings)
        rows = zip(self.time.tolist(), self.var.tolist(), self.src.tolist(), self.aux.tolist(),
                   self.double.tolist(), self.is_double.tolist())
        for i, (t, v, s, a, d, is_double) in enumerate(rows):
            value = d if is_double else string_value(next(text))
            yield ALogRecord(t, self.var_names[v], self.src_names[s], self.aux_names[a], value, i)


def _words_of(buf: Union[bytes, bytearray]) -> np.ndarray:
    """Every 8-byte little-endian word of ``buf``, one per starting byte (an in-place view).

    The dtype says little-endian explicitly, so a big-endian host reads the same values (slower)."""
    return np.ndarray((len(buf) - 7,), dtype=np.dtype("<u8"), buffer=buf, strides=(1,))


# _KEEP[j][n]: the mask of word j's bytes inside a token of n bytes
_KEEP = np.array([[(1 << (8 * min(max(n - 8 * j, 0), 8))) - 1 for n in range(_SRC_W + 1)] for j in range(8)],
                 dtype=np.uint64)
_WORD_KEYS = np.array([0x9E3779B97F4A7C15, 0xBF58476D1CE4E5B9, 0x94D049BB133111EB, 0xD6E8FEB86659FD93,
                       0xA0761D6478BD642F, 0xE7037ED1A0B428DB, 0x8EBC6AF09C88C6E3, 0x589965CC75374CC3],
                      dtype=np.uint64)
_SLOT_BITS = 14
_WARM_UP = 1024  # rows whose tokens fill a cold table before the rest is looked up again


def _token_words(words: np.ndarray, start: np.ndarray, length: np.ndarray) -> List[np.ndarray]:
    """Each token's bytes as NUL-padded 8-byte words: a list of columns, as many as the longest needs."""
    count = max(1, (int(length.max()) + 7) // 8) if len(length) else 1
    columns = [words[start] & _KEEP[0][length]]
    for j in range(1, count):
        longer = np.flatnonzero(length > 8 * j)
        if 2 * len(longer) > len(length):
            columns.append(words[start + 8 * j] & _KEEP[j][length])
        else:  # a few long names: gather only their words
            column = np.zeros(len(length), dtype=np.uint64)
            column[longer] = words[start[longer] + 8 * j] & _KEEP[j][length[longer]]
            columns.append(column)
    return columns


class _Codes:
    """Dense int32 codes for byte tokens, in first-seen order, shared by all chunks.

    ``index`` is the authority. In front of it sits a direct-mapped table of recent tokens'
    words, looked up by a hash of the words and checked exactly; a variable or app name is
    nearly always there, so a chunk's codes cost a few gathers. Only misses (new tokens, such as
    the helm's ``<iteration>:<behaviour>`` auxes) go through ``np.unique`` and the dict.
    """

    def __init__(self) -> None:
        self.index: Dict[bytes, int] = {}
        slots = 1 << _SLOT_BITS
        self._code = np.full(slots, -1, dtype=np.int32)
        self._length = np.full(slots, -1, dtype=np.int64)
        self._words = np.zeros((len(_WORD_KEYS), slots), dtype=np.uint64)

    def of(self, token: bytes) -> int:
        return self.index.setdefault(token, len(self.index))

    def encode(self, words: np.ndarray, start: np.ndarray, length: np.ndarray) -> np.ndarray:
        """Codes of the tokens ``buf[start:start + length]`` (at most 64 bytes, no NULs)."""
        return self.encode_columns(_token_words(words, start, length), length)

    def encode_columns(self, columns: List[np.ndarray], length: np.ndarray) -> np.ndarray:
        """Codes of tokens given as ``_token_words`` columns."""
        digest = columns[0] * _WORD_KEYS[0]
        for j in range(1, len(columns)):
            digest += columns[j] * _WORD_KEYS[j]
        slot = (digest >> _U64(64 - _SLOT_BITS)).astype(np.intp)
        code, miss = self._lookup(columns, slot, length)
        if len(miss) > _WARM_UP:  # a cold table (the first chunk): fill it from a few rows, look again
            head, miss = miss[:_WARM_UP], miss[_WARM_UP:]
            code[head] = self._encode_misses([c[head] for c in columns], digest[head], slot[head], length[head])
            code[miss], still = self._lookup([c[miss] for c in columns], slot[miss], length[miss])
            miss = miss[still]
        if len(miss):
            code[miss] = self._encode_misses([c[miss] for c in columns], digest[miss], slot[miss], length[miss])
        return code

    def _lookup(self, columns: List[np.ndarray], slot: np.ndarray, length: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """The codes the table holds for these tokens, and the rows it does not hold."""
        code = self._code[slot]
        hit = self._length[slot] == length
        for j, column in enumerate(columns):
            hit &= self._words[j][slot] == column
        return code, np.flatnonzero(~hit)

    def _encode_misses(self, columns: List[np.ndarray], digest: np.ndarray, slot: np.ndarray,
                       length: np.ndarray) -> np.ndarray:
        """Codes of tokens the table did not hold, which then take their slots."""
        _, first, inverse = np.unique(digest, return_index=True, return_inverse=True)
        inverse = inverse.ravel()
        clash = np.zeros(len(digest), dtype=bool)
        for c in columns:
            clash |= c != c[first][inverse]
        if clash.any():  # a hash collision: those tokens one by one (never in the table), the rest as usual
            clash = np.isin(inverse, inverse[clash])
            code = np.empty(len(digest), dtype=np.int32)
            code[clash] = list(map(self.of, _tokens([c[clash] for c in columns])))
            rest = np.flatnonzero(~clash)
            if len(rest):
                code[rest] = self._encode_misses([c[rest] for c in columns], digest[rest], slot[rest], length[rest])
            return code
        order = np.argsort(first, kind="stable")  # first-seen order
        local = np.empty(len(first), dtype=np.int32)
        local[order] = self._of_distinct(_tokens([c[first[order]] for c in columns]))
        taken, at = np.unique(slot[first], return_index=True)  # one token per slot
        self._code[taken] = local[at]
        self._length[taken] = length[first[at]]
        for j in range(len(_WORD_KEYS)):
            self._words[j][taken] = columns[j][first[at]] if j < len(columns) else 0
        return local[inverse]

    def _of_distinct(self, tokens: List[bytes]) -> np.ndarray:
        """Codes of distinct tokens, new ones numbered in the order given (one dict pass each)."""
        index = self.index
        fresh = [t for t in tokens if t not in index]
        index.update(zip(fresh, range(len(index), len(index) + len(fresh))))
        if len(fresh) == len(tokens):
            return np.arange(len(index) - len(fresh), len(index), dtype=np.int32)
        return np.fromiter(map(index.__getitem__, tokens), dtype=np.int32, count=len(tokens))

    def first_seen(self, before: int, column: np.ndarray, valid: np.ndarray) -> None:
        """Renumber the codes a chunk added (from ``before`` on) in the order its rows show them.

        Needed when a chunk's regex lines met names its vectorised lines had not: those were
        coded afterwards. ``column`` (the chunk's codes, ``valid`` rows meaningful) is updated.
        """
        added = len(self.index) - before
        if added < 2:
            return
        shown = column[valid]
        _, first = np.unique(shown[shown >= before], return_index=True)
        order = np.argsort(first)
        if (order == np.arange(added)).all():
            return
        remap = np.arange(len(self.index), dtype=np.int32)
        remap[before + order] = np.arange(before, before + added, dtype=np.int32)
        column[valid] = remap[shown]
        self._code = np.where(self._code >= 0, remap[self._code], -1).astype(np.int32)
        keys = list(self.index)[before:]
        for key in keys:
            del self.index[key]
        self.index.update((keys[k], before + i) for i, k in enumerate(order.tolist()))

    def names(self) -> List[str]:
        return decode(b"\n".join(self.index)).split("\n") if self.index else []


def _tokens(columns: List[np.ndarray]) -> List[bytes]:
    """The NUL-padded words back as bytes (NULs dropped)."""
    return np.stack(columns, axis=1).view(f"S{8 * len(columns)}").ravel().tolist()


_NUM_W = 16  # widest number token taken here (wider ones go to the regex): two 8-byte words
_POW10_INT = 10 ** np.arange(_NUM_W + 1, dtype=np.int64)
_POW10 = 10.0 ** np.arange(_NUM_W + 1)
_EXACT = 2 ** 53
_BYTE_SUM = _U64(0x0101010101010101)  # w * this >> 56: the sum of w's bytes (if it fits a byte)
_LOW7, _HIGH1 = _U64(0x7F7F7F7F7F7F7F7F), _U64(0x8080808080808080)
_ZEROS, _DOTS, _SPACES = _U64(0x3030303030303030), _U64(0x1E1E1E1E1E1E1E1E), _U64(0x2020202020202020)
_ABOVE_9 = _U64(0x7676767676767676)
_COLONS = _U64(0x3A3A3A3A3A3A3A3A)
_BYTE_INDEX = _U64(0x0001020304050607)  # (1 << 8b) * this >> 56 == b
# _INSIDE[lead]: 0xFF in each of a token's 16 columns from ``lead`` on, as two words
_INSIDE = (np.arange(_NUM_W)[None, :] >= np.arange(_NUM_W + 1)[:, None]).astype(np.uint8) * np.uint8(255)
_INSIDE_LO, _INSIDE_HI = _INSIDE.view(np.uint64)[:, 0].copy(), _INSIDE.view(np.uint64)[:, 1].copy()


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


def _digit_word(word: np.ndarray, inside: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For 8 token bytes: the bytes that are neither digit nor '.', the '.' bytes (as 0x01) and
    the digits (0-9, '.' as 0), all within ``inside``; each byte tested without carries."""
    x = word ^ _ZEROS  # digits become 0-9
    above_9 = (((x & _LOW7) + _ABOVE_9) | x) & _HIGH1
    y = x ^ _DOTS  # '.' becomes 0
    dot = ~(((y & _LOW7) + _LOW7) | y) & _HIGH1 & inside
    bad = above_9 & ~dot & inside
    dot >>= _U64(7)
    return bad, dot, x & inside & ~(dot * _U64(255))


def _numbers(words: np.ndarray, buf: np.ndarray, start: np.ndarray, end: np.ndarray,
             plus: bool) -> Tuple[np.ndarray, np.ndarray]:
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
    lead = _NUM_W - (end - start) + signed  # columns before the digits
    inside_lo, inside_hi = _INSIDE_LO[lead], _INSIDE_HI[lead]
    word_lo, word_hi = words[end - _NUM_W], words[end - 8]  # right-aligned: the token ends the second word
    bad_lo, dot_lo, digit_lo = _digit_word(word_lo, inside_lo)
    bad_hi, dot_hi, digit_hi = _digit_word(word_hi, inside_hi)
    dots = ((dot_lo * _BYTE_SUM) >> _U64(56)) + ((dot_hi * _BYTE_SUM) >> _U64(56))
    ok = ((bad_lo | bad_hi) == 0) & (dots <= 1) & (end - start - signed - dots.astype(np.int64) >= 1)
    decimals = (((dot_lo * _DECIMALS_LO) >> _U64(56)) + ((dot_hi * _DECIMALS_HI) >> _U64(56))).astype(np.intp)
    decimals *= dots == 1
    merged = (_eight_digits(digit_lo) * _U64(100000000) + _eight_digits(digit_hi)).astype(np.int64)
    fraction = merged % _POW10_INT[decimals]
    mantissa = np.where(dots == 1, (merged - fraction) // 10 + fraction, merged)
    values = mantissa / _POW10[decimals]
    wide = ok & (mantissa >= _EXACT)
    if wide.any():  # rebuild those tokens without the sign and let numpy parse them
        text = [(w[wide] & m[wide]) | (_SPACES & ~m[wide]) for w, m in ((word_lo, inside_lo), (word_hi, inside_hi))]
        values[wide] = np.stack(text, axis=1).view(f"S{_NUM_W}").ravel().astype(np.float64)
    return ok, np.where(negative, -values, values)


class _Chunk:
    """The rows of one chunk, vectorised where possible, merged back in line order."""

    def __init__(self, n: int) -> None:
        self.time = np.zeros(n)
        self.var = np.zeros(n, dtype=np.int32)
        self.src = np.zeros(n, dtype=np.int32)
        self.aux = np.zeros(n, dtype=np.int32)
        self.double = np.full(n, np.nan)
        self.is_double = np.zeros(n, dtype=bool)
        self.is_binary = np.zeros(n, dtype=bool)  # candidates; confirmed once decoded
        self.chars = np.zeros(n, dtype=np.int64)
        self.valid = np.zeros(n, dtype=bool)
        # string values: their byte ranges in the chunk's buffer, in row order
        self.text_start = np.zeros(0, dtype=np.int64)
        self.text_stop = np.zeros(0, dtype=np.int64)


class _Coders:
    """The codes of variables, apps and auxes, shared by all chunks of one read."""

    def __init__(self) -> None:
        self.var, self.src, self.aux = _Codes(), _Codes(), _Codes()


def _parse_chunk(chunk: bytearray, first_line: int, match, codes: _Coders,  # noqa: ANN001
                 vectorise: bool, found: List[ALogProblem]) -> _Chunk:
    """Parse the whole lines of ``chunk`` (padded with _PAD spaces each side); append damaged
    lines to ``found``."""
    buf = np.frombuffer(chunk, dtype=np.uint8)
    low = np.flatnonzero(buf < _SPACE)  # newlines, and the rare tab, CR or NUL
    newline = buf[low] == 10
    ends = low[newline]
    starts = np.concatenate(([_PAD], ends[:-1] + 1))
    out = _Chunk(len(ends))
    fast = np.zeros(len(ends), dtype=bool)
    texts: List[Tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    coders = ((codes.var, out.var), (codes.src, out.src), (codes.aux, out.aux))
    before = [len(coder.index) for coder, _ in coders]
    if vectorise and len(ends):
        fast = _fill_fast(out, buf, _words_of(chunk), starts, ends, low[~newline], codes, texts)
    slow = np.flatnonzero(~fast)
    if len(slow):
        after_fast = [len(coder.index) for coder, _ in coders]
        texts.append(_fill_slow(out, chunk, starts[slow].tolist(), ends[slow].tolist(), slow.tolist(),
                                first_line, match, codes, found))
        for (coder, column), count, fast_count in zip(coders, before, after_fast):
            if fast_count < len(coder.index) and fast.any():  # the regex lines brought names, coded last
                coder.first_seen(count, column, out.valid)
    if len(texts) == 1:
        _, out.text_start, out.text_stop = texts[0]
    elif texts:
        order = np.argsort(np.concatenate([t[0] for t in texts]), kind="stable")
        out.text_start = np.concatenate([t[1] for t in texts])[order]
        out.text_stop = np.concatenate([t[2] for t in texts])[order]
    return out


def _fill_fast(out: _Chunk, buf: np.ndarray, words: np.ndarray, starts: np.ndarray, ends: np.ndarray,
               control: np.ndarray, codes: _Coders,
               texts: List[Tuple[np.ndarray, np.ndarray, np.ndarray]]) -> np.ndarray:
    """Fill every line numpy can vouch for; return the mask of those lines."""
    blank = buf <= _SPACE
    flips = np.flatnonzero(blank[1:] != blank[:-1]) + 1
    flips = np.concatenate((flips, np.full(9, len(buf))))
    # each line's first flips: time start/end, var start/end, source start/end, value start,
    # first value token end, the start of anything after it
    first_flip = np.searchsorted(flips, starts)
    tok = [flips[first_flip + k] for k in range(9)]
    ok = ((tok[0] == starts) & (tok[5] < ends) & (tok[1] - tok[0] <= _NUM_W) & (tok[3] - tok[2] <= _VAR_W)
          & (tok[5] - tok[4] <= _SRC_W))
    ok[np.searchsorted(ends, control)] = False  # tabs, CRs, NULs: the regex's business
    rows, line_end, *tok = _keep(ok, np.arange(len(ends)), ends, *tok)
    is_time, time = _numbers(words, buf, tok[0], tok[1], plus=False)
    is_time &= (buf[tok[0]] != _MINUS) | ((buf[tok[0] + 1] >= 48) & (buf[tok[0] + 1] <= 57))
    value_start = np.minimum(tok[6], line_end)
    value_end = np.minimum(tok[7], line_end)
    one_token = (tok[8] > line_end) & (value_end > value_start)
    first = buf[value_start]
    maybe = one_token & (((first >= 48) & (first <= 57)) | (first == _DOT) | (first == _MINUS) | (first == _PLUS))
    unsure = maybe & (value_end - value_start > _NUM_W)
    rows, line_end, time, value_start, value_end, maybe, *tok = _keep(
        is_time & ~unsure, rows, line_end, time, value_start, value_end, maybe, *tok[2:6])
    fast = np.zeros(len(ends), dtype=bool)
    if not len(rows):
        return fast
    at = slice(None) if len(rows) == len(ends) else rows  # scatter only when some lines left
    is_double = np.zeros(len(rows), dtype=bool)
    numeric, number = _numbers(words, buf, value_start[maybe], value_end[maybe], plus=True)
    is_double[np.flatnonzero(maybe)[numeric]] = True
    out.double[rows[is_double]] = number[numeric]
    out.time[at] = time
    var_start, var_end, src_start, src_end = tok
    out.var[at] = codes.var.encode(words, var_start, var_end - var_start)
    out.src[at], out.aux[at] = _source_codes(words, src_start, src_end, codes)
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
        tag = np.frombuffer(_BINARY_TAG, dtype=np.uint8)
        at_tag = s_from[maybe_binary, None] + np.arange(len(tag))
        out.is_binary[text_rows[maybe_binary]] = (buf[np.minimum(at_tag, len(buf) - 1)] == tag).all(axis=1)
    texts.append((text_rows, s_from, s_to))
    return fast


def _source_codes(words: np.ndarray, start: np.ndarray, end: np.ndarray, codes: _Coders) -> Tuple[np.ndarray, np.ndarray]:
    """App and aux codes of ``app[:aux]`` source tokens, split at the first ':' (split_source's rule).

    The first ':' is found in the token's words (SWAR), and the app is those words cut there.
    Apps are few; auxes are rarer but nearly all distinct (the helm's iteration number), so
    only the rows that have one are coded, plus the chunk's first row without one, which
    gives "" its code in first-seen order.
    """
    length = end - start
    columns = _token_words(words, start, length)
    app_length = length.copy()
    for j in reversed(range(len(columns))):  # the first word with a ':' decides
        z = columns[j] ^ _COLONS
        colon = ~(((z & _LOW7) + _LOW7) | z) & _HIGH1
        at = np.flatnonzero(colon)
        if len(at):
            lowest = colon[at] & (~colon[at] + _U64(1))
            app_length[at] = 8 * j + (((lowest >> _U64(7)) * _BYTE_INDEX) >> _U64(56)).astype(np.int64)
    has_aux = app_length < length
    app_columns = [c & _KEEP[j][app_length] for j, c in enumerate(columns[:(int(app_length.max()) + 7) // 8 or 1])]
    app = codes.src.encode_columns(app_columns, app_length)
    aux = np.zeros(len(start), dtype=np.int32)
    coded = np.flatnonzero(has_aux)
    if len(coded) < len(start):
        bare = int(np.argmin(has_aux))
        coded = np.insert(coded, np.searchsorted(coded, bare), bare)
    real = has_aux[coded]
    aux_start = np.where(real, start[coded] + app_length[coded] + 1, start[coded])
    aux[coded] = codes.aux.encode(words, aux_start, np.where(real, end[coded] - aux_start, 0))
    if len(coded) < len(start):
        aux[~has_aux] = codes.aux.index[b""]
    return app, aux


def _keep(mask: np.ndarray, *arrays: np.ndarray) -> Tuple[np.ndarray, ...]:
    """The rows of each array where ``mask`` holds (the arrays themselves when it always does)."""
    if mask.all():
        return arrays
    return tuple(a[mask] for a in arrays)


def _fill_slow(out: _Chunk, chunk: bytearray, starts: List[int], ends: List[int], rows: List[int],
               first_line: int, match, codes: _Coders,  # noqa: ANN001
               found: List[ALogProblem]) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lines the vectorised path left (or all, for MarkDataType logs): the regex, one by one."""
    text_rows: List[int] = []
    text_start: List[int] = []
    text_stop: List[int] = []
    for i, start, end in zip(rows, starts, ends):
        line = bytes(chunk[start:end])
        m = match(line)
        if m is None:
            if line.strip() and not line.startswith(b"%"):
                found.append(ALogProblem(first_line + i, diagnose(line), decode(line[:80])))
            continue
        time, var, src, double_raw, text = m.groups()
        app, _, aux = src.partition(b":")
        out.time[i] = float(time)
        out.var[i] = codes.var.of(var)
        out.src[i] = codes.src.of(app)
        out.aux[i] = codes.aux.of(aux)
        out.valid[i] = True
        if double_raw is not None:
            out.double[i] = float(double_raw)
            out.is_double[i] = True
            out.chars[i] = len(double_raw)
        else:
            out.chars[i] = len(text)
            out.is_binary[i] = text.startswith(_BINARY_TAG)
            text_rows.append(i)
            text_start.append(start + m.start(5))
            text_stop.append(start + m.end(5) - text.endswith(b" "))
    return (np.array(text_rows, dtype=np.int64), np.array(text_start, dtype=np.int64),
            np.array(text_stop, dtype=np.int64))


def _read_into(stream, view: memoryview, cut: List[BaseException]) -> int:  # noqa: ANN001
    """Fill ``view`` from the stream as far as it goes; a compressed stream that ends early
    stops the filling, its error going to ``cut``.

    One raw read per call (readinto1): a buffered readinto that meets the early end mid-fill
    raises without saying how much it had already copied, and those lines would be lost.
    """
    filled = 0
    while filled < len(view):
        try:
            got = stream.readinto1(view[filled:])
        except TRUNCATED as exc:
            cut.append(exc.with_traceback(None))  # its frames would pin the chunk's buffer
            return filled
        if not got:
            break
        filled += got
    return filled


def _chunks(stream, size: int, tail: bytes, cut: List[BaseException], rest: List[bytes]) -> Iterator[bytearray]:  # noqa: ANN001
    """Whole-line chunks of about ``size`` bytes starting with ``tail``, each read straight into
    a buffer with _PAD spaces before and after it.

    A last line without its newline (cut short while pLogger wrote it) goes to ``rest``; a
    compressed stream that ends early ends the chunks, its error going to ``cut``.
    """
    spaces = b" " * _PAD
    while True:
        chunk = bytearray(_PAD + len(tail) + size + _PAD)
        chunk[:_PAD] = spaces
        chunk[_PAD:_PAD + len(tail)] = tail
        with memoryview(chunk) as view:
            got = 0 if cut else _read_into(stream, view[_PAD + len(tail):_PAD + len(tail) + size], cut)
        data_end = _PAD + len(tail) + got
        if not got:
            if tail.endswith(b"\n"):
                del chunk[data_end:]
                chunk += spaces
                yield chunk
            elif tail:
                rest.append(tail)
            return
        end = chunk.rfind(b"\n", _PAD, data_end) + 1
        tail = bytes(chunk[max(end, _PAD):data_end])
        if end:
            del chunk[end:]
            chunk += spaces
            yield chunk


def read_columns(path: Union[PathLike, IO[bytes]], problems: Optional[List[ALogProblem]] = None,
                 chunk_bytes: int = CHUNK_BYTES) -> ALogColumns:
    """Read a whole ``.alog`` or ``.alog.gz`` into typed columns, in file order.

    ``path`` may also be an open binary stream of alog text (the live view reads the mail it
    has formatted as alog lines through this same reader). Damaged lines are skipped and listed
    in ``ALogColumns.problems`` (and appended to ``problems`` if given; without a list they are
    summarised in one warning).
    """
    found: List[ALogProblem] = []
    codes = _Coders()
    parts: List[_Chunk] = []
    buffers: List[bytearray] = []
    cut: List[BaseException] = []
    rest: List[bytes] = []
    opened = contextlib.nullcontext(path) if hasattr(path, "read") else open_alog(path)  # type: ignore[arg-type]
    with opened as stream:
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
            part = _parse_chunk(chunk, line, match, codes, vectorise, found)
            parts.append(part)
            buffers.append(chunk)
            line += len(part.valid)
    found.extend(unterminated(line, text) for text in rest)
    found.extend(cut_short(line + len(rest), exc) for exc in cut)
    report_problems(problems, found, str(path))
    return _assemble(header, parts, buffers, codes, found)


def _joined(arrays: List[np.ndarray], dtype: type) -> np.ndarray:
    return np.concatenate(arrays) if arrays else np.zeros(0, dtype=dtype)


def _assemble(header: ALogHeader, parts: List[_Chunk], buffers: List[bytearray], codes: _Coders,
              found: List[ALogProblem]) -> ALogColumns:
    whole = [bool(p.valid.all()) for p in parts]

    def column(name: str, dtype: type) -> np.ndarray:
        return _joined([getattr(p, name) if all_valid else getattr(p, name)[p.valid]
                        for p, all_valid in zip(parts, whole)], dtype)

    strings = StringColumn(buffers, _joined([np.full(len(p.text_start), i, dtype=np.int32)
                                             for i, p in enumerate(parts)], np.int32),
                           _joined([p.text_start for p in parts], np.int64),
                           _joined([p.text_stop for p in parts], np.int64))
    is_double = column("is_double", bool)
    is_binary = column("is_binary", bool)
    if is_binary.any():  # a value starting <MOOS_BINARY>: keep those whose placeholder parses
        text_index = np.cumsum(~is_double) - 1
        rows = np.flatnonzero(is_binary)
        is_binary[rows] = [not isinstance(string_value(strings[i]), str) for i in text_index[rows].tolist()]
    return ALogColumns(header, column("time", np.float64), column("var", np.int32), codes.var.names(),
                       column("src", np.int32), codes.src.names(), column("aux", np.int32), codes.aux.names(),
                       column("double", np.float64), is_double, is_binary, strings,
                       column("chars", np.int64), found)
