"""The view's tests: its server run as the user runs it (the `splash` program in a subprocess), and a
real headless chromium (tests.field.view.browser.py)."""
import os
import re
import signal
import subprocess
import sys
import threading
import time
from typing import List, Optional

import pytest


SPLASH = os.path.join(os.path.dirname(sys.executable), "splash")
URL = re.compile(r"on (http://[^ ]+/) ")


class Served:
    """A `splash ...` process serving the view: its URL, its output so far; stopped by ``stop``."""

    def __init__(self, args: List[str], env: Optional[dict] = None) -> None:
        self.proc = subprocess.Popen([SPLASH] + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     start_new_session=True, env=dict(os.environ, **(env or {})))
        self.out: List[str] = []
        self.err: List[str] = []
        self.url: Optional[str] = None
        self._readers = [threading.Thread(target=self._read, args=(self.proc.stdout, self.out), daemon=True),
                         threading.Thread(target=self._read, args=(self.proc.stderr, self.err), daemon=True)]
        for r in self._readers:
            r.start()

    def _read(self, stream, sink: List[str]) -> None:  # noqa: ANN001
        for line in stream:
            sink.append(line)
            found = URL.search(line)
            if found and self.url is None:
                self.url = found.group(1)

    def wait_url(self, timeout: float = 120.0) -> str:
        deadline = time.monotonic() + timeout
        while self.url is None:
            if self.proc.poll() is not None:
                time.sleep(0.2)
                raise AssertionError("the view exited with %s:\n%s" % (self.proc.returncode, "".join(self.err[-30:])))
            if time.monotonic() > deadline:
                raise AssertionError("the view did not start in %g s:\n%s" % (timeout, "".join(self.err[-30:])))
            time.sleep(0.1)
        return self.url

    def wait_err(self, pattern: str, timeout: float = 20.0) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for line in list(self.err):
                if re.search(pattern, line):
                    return line
            time.sleep(0.1)
        raise AssertionError("no %r on stderr in %g s:\n%s" % (pattern, timeout, "".join(self.err[-30:])))

    def stop(self) -> int:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        for r in self._readers:
            r.join(5)
        return self.proc.returncode


@pytest.fixture
def serve():
    """serve(args) -> a started Served; every one is stopped after the test."""
    started: List[Served] = []

    def start(args: List[str], env: Optional[dict] = None) -> Served:
        s = Served(args, env)
        started.append(s)
        return s
    yield start
    for s in started:
        s.stop()


@pytest.fixture
def browser():
    from tests.field.view.browser import chromium, missing
    why = missing()
    if why:
        pytest.skip(why)
    with chromium() as driver:
        yield driver
