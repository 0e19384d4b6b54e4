"""ktm ("kill the MOOS"): the UDP multicast self-exit request every MOOS app can listen for.

``ktm`` sends one datagram ``<action>:<pass phrase>:<name pattern>`` to 224.1.1.3:4000 with TTL 0
(``--all`` sets TTL 1). Action ``K`` asks every listener whose MOOS name matches the pattern to
exit; ``?`` asks who would. A listener answers on the same group with ``<name> pid <pid> on <ip>
is committing suicide`` or ``... would die``. Operators use it to stop a whole boat at once
(field.md A.5.1), so our apps honour it too, but only when asked to listen: a stray datagram must
not be able to stop an app that did not opt in. Tests join and send on 127.0.0.1 only.
"""
import os
import socket
import struct
import threading
import time
from typing import Callable, List, NamedTuple, Optional

from .wildcard import wildcard_match

DEFAULT_GROUP = "224.1.1.3"
DEFAULT_PORT = 4000
DEFAULT_PHRASE = "elks have been know to waltz"  # sic: MOOS's own default
KILL = "K"
QUERY = "?"


class KtmCommand(NamedTuple):
    action: str
    phrase: str
    pattern: str


def parse_command(data: bytes) -> Optional[KtmCommand]:
    """Split a ktm datagram; None for anything that is not text with two ``:``."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return None
    parts = text.split(":", 2)
    if len(parts) != 3:
        return None
    return KtmCommand(parts[0], parts[1], parts[2].split("\n", 1)[0])


def _sender(interface: str, ttl: int) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, ttl)
    sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
    if interface != "0.0.0.0":
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(interface))
    return sock


def _receiver(group: str, port: int, interface: str) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    if hasattr(socket, "SO_REUSEPORT"):  # several apps on one host listen on the same port
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    try:
        sock.bind((group, port))
        membership = struct.pack("4s4s", socket.inet_aton(group), socket.inet_aton(interface))
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, membership)
    except OSError:
        sock.close()
        raise
    return sock


class KtmListener:
    """Waits on the ktm group in a daemon thread and calls ``on_kill`` when told to exit.

    ``interface`` is the local address whose multicast membership is joined: ``0.0.0.0`` lets the
    kernel pick (what MOOS does, and what a boat needs to hear ktm run on it); tests pass
    ``127.0.0.1``.
    """

    def __init__(self, name: str, on_kill: Callable[[], None], phrase: str = DEFAULT_PHRASE,
                 group: str = DEFAULT_GROUP, port: int = DEFAULT_PORT,
                 interface: str = "0.0.0.0") -> None:
        self.name = name
        self.on_kill = on_kill
        self.phrase = phrase
        self.group = group
        self.port = port
        self.interface = interface
        self.killed = threading.Event()
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self._sock: Optional[socket.socket] = None

    def start(self) -> "KtmListener":
        """Join the group (raises OSError if that is impossible) and start listening."""
        try:
            self._sock = _receiver(self.group, self.port, self.interface)
        except OSError as exc:
            raise OSError(exc.errno, "cannot hear ktm on %s:%d via %s: %s"
                          % (self.group, self.port, self.interface, exc.strerror)) from exc
        self._sock.settimeout(0.2)
        self._thread = threading.Thread(target=self._run, name="ktm-" + self.name, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._sock is not None:
            self._sock.close()

    def _header(self) -> str:
        host = self.interface if self.interface != "0.0.0.0" else socket.gethostname()
        return "%-20s pid %-7d on %s" % (self.name, os.getpid(), host)

    def _reply(self, text: str) -> None:
        with _sender(self.interface, 0) as sock:
            sock.sendto(text.encode("utf-8"), (self.group, self.port))

    def _run(self) -> None:
        assert self._sock is not None
        while not self._stop.is_set():
            try:
                data, _ = self._sock.recvfrom(65536)
            except socket.timeout:
                continue
            except OSError:
                return
            command = parse_command(data)
            if command is None or command.phrase != self.phrase \
                    or not wildcard_match(command.pattern, self.name):
                continue
            if command.action == QUERY:
                self._reply("%s would die\n" % self._header())
            elif command.action == KILL:
                self._reply("%s is committing suicide\n" % self._header())
                self.killed.set()
                self.on_kill()
                return


def send(action: str = KILL, phrase: str = DEFAULT_PHRASE, pattern: str = "*",
         group: str = DEFAULT_GROUP, port: int = DEFAULT_PORT, interface: str = "127.0.0.1",
         ttl: int = 0, wait: float = 1.0) -> List[str]:
    """Send a ktm command as ``ktm`` does and return the listeners' replies heard in ``wait`` s."""
    command = "%s:%s:%s" % (action, phrase, pattern)
    replies = []
    with _receiver(group, port, interface) as inbox, _sender(interface, ttl) as out:
        out.sendto(command.encode("utf-8"), (group, port))
        deadline = time.monotonic() + wait
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            inbox.settimeout(remaining)
            try:
                data, _ = inbox.recvfrom(65536)
            except socket.timeout:
                break
            text = data.decode("utf-8", errors="replace")
            if text != command:
                replies.append(text)
    return replies
