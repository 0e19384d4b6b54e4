"""`splash moos alog scan` prints what MOOS-IvP's alogscan printed for the real logs, byte for byte."""
import pathlib

import pytest
from click.testing import CliRunner

from moos_missions.moos.alog import format_header, format_line
from moos_missions.moos.alogscan import format_report, helm_source, scan, scan_text, sorted_variables
from moos_missions.moos.cli import moos
from tests.data import REAL_CTF_GAME, REAL_MOOS

REAL = sorted(REAL_MOOS.glob("*/alogscan.txt"))
SHORESIDE = next(REAL_CTF_GAME.glob("C001_LOG_SHORESIDE*/*.alog.gz"))


def _runner() -> CliRunner:
    """Standard error kept apart from standard output both on click 8.1 (the last for Python 3.9,
    what a boat runs) and on 8.2+, which dropped ``mix_stderr`` and always keeps them apart."""
    try:
        return CliRunner(mix_stderr=False)
    except TypeError:
        return CliRunner()


def _alog_of(reference: pathlib.Path) -> pathlib.Path:
    return next(reference.parent.glob("*.alog"))


@pytest.mark.parametrize("reference", REAL, ids=lambda p: p.parent.name[:8])
def test_scan_equals_alogscan_output(reference):
    alog = _alog_of(reference)
    assert scan_text(alog, name=alog.name) == reference.read_text()


@pytest.mark.parametrize("reference", REAL, ids=lambda p: p.parent.name[:8])
def test_cli_scan_equals_alogscan_output(reference, monkeypatch):
    monkeypatch.chdir(reference.parent)  # alogscan was run inside the log directory
    result = _runner().invoke(moos, ["alog", "scan", _alog_of(reference).name])
    assert result.exit_code == 0, result.output
    assert result.stdout == reference.read_text()
    assert result.stderr == ""


def test_sort_orders_and_options():
    alog = _alog_of(REAL[0])
    report = scan(alog)
    by_var = [v.var for v in sorted_variables(report, "vars")]
    assert by_var == sorted(by_var) and len(by_var) == 88
    assert [v.var for v in sorted_variables(report, "vars", reverse=True)] == by_var[::-1]
    lines = [v.lines for v in sorted_variables(report, "lines")]
    assert lines == sorted(lines) and lines[-1] == 14462  # PID_STALE
    assert sorted_variables(report, "chars", reverse=True)[0].var == "BHV_IPF"
    assert sorted_variables(report, "start")[0].var == "DB_EVENT"
    with pytest.raises(ValueError, match="sort key 'size'"):
        sorted_variables(report, "size")
    text = format_report(report, "x.alog", loglist=True, rate_only=True)
    assert "Variable Name" not in text and "Data Rate (chars/sec): 6723.88" in text
    assert "List of Logged variables (88)" in text and "  Log = TURN_RATE" in text
    bare = scan(alog, aux=False)
    assert next(v for v in bare.variables if v.var == "BHV_IPF").sources == "pHelmIvP"


def test_cli_scan_of_a_gzipped_game_log():
    result = CliRunner().invoke(moos, ["alog", "scan", "--sort=lines", "-r", str(SHORESIDE)])
    assert result.exit_code == 0, result.output
    rows = result.output.split("\n")
    assert rows[0] == "Scanning " + str(SHORESIDE)
    table = rows[4:rows.index("-" * 50)]
    counts = [int(row.split()[1]) for row in table]
    assert counts == sorted(counts, reverse=True) and len(table) > 100
    assert any(row.startswith("TAGGED_VEHICLES ") for row in table)
    assert "Total variables:" in result.output


def test_alogscan_rules_on_a_crafted_log(tmp_path):
    lines = [
        format_line(-6.5, "MISSION_HASH", "pMissionHash", "mhash=x"),  # negative time: not counted
        format_line(1.0, "MODE", "pHelmIvP:12:waypt_survey", "ACTIVE"),
        format_line(2.0, "MODE", "pHelmIvP", "PARK"),                  # a substring of the list: not added
        format_line(3.0, "MODE", "pHelmIvP:HELM_MODE", "ACTIVE"),
        format_line(0.5, "MODE", "uTimerScript", "RESET"),             # last in file order, not max
        format_line(4.0, "BLANK", "pHelmIvP", ""),                     # blank value: not counted
        format_line(5.0, "NAV_X", "uSim", 10.0),
    ]
    path = tmp_path / "c.alog"
    path.write_text(format_header("c.alog", 100.0) + "".join(lines))
    report = scan(path)
    assert [v.var for v in report.variables] == ["MODE", "NAV_X"]
    mode = report.variables[0]
    assert mode.sources == "pHelmIvP:waypt_survey,pHelmIvP:HELM_MODE,uTimerScript"
    assert (mode.lines, mode.start, mode.stop) == (4, 1.0, 0.5)
    # chars: len(var) + len(source shown) + len(value as written, trailing space included)
    assert mode.chars == (4 + 21 + 7) + (4 + 8 + 5) + (4 + 18 + 7) + (4 + 12 + 6)
    nav = report.variables[1]
    assert nav.chars == 5 + 4 + 13  # "10.00000" padded to 12, plus the space
    assert report.start == 1.0 and report.stop == 5.0  # the minimum of the variables' first times


def test_cli_takes_a_log_directory_and_greps(tmp_path):
    directory = SHORESIDE.parent
    scanned = CliRunner().invoke(moos, ["alog", "scan", "--rate-only", str(directory)])
    assert scanned.exit_code == 0 and scanned.output.startswith("Scanning " + str(SHORESIDE))
    grep = CliRunner().invoke(moos, ["alog", "grep", str(directory), "CTF_GOAL", "FLAG_GRAB*", "-sd"])
    assert grep.exit_code == 0
    lines = [row for row in grep.output.split("\n") if row and not row.startswith("%")]
    assert sum(" CTF_GOAL " in row for row in lines) == 2  # the two captures
    assert any(" FLAG_GRAB_REQUEST " in row for row in lines) and any(" FLAG_GRAB_REPORT " in row for row in lines)
    times = [float(row.split()[0]) for row in lines]
    assert times == sorted(times)
    empty = tmp_path / "empty_dir"
    empty.mkdir()
    failed = CliRunner().invoke(moos, ["alog", "scan", str(empty)])
    assert failed.exit_code == 1 and "expected one .alog or .alog.gz" in failed.output


def test_helm_source_display():
    assert helm_source("pHelmIvP", "261:waypt_grab_medium") == "pHelmIvP:waypt_grab_medium"
    assert helm_source("pHelmIvP", "1") == "pHelmIvP:1"
    assert helm_source("pHelmIvP", "7:") == "pHelmIvP"
    assert helm_source("pHelmIvP", "") == "pHelmIvP"
    assert helm_source("uFldTagManager", "aux") == "uFldTagManager"


def test_empty_log(tmp_path):
    path = tmp_path / "e.alog"
    path.write_text(format_header("e.alog", 1.0))
    assert scan_text(path, name="e.alog") == "Scanning e.alog\nEmpty log file - exiting.\n"


def test_damaged_lines_warn_on_stderr(tmp_path):
    path = tmp_path / "d.alog"
    path.write_text(format_header("d.alog", 1.0) + format_line(1.0, "A", "s", 1.0) + "garbage\n")
    result = _runner().invoke(moos, ["alog", "scan", str(path)])
    assert result.exit_code == 0
    assert f"warning: {path}: line 7" in result.stderr and "garbage" in result.stderr
    assert "A     1    15    1.00    1.00  s" in result.stdout
