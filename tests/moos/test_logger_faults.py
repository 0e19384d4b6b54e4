"""pLogger under load and on a full disk: every line kept, and a clean stop with valid files.

The full disk is the kernel's own: the logger runs in a child process whose RLIMIT_FSIZE is a few
tens of KB (SIGXFSZ ignored), so its writes fail with EFBIG exactly as they would with ENOSPC on
a full card (a tiny tmpfs or loop device needs root). The same code path handles both errnos.
"""
import os
import resource
import signal
import subprocess
import sys
import threading
import time

import pytest

from moos_missions.moos import pymoos
from moos_missions.moos.alog import iter_records
from moos_missions.moos.logger import Logger, trim_to_last_line
from moos_missions.moos.mission import MissionFile
from tests.moos.db_helpers import running_db

FILE_LIMIT = 48 * 1024


@pytest.fixture
def db_port():
    with running_db("alpha") as port:
        yield port


def _mission_text(port, path):
    return ("ServerHost = 127.0.0.1\nServerPort = %d\nCommunity = alpha\n\nProcessConfig = pLogger\n"
            "{\n  AppTick = 20\n  Path = %s\n  File = T1\n  FileTimeStamp = false\n"
            "  WildCardLogging = true\n  WildCardOmitPattern = DB_*\n}\n" % (port, path))


def _publishers(port, count, per_client, prefix="LOAD"):
    """``count`` clients each posting ``per_client`` sequence-numbered strings as fast as they can."""
    clients = []
    for i in range(count):
        comms = pymoos.comms()
        comms.run("127.0.0.1", port, "pub%d" % i)
        assert comms.wait_until_connected(3000)
        clients.append(comms)

    def post(i, comms):
        seq = 0
        while seq < per_client:
            if comms.notify("%s_%d" % (prefix, i), "seq=%d,pad=%s" % (seq, "x" * 80), -1):
                seq += 1
            else:
                time.sleep(0.001)  # outbox full: refused, so try again

    threads = [threading.Thread(target=post, args=(i, c)) for i, c in enumerate(clients)]
    return clients, threads


def _seqs(alog, prefix):
    out = {}
    for rec in iter_records(alog):
        if rec.var.startswith(prefix):
            out.setdefault(rec.var, []).append(int(rec.value.split(",")[0][4:]))
    return out


def _wait_logger(app, timeout=5.0):
    deadline = time.monotonic() + timeout
    while not getattr(app, "directory", "") and time.monotonic() < deadline:
        time.sleep(0.02)
    assert app.directory, "the logger never started"


def test_logger_under_load_keeps_every_line(db_port, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    app = Logger(MissionFile.read(_mission_text(db_port, tmp_path / "logs")), pymoos=pymoos)
    thread = threading.Thread(target=app.run, daemon=True)
    thread.start()
    _wait_logger(app)
    clients, threads = _publishers(db_port, 4, 5000)
    try:
        ready = clients[0]
        while not app.lines_logged.get("READY"):  # the wildcard registration is in force
            ready.notify("READY", 1.0, -1)
            time.sleep(0.05)
        for t in threads:
            t.start()
        for t in threads:
            t.join(30)
        deadline = time.monotonic() + 10
        while sum(app.lines_logged.get("LOAD_%d" % i, 0) for i in range(4)) < 20000:
            assert time.monotonic() < deadline, app.lines_logged
            time.sleep(0.05)
    finally:
        for c in clients:
            c.close(True)
        app.stop()
        thread.join(5)
    seqs = _seqs(os.path.join(app.directory, "T1.alog"), "LOAD_")
    assert sorted(seqs) == ["LOAD_%d" % i for i in range(4)]
    for var, got in seqs.items():
        assert got == list(range(5000)), var  # each exactly once, in order


_CHILD = """
import sys
from moos_missions.moos import pymoos
from moos_missions.moos.logger import Logger
from moos_missions.moos.mission import MissionFile
sys.exit(Logger(MissionFile.read(sys.argv[1]), pymoos=pymoos).run())
"""


def _limit_file_size():
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of death, as ENOSPC would be
    resource.setrlimit(resource.RLIMIT_FSIZE, (FILE_LIMIT, FILE_LIMIT))


def test_full_disk_stops_the_logger_cleanly_with_valid_files(db_port, tmp_path):
    logs = tmp_path / "logs"
    child = subprocess.Popen([sys.executable, "-c", _CHILD, _mission_text(db_port, logs)],
                             cwd=tmp_path, preexec_fn=_limit_file_size, stderr=subprocess.PIPE,
                             env=dict(os.environ, PYTHONDONTWRITEBYTECODE="1"))
    clients = []
    try:
        alog = logs / "T1" / "T1.alog"
        deadline = time.monotonic() + 10
        while not alog.exists():
            assert time.monotonic() < deadline and child.poll() is None, "the logger never started"
            time.sleep(0.05)
        time.sleep(0.5)  # its registrations are in force
        clients, threads = _publishers(db_port, 2, 2000, prefix="FULL")
        for t in threads:
            t.start()
        for t in threads:
            t.join(30)
        rc = child.wait(15)
    finally:
        for c in clients:
            c.close(False)
        if child.poll() is None:
            child.kill()
        child.wait(5)
        stderr = child.stderr.read().decode()
        child.stderr.close()
    assert rc == 1, stderr
    assert "cannot write the log" in stderr and "logging stopped" in stderr
    data = alog.read_bytes()
    assert 0 < len(data) <= FILE_LIMIT and data.endswith(b"\n")
    problems = []
    seqs = _seqs(alog, "FULL")
    list(iter_records(alog, problems))
    assert problems == []  # valid to its last line
    assert sum(len(v) for v in seqs.values()) > 50  # it logged until the disk filled
    for var, got in seqs.items():
        assert got == list(range(len(got))), var  # a gapless prefix: nothing after a lost line


def test_trim_to_last_line(tmp_path):
    path = tmp_path / "x.alog"
    path.write_bytes(b"a 1\nb 2\nc 3 half")
    assert trim_to_last_line(str(path)) == 8 and path.read_bytes() == b"a 1\nb 2\n"
    path.write_bytes(b"no newline at all")
    assert trim_to_last_line(str(path)) == 0 and path.read_bytes() == b""
    path.write_bytes(b"whole\n")
    assert trim_to_last_line(str(path)) == 6
