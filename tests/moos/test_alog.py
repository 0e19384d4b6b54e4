"""The alog readers: typed records, damaged lines, .gz, and the columnar reader agreeing with the streaming one."""
import gzip
import math
import pathlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from moos_missions.moos.alog import (ALogProblem, BinaryRef, format_header, format_line, iter_records,
                                     read_header)
from moos_missions.moos.alog_columns import CHUNK_BYTES, read_columns

DATA = pathlib.Path("/work/shared/data")
REAL_MOOS = sorted(DATA.glob("real_moos/*/*.alog"))
REAL_CTF = sorted(DATA.glob("real_ctf_game/*/*.alog.gz"))
HEADER = format_header("./logs/T_1_1_2026_____00_00_00/T_1_1_2026_____00_00_00.alog", 17971646582.96862)


def write(tmp_path, body: str, name: str = "t.alog", header: str = HEADER) -> pathlib.Path:
    path = tmp_path / name
    path.write_bytes((header + body).encode("utf-8", "surrogateescape"))
    return path


def values_of(records):
    return [(r.time, r.var, r.src, r.src_aux, r.value) for r in records]


def both(path, **kwargs):
    """Records from the streaming and the columnar reader, with their problem lists."""
    slow_problems, fast_problems = [], []
    slow = list(iter_records(path, slow_problems))
    cols = read_columns(path, fast_problems, **kwargs)
    return slow, list(cols.records()), slow_problems, fast_problems, cols


def data_lines(path) -> int:
    opener = gzip.open if str(path).endswith(".gz") else open
    with opener(path, "rb") as f:
        return sum(1 for line in f if not line.startswith(b"%") and line.strip())


@pytest.mark.parametrize("path", REAL_MOOS + REAL_CTF[-1:], ids=lambda p: p.parent.name[:12])
def test_real_logs_read_record_for_record(path):
    slow, fast, slow_problems, fast_problems, cols = both(path)
    assert slow_problems == fast_problems == []
    assert len(slow) == data_lines(path) > 40000
    assert values_of(slow) == values_of(fast)
    assert cols.header.logstart > 1.7e10  # warp 10: Unix time x 10
    assert np.allclose(cols.moos_time - cols.header.logstart, cols.time, rtol=0, atol=1e-5)
    assert len(cols.var_names) > 30


@pytest.mark.slow
@pytest.mark.parametrize("path", REAL_CTF[:-1], ids=lambda p: p.parent.name[:18])
def test_real_ctf_vehicle_logs_read_record_for_record(path):
    slow, fast, slow_problems, fast_problems, _ = both(path)
    assert slow_problems == fast_problems == []
    assert len(slow) == data_lines(path)
    assert values_of(slow) == values_of(fast)


def test_real_log_values_are_typed_and_sources_split():
    path = DATA / "real_moos/M1_HELM_13_12_2026_____12_24_18/M1_HELM_13_12_2026_____12_24_18.alog"
    records = list(iter_records(path))
    first = records[0]
    assert (first.time, first.var, first.src, first.src_aux, first.value) == (
        0.11173, "DB_EVENT", "MOOSDB_alpha", "", "connected=pLogger")
    uptime = next(r for r in records if r.var == "DB_UPTIME")
    assert uptime.value == 2.13012 and uptime.kind == "D"
    helm = next(r for r in records if r.var == "CYCLE_INDEX")
    assert (helm.src, helm.src_aux, helm.value) == ("pHelmIvP", "545:waypt_survey", 1.0)
    blank = next(r for r in records if r.var == "IVPHELM_BHV_ACTIVE" and r.value == "")
    assert blank.kind == "S"
    qos = next(r for r in records if r.var == "DB_QOS")
    assert qos.value.endswith(":0,") and " " not in qos.value  # pLogger's trailing space dropped


def test_header_fields_and_format_header_reproduces_pLogger():
    path = REAL_MOOS[0]
    header = read_header(path)
    assert header.logstart == 17971646582.96862
    assert header.log_file.startswith("./logs/M1_HELM_") and header.opened_on.endswith("1970")
    text = format_header(header.log_file, header.logstart, header.opened_on)
    assert path.read_text()[:len(text)] == text


def test_format_line_reproduces_real_lines():
    path = REAL_MOOS[1]
    raw = path.read_text().split("\n")
    checked = 0
    for rec in iter_records(path):
        if rec.var == "PHI_HOST_PORT_DB":  # a string that looks numeric: MI reads it as a number too
            continue
        source = rec.src + (":" + rec.src_aux if rec.src_aux else "")
        assert format_line(rec.time, rec.var, source, rec.value)[:-1] == raw[rec.line - 1]
        checked += 1
    assert checked > 40000


def test_strings_with_spaces_commas_and_binary(tmp_path):
    body = (format_line(3.03336, "MSG_TXT", "pypub:myaux", "hello world, a=1,b=2  end")
            + format_line(3.1, "NAV_X", "pypub", 10.0)
            + format_line(3.2, "BIG", "pypub", 150000000000000000.0)
            + format_line(3.3, "BIN", "pypub", BinaryRef("T.blog", 53, 6))
            + format_line(3.4, "NUMSTR", "pypub", "-12.5")
            + format_line(3.5, "PLUS", "pypub", "+7")
            + format_line(3.6, "DOTS", "pypub", "1.2.3")
            + format_line(3.7, "EXP", "pypub", "1e-9")
            + format_line(3.8, "TINY", "pypub", 1e-9)
            + format_line(-6.45323, "MISSION_HASH", "pMissionHash", "mhash=261213-1247V-LONG-CHAD,utc=1797166059.06")
            + format_line(3.9, "UTF", "pypub", "zone \u00e9t\u00e9 \udcff"))
    slow, fast, _, _, cols = both(write(tmp_path, body))
    assert values_of(slow) == values_of(fast)
    values = {r.var: r.value for r in slow}
    assert values["MSG_TXT"] == "hello world, a=1,b=2  end"
    assert slow[0].src_aux == "myaux"
    assert values["NAV_X"] == 10.0 and values["BIG"] == 150000000000000000.0
    assert values["BIN"] == BinaryRef("T.blog", 53, 6)
    assert values["NUMSTR"] == -12.5 and values["PLUS"] == 7.0  # MI's numeric rule
    assert values["DOTS"] == "1.2.3" and values["EXP"] == "1e-9"  # no exponents in MI numbers
    assert values["TINY"] == 0.0
    assert values["MISSION_HASH"].startswith("mhash=") and slow[9].time == -6.45323
    assert values["UTF"] == "zone \u00e9t\u00e9 \udcff"
    assert cols.is_binary.tolist() == [r.var == "BIN" for r in slow]
    assert cols.is_double.tolist() == [isinstance(r.value, float) for r in slow]


def test_long_and_similar_names_keep_their_identity(tmp_path):
    names = ["V" * 40, "V" * 41, "A" * 24 + "B", "A" * 24 + "C", "X" * 8, "X" * 9, "VAR" * 20]
    sources = ["pHelmIvP:%d:%s" % (i, "b" * 40) for i in range(3)] + ["s" * 70, "s"]
    body = "".join(format_line(float(i), names[i % len(names)], sources[i % len(sources)], float(i))
                   for i in range(70))
    slow, fast, _, _, cols = both(write(tmp_path, body))
    assert values_of(slow) == values_of(fast)
    assert sorted(cols.var_names) == sorted(names)
    assert [r.var for r in fast] == [names[i % len(names)] for i in range(70)]
    assert cols.aux_names.count("1:" + "b" * 40) == 1 and "s" * 70 in cols.src_names


def test_damaged_lines_are_reported_with_line_numbers_and_good_lines_kept(tmp_path):
    good = format_line(1.0, "NAV_X", "uSim", 1.5)
    body = (good                                              # line 6 (5 header lines)
            + "1.5 DB_VARSUMMARY MOOSDB first part\n"        # 7: a multi-line value...
            + "  continues here\n"                           # 8: ...whose continuation is invalid
            + "2.0 TRUNCATED\n"                              # 9
            + "\n"                                           # 10: blank: ignored
            + "abc NAV_Y uSim 3\n"                           # 11
            + "%% a comment in the middle\n"                 # 12: ignored
            + "2.5\tTABBED\tuSim\t4.25\n"                    # 13: tabs are separators
            + "1.2.3 BADTIME uSim 1\n"                       # 14
            + "\x00\x00\x00" + good                          # 15: NUL garbage from a crash
            + format_line(3.0, "NAV_Y", "uSim", 2.5)         # 16
            + "4.0 NAV_Z uSim 7")                            # 17: cut short: no newline
    path = write(tmp_path, body)
    slow, fast, slow_problems, fast_problems, cols = both(path)
    assert slow_problems == fast_problems
    assert [p.line for p in slow_problems] == [8, 9, 11, 14, 15, 17]
    assert "no newline" in slow_problems[-1].reason  # its value may be cut: dropped, not trusted
    assert all(isinstance(p, ALogProblem) and p.reason for p in slow_problems)
    assert "line 9" in str(slow_problems[1]) and "TRUNCATED" in str(slow_problems[1])
    assert values_of(slow) == values_of(fast)
    assert [(r.var, r.value, r.line) for r in slow] == [
        ("NAV_X", 1.5, 6), ("DB_VARSUMMARY", "first part", 7), ("TABBED", 4.25, 13),
        ("NAV_Y", 2.5, 16)]
    assert cols.problems == fast_problems


def test_damage_without_a_list_is_one_warning(tmp_path):
    path = write(tmp_path, format_line(1.0, "A", "s", 1.0) + "junk\n" + format_line(2.0, "B", "s", "x"))
    with pytest.warns(UserWarning, match=r"skipped 1 damaged line\(s\): 7"):
        records = list(iter_records(path))
    assert [r.var for r in records] == ["A", "B"]
    with pytest.warns(UserWarning, match="t.alog"):
        assert len(read_columns(path)) == 2


def test_a_bad_logstart_is_a_problem_not_a_crash(tmp_path):
    header = HEADER.replace("17971646582.96862", "soon")
    path = write(tmp_path, format_line(1.0, "NAV_X", "uSim", 2.0), header=header)
    slow, fast, slow_problems, fast_problems, cols = both(path)
    assert slow_problems == fast_problems and len(slow_problems) == 1
    assert slow_problems[0].line == 4 and "LOGSTART is not a number" in slow_problems[0].reason
    assert math.isnan(cols.header.logstart) and math.isnan(read_header(path).logstart)
    assert [r.value for r in slow] == [r.value for r in fast] == [2.0]


def test_gzip_reads_the_same_as_plain(tmp_path):
    body = "".join(format_line(i * 0.25, "NAV_X", "uSimMarineV22", float(i)) for i in range(1000))
    plain = write(tmp_path, body)
    packed = tmp_path / "t.alog.gz"
    packed.write_bytes(gzip.compress(plain.read_bytes()))
    assert values_of(iter_records(packed)) == values_of(iter_records(plain))
    cols = read_columns(packed)
    assert cols.header.logstart == 17971646582.96862
    assert np.array_equal(cols.double, np.arange(1000.0))


def test_a_cut_short_gzip_keeps_what_was_read(tmp_path):
    body = "".join(format_line(i * 0.25, "NAV_X", "uSimMarineV22", float(i)) for i in range(20000))
    packed = tmp_path / "cut.alog.gz"
    whole = gzip.compress((HEADER + body).encode())
    packed.write_bytes(whole[:len(whole) * 2 // 3])  # copied while pLogger was still writing
    slow_problems = []
    readings = [(values_of(iter_records(packed, slow_problems)), slow_problems)]
    for chunk_bytes in (65536, CHUNK_BYTES):  # the default chunk holds the whole file: one fill
        fast_problems = []
        readings.append((values_of(read_columns(packed, fast_problems, chunk_bytes).records()),
                         fast_problems))
    for records, problems in readings:
        assert 1000 < len(records) < 20000
        assert [r[4] for r in records] == [float(i) for i in range(len(records))]
        assert "compressed file ends early" in problems[-1].reason
        assert problems[-1].line >= len(records) + 5
    # every complete line that came out of the gzip is kept, whatever the chunking
    assert len({len(records) for records, _ in readings}) == 1


def test_chunk_boundaries_do_not_matter():
    path = REAL_MOOS[1]
    whole = read_columns(path)
    pieces = read_columns(path, chunk_bytes=4096)
    assert values_of(whole.records()) == values_of(pieces.records())
    assert np.array_equal(whole.value_chars, pieces.value_chars)


def test_out_of_order_and_duplicate_lines(tmp_path):
    body = (format_line(2.0, "NAV_X", "uSim", 2.0) + format_line(1.0, "NAV_X", "uSim", 1.0)
            + format_line(2.0, "NAV_X", "uSim", 2.0) + format_line(1.0, "MSG", "a:b", "hi there")
            + format_line(1.0, "MSG", "a:b", "hi there") + format_line(1.0, "MSG", "a:c", "hi there"))
    cols = read_columns(write(tmp_path, body))
    assert cols.time.tolist() == [2.0, 1.0, 2.0, 1.0, 1.0, 1.0]
    ordered = cols.sorted_by_time()
    assert ordered.time.tolist() == [1.0, 1.0, 1.0, 1.0, 2.0, 2.0]
    assert [r.var for r in ordered.records()] == ["NAV_X", "MSG", "MSG", "MSG", "NAV_X", "NAV_X"]
    unique = cols.without_duplicates()
    assert [(r.time, r.var, r.src_aux, r.value) for r in unique.records()] == [
        (2.0, "NAV_X", "", 2.0), (1.0, "NAV_X", "", 1.0), (1.0, "MSG", "b", "hi there"),
        (1.0, "MSG", "c", "hi there")]
    t, x = cols.series("NAV_X")
    assert t.tolist() == [2.0, 1.0, 2.0] and x.tolist() == [2.0, 1.0, 2.0]
    assert cols.series("NOPE")[0].size == 0 and cols.var_code("NOPE") == -1


def test_marked_data_types_are_honoured(tmp_path):
    header = format_header("x.alog", 100.0, datatype_marking=True)
    body = ("1.00000         NAV_X                uSim            D:10.00000     \n"
            "2.00000         NOTE                 uSim            S:42 \n")
    path = write(tmp_path, body, header=header)
    slow, fast, _, _, cols = both(path)
    assert cols.header.datatype_marking
    assert [r.value for r in slow] == [r.value for r in fast] == [10.0, "42"]


def test_empty_and_header_only_files(tmp_path):
    for text in ("", HEADER):
        path = tmp_path / "e.alog"
        path.write_text(text)
        assert list(iter_records(path)) == []
        cols = read_columns(path)
        assert len(cols) == 0 and cols.strings == [] and cols.var_names == []


names = st.text(alphabet="ABCDEFGHIJKLMNOPQRSTUVWXYZ_0123456789", min_size=1, max_size=30)
apps = st.text(alphabet="abcdefghijklmnopqrstuvwxyzABCDEFGHIJ0123456789_", min_size=1, max_size=25)
auxes = st.one_of(st.just(""), st.from_regex(r"[0-9]{1,4}:[a-z_]{1,20}", fullmatch=True),
                  st.from_regex(r"[A-Z_]{1,12}", fullmatch=True))
texts = st.text(alphabet=st.characters(blacklist_characters="\n\r\t\x00", blacklist_categories=("Cs", "Cc")),
                max_size=120).map(lambda s: s.lstrip(" "))
numbers = st.floats(min_value=-1e12, max_value=1e12, allow_nan=False)
values = st.one_of(numbers, texts, st.from_regex(r"[+-]?[0-9]{0,6}\.?[0-9]{0,6}", fullmatch=True))
rows = st.tuples(st.floats(min_value=-100, max_value=1e6, allow_nan=False), names, apps, auxes, values)


def _expected(value):
    """What a reader must give back for a value pLogger wrote."""
    if isinstance(value, float):
        return float(f"{value:.5f}")
    import re
    if re.fullmatch(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+) *", value):
        return float(value)  # a string that looks numeric reads as a number, as in MI's tools
    return value


@settings(max_examples=60, deadline=None)
@given(st.lists(rows, max_size=60), st.sampled_from([64, 300, 1 << 20]))
def test_written_logs_read_back_typed(tmp_path_factory, generated, chunk):
    path = tmp_path_factory.mktemp("h") / "h.alog"
    body = "".join(format_line(t, v, s + (":" + a if a else ""), x) for t, v, s, a, x in generated)
    path.write_bytes((HEADER + body).encode("utf-8", "surrogateescape"))
    slow = values_of(iter_records(path, []))
    fast = values_of(read_columns(path, [], chunk_bytes=chunk).records())
    expected = [(float(f"{t:.5f}"), v, s, a, _expected(x)) for t, v, s, a, x in generated]
    assert slow == expected
    assert fast == expected
    assert [type(x[4]) for x in fast] == [type(x[4]) for x in expected]
    assert [math.copysign(1, x[4]) for x in fast if isinstance(x[4], float)] == \
        [math.copysign(1, x[4]) for x in expected if isinstance(x[4], float)]


def test_strings_decode_on_access_and_follow_take():
    path = REAL_MOOS[0]
    texts = [r.value for r in iter_records(path) if isinstance(r.value, str)]
    cols = read_columns(path)
    strings = cols.strings
    assert len(strings) == len(texts) > 1000 and list(strings) == texts and strings == texts
    assert (strings[0], strings[-1], strings[np.int64(7)]) == (texts[0], texts[-1], texts[7])
    part = strings[5:12]
    assert list(part) == texts[5:12] and part != texts[5:13]
    assert list(strings[np.array([9, 2, 2])]) == [texts[9], texts[2], texts[2]]
    ordered = cols.sorted_by_time()
    by_row = dict(zip(cols.string_rows.tolist(), texts))
    order = np.argsort(cols.time, kind="stable")
    assert list(ordered.strings) == [by_row[i] for i in order.tolist() if i in by_row]


def test_names_are_numbered_in_first_seen_order():
    path = REAL_MOOS[0]
    records = list(iter_records(path))
    for chunk in (4096, 1 << 20):
        cols = read_columns(path, chunk_bytes=chunk)
        assert cols.var_names == list(dict.fromkeys(r.var for r in records))
        assert cols.src_names == list(dict.fromkeys(r.src for r in records))
        assert cols.aux_names == list(dict.fromkeys(r.src_aux for r in records))
        assert "" in cols.aux_names and any(":" in a for a in cols.aux_names)  # helm <iteration>:<behaviour>


def test_many_names_evicting_each_other_keep_their_codes(tmp_path):
    # more distinct names than the reader's lookup table holds, seen twice, far apart
    names = ["V%05d_%s" % (i, "x" * (i % 30)) for i in range(20000)]
    body = "".join(format_line(float(i), names[i % len(names)], "app:%d" % (i % 997), float(i % 13))
                   for i in range(2 * len(names)))
    slow, fast, _, _, cols = both(write(tmp_path, body), chunk_bytes=1 << 16)
    assert values_of(slow) == values_of(fast)
    assert len(cols.var_names) == len(names) and len(cols.aux_names) == 997


@pytest.mark.parametrize("token", ["5.", ".5", "-.5", "+.5", ".", "-", "+", "-.", "+-1", "1-", "0.0.",
                                   "1234567890123456", "9007199254740993", "123456789012345.6",
                                   "0000000000000001", "-999999999999999", "12345678901234567"])
def test_number_like_tokens_follow_MI_rule(tmp_path, token):
    body = "".join(format_line(1.0 + i, "X", "app", text) for i, text in enumerate((token, token + " tail")))
    slow, fast, _, _, cols = both(write(tmp_path, body))
    assert values_of(slow) == values_of(fast)
    assert isinstance(slow[1].value, str)
    if isinstance(slow[0].value, float):
        assert slow[0].value == float(token) and cols.is_double.tolist() == [True, False]


def _colliding_names():
    """Two printable 16-byte names whose words hash alike in the reader's code table."""
    from moos_missions.moos.alog_columns import _WORD_KEYS
    k0, k1, mod = int(_WORD_KEYS[0]), int(_WORD_KEYS[1]), 1 << 64
    w0, w1 = int.from_bytes(b"COLLIDE_", "little"), int.from_bytes(b"AAAAAAAA", "little")

    def printable(word):
        return all(0x21 <= c <= 0x7E for c in word.to_bytes(8, "little"))

    for step in range(1, 1 << 20):
        other0 = (w0 - step * k1 * pow(k0, -1, mod)) % mod
        if printable(w1 + step) and printable(other0):
            names = [(x.to_bytes(8, "little") + y.to_bytes(8, "little")).decode()
                     for x, y in ((w0, w1), (other0, w1 + step))]
            assert (w0 * k0 + w1 * k1) % mod == (other0 * k0 + (w1 + step) * k1) % mod
            return names
    raise AssertionError("no colliding pair found")


def test_names_whose_hashes_collide_stay_apart(tmp_path):
    first, second = _colliding_names()
    names = [first, second, "NAV_X", "NAV_Y"]
    body = "".join(format_line(float(i), names[i % 4 if i % 7 else 1], "app", float(i)) for i in range(3000))
    slow, fast, _, _, cols = both(write(tmp_path, body), chunk_bytes=8192)
    assert values_of(slow) == values_of(fast)
    assert sorted(cols.var_names) == sorted(names)
