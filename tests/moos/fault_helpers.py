"""Parts for the fault tests: a MOOSDB in a child process (so it can be SIGKILLed), a 127.0.0.1
proxy that can go silent both ways, and sequence-numbered publishers and subscribers on our pymoos.
Everything started here is stopped by its context manager, also on failure."""
import os
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from typing import Dict, List, Optional, Tuple

from moos_missions.moos import pymoos

HOST = "127.0.0.1"

_DB_CHILD = """
import asyncio, logging, sys
from moos_missions.moos.db import MOOSDB
logging.basicConfig(level=logging.WARNING, format="%(message)s")
port, timeout, limit, send_timeout = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
db = MOOSDB(port=port, community="faults", client_timeout=timeout, send_queue_limit=limit,
            send_timeout=send_timeout)
async def main():
    await db.start()
    print(db.port, flush=True)
    await asyncio.Event().wait()
asyncio.run(main())
"""


def rss_mb(pid: int) -> float:
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise ValueError("no VmRSS for pid %d" % pid)


class DBProcess:
    """Our MOOSDB in a child process on ``port`` (0: a free one; read ``.port``)."""

    def __init__(self, port: int = 0, client_timeout: float = 5.0,
                 send_queue_limit: int = 16 * 2 ** 20, send_timeout: float = 6.0) -> None:
        self.args = [str(client_timeout), str(send_queue_limit), str(send_timeout)]
        self.port = port
        self.proc: Optional[subprocess.Popen] = None
        self.start()

    def start(self) -> None:
        self.proc = subprocess.Popen([sys.executable, "-c", _DB_CHILD, str(self.port)] + self.args,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        line = self.proc.stdout.readline()
        if not line:
            self.proc.wait(5)
            raise RuntimeError("the DB child did not start (rc %s)" % self.proc.returncode)
        self.port = int(line)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def kill(self) -> None:
        """SIGKILL: no close, no flush, as a crash or a power cut."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
        if self.proc is not None:
            self.proc.wait(5)
            self.proc.stdout.close()

    def __enter__(self) -> "DBProcess":
        return self

    def __exit__(self, *exc) -> None:
        self.kill()


class Proxy:
    """A TCP relay on 127.0.0.1 to ``port``; ``hold = True`` stops it reading anything either way.

    A held link is a WiFi drop: nothing arrives at either end and TCP keeps what was sent,
    delivering it if the link comes back before anyone gives up.
    """

    def __init__(self, port: int) -> None:
        self.upstream = port
        self.hold = False
        self._listener = socket.create_server((HOST, 0))
        self.port = self._listener.getsockname()[1]
        self._pairs: Dict[socket.socket, socket.socket] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _close(self, sock: socket.socket) -> None:
        peer = self._pairs.pop(sock, None)
        sock.close()
        if peer is not None:
            self._pairs.pop(peer, None)
            peer.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            if self.hold:
                time.sleep(0.01)
                continue
            ready, _, _ = select.select([self._listener] + list(self._pairs), [], [], 0.02)
            for sock in ready:
                if self.hold:
                    break
                if sock is self._listener:
                    client, _ = sock.accept()
                    try:
                        server = socket.create_connection((HOST, self.upstream), timeout=2)
                    except OSError:
                        client.close()
                        continue
                    self._pairs[client], self._pairs[server] = server, client
                    continue
                if sock not in self._pairs:
                    continue
                try:
                    data = sock.recv(65536)
                    if data:
                        self._pairs[sock].sendall(data)
                except OSError:
                    data = b""
                if not data:
                    self._close(sock)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        for sock in list(self._pairs):
            self._close(sock)
        self._listener.close()

    def __enter__(self) -> "Proxy":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class Subscriber:
    """A pymoos client that (re)registers for ``variables`` on every connect and keeps what arrives."""

    def __init__(self, port: int, name: str, variables: List[str], host: str = HOST,
                 link_timeout: Optional[float] = None) -> None:
        self.comms = pymoos.comms()
        self.variables = variables
        self.got: Dict[str, List[int]] = {v: [] for v in variables}
        self.stamps: List[Tuple[str, float, float]] = []  # (var, msg time, arrival)
        self.connects: List[float] = []
        self._lock = threading.Lock()
        if link_timeout is not None:
            self.comms.set_link_timeout(link_timeout)
        self.comms.set_on_connect_callback(self._on_connect)
        self.comms.set_on_mail_callback(self._on_mail)
        self.comms.run(host, port, name)

    def _on_connect(self) -> bool:
        for var in self.variables:
            self.comms.register(var, 0.0)
        self.connects.append(time.time())
        return True

    def _on_mail(self) -> bool:
        now = time.time()
        with self._lock:
            for msg in self.comms.fetch():
                if msg.key() in self.got:
                    self.got[msg.key()].append(int(msg.double()))
                    self.stamps.append((msg.key(), msg.time(), now))
        return True

    def seqs(self, var: str) -> List[int]:
        with self._lock:
            return list(self.got[var])

    def wait_for(self, var: str, count: int, timeout: float = 10.0) -> None:
        deadline = time.monotonic() + timeout
        while len(self.got[var]) < count:
            if time.monotonic() > deadline:
                raise AssertionError("%s: %d of %d messages" % (var, len(self.got[var]), count))
            time.sleep(0.01)

    def close(self) -> None:
        self.comms.close(False)


class Publisher:
    """A pymoos client posting ``var`` = 0, 1, 2, ... at ``rate`` Hz in a thread.

    ``accepted`` holds (seq, wall time) for each value ``notify`` took; a refused value is counted
    and retried, so the accepted sequence stays gapless.
    """

    def __init__(self, port: int, name: str, var: str, rate: float = 100.0, host: str = HOST,
                 link_timeout: Optional[float] = None) -> None:
        self.comms = pymoos.comms()
        self.var, self.rate = var, rate
        self.accepted: List[Tuple[int, float]] = []
        self.refused = 0
        self.connects: List[float] = []
        if link_timeout is not None:
            self.comms.set_link_timeout(link_timeout)
        self.comms.set_on_connect_callback(lambda: self.connects.append(time.time()) or True)
        self.comms.run(host, port, name)
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None

    def start(self) -> "Publisher":
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        while not self._stop.wait(1.0 / self.rate):
            seq = len(self.accepted)
            if self.comms.notify(self.var, float(seq), -1):
                self.accepted.append((seq, time.time()))
            else:
                self.refused += 1

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2)

    @property
    def unconfirmed(self) -> int:
        return self.comms.get_number_of_unconfirmed_messages()

    def close(self) -> None:
        self.stop()
        self.comms.close(True)


def wait_until(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError("not within %g s: %s" % (timeout, what))
        time.sleep(0.02)


def in_order_once(seqs: List[int]) -> bool:
    """Each value at most once and increasing (gaps are judged separately)."""
    return all(b > a for a, b in zip(seqs, seqs[1:]))


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except OSError:
        return False
    return True
