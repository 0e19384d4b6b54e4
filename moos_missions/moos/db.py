"""A MOOSDB in asyncio: the real DB's semantics (db_engine.py) behind a server that bad input cannot hurt.

Where the C++ MOOSDB blocks its listen thread on a silent socket, trusts every length field or waits
forever on a half-sent packet (moos_protocol.md Appendix B.6), this server handshakes every client
concurrently under a deadline, checks every length, applies the silence timeout to clients stuck
mid-packet, and bounds what it queues for a client that stops reading. An offending client is
dropped with a logged reason; nothing it sent before the fault is lost and nobody else notices.
"""
import asyncio
import collections
import contextlib
import logging
import socket
import threading
import time
from typing import Deque, Dict, Iterator, List, Optional, Set, Tuple

from .codec import ASYNC_KEY, BANNER, DEFAULT_MAX_PACKET, PacketReader, ProtocolError
from .db_engine import DEFAULT_COMMUNITY, DBEngine

log = logging.getLogger(__name__)

DEFAULT_PORT = 9000
CLIENT_TIMEOUT = 5.0  # seconds of silence before a client is dropped (ClientTimeout)
HANDSHAKE_TIMEOUT = 5.0  # banner plus handshake packet
SEND_TIMEOUT = 6.0  # a client that reads nothing for this long is dropped (SO_SNDTIMEO)
SEND_QUEUE_LIMIT = 16 * 2 ** 20  # bytes held for one client before it is dropped
_WRITE_HIGH_WATER = 256 * 1024
_BANNER_TEXT = BANNER.rstrip(b"\0")  # compared case-insensitively, up to the first NUL
_SWEEP_PERIOD = 0.1
# pending connections the kernel holds for us: a fleet's apps restarting together (200 at once)
# must not overflow asyncio's default of 100 into SYN retries a second or more apart
LISTEN_BACKLOG = 1024


class _Connection(asyncio.Protocol):
    """One client socket: banner, handshake, then packets into the engine."""

    def __init__(self, db: "MOOSDB") -> None:
        self.db = db
        self.transport: Optional[asyncio.Transport] = None
        self.peer = "?"
        self.name: Optional[str] = None  # set once the client is admitted
        self.state = "banner"  # banner -> handshake -> live -> closed
        self._banner = b""
        self._reader = PacketReader(db.max_packet)
        self.deadline = time.monotonic() + db.handshake_timeout
        self.last_packet = time.monotonic()
        self._stall: Optional[asyncio.TimerHandle] = None

    @property
    def label(self) -> str:
        return f"{self.name!r}@{self.peer}" if self.name is not None else self.peer

    # ---- asyncio callbacks -----------------------------------------------------------------
    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]
        peer = transport.get_extra_info("peername")
        self.peer = f"{peer[0]}:{peer[1]}" if peer else "?"
        sock = transport.get_extra_info("socket")
        if sock is not None:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.transport.set_write_buffer_limits(high=_WRITE_HIGH_WATER)
        self.db._connections.add(self)

    def data_received(self, data: bytes) -> None:
        if self.state == "closed":
            return  # dropped; the transport is flushing a Poison
        if self.state == "banner":
            data = self._take_banner(data)
            if not data:
                return
        try:
            packets = self._reader.feed(data)
        except ProtocolError as exc:
            # keep what arrived intact before the fault, then drop the sender
            self._packets(exc.packets + ([exc.messages] if exc.messages else []))
            if self.state == "handshake":
                self.drop(f"bad handshake packet: {exc.reason}",
                          poison="Failed to read receive client's name")
            else:
                self.drop(f"bad packet: {exc.reason}")
            return
        self._packets(packets)

    def pause_writing(self) -> None:
        if self._stall is None:
            self._stall = asyncio.get_running_loop().call_later(
                self.db.send_timeout, self.drop,
                f"stopped reading: nothing sent to it for {self.db.send_timeout:g} s")

    def resume_writing(self) -> None:
        if self._stall is not None:
            self._stall.cancel()
            self._stall = None

    def connection_lost(self, exc: Optional[Exception]) -> None:
        if self._stall is not None:
            self._stall.cancel()
        self.db._connections.discard(self)
        was_live, self.state = self.state == "live", "closed"
        if was_live:
            self.db._forget(self)

    # ---- protocol steps ----------------------------------------------------------------------
    def _take_banner(self, data: bytes) -> bytes:
        """Collect the 32-byte banner (split sends allowed); return the bytes after it."""
        need = len(BANNER) - len(self._banner)
        self._banner += data[:need]
        got = self._banner
        text = got.split(b"\0", 1)[0]
        complete_text = len(text) < len(got) or len(got) == len(BANNER)
        if (text.upper() != _BANNER_TEXT[:len(text)]
                or (complete_text and text.upper() != _BANNER_TEXT)):
            self.drop(f"incompatible wire protocol: banner {got!r}")
            return b""
        if len(got) < len(BANNER):
            return b""
        self.state = "handshake"
        return data[need:]

    def _packets(self, packets: List[list]) -> None:
        db = self.db
        notified = False
        out: List[bytes] = []
        for msgs in packets:
            if self.state == "handshake":
                self._handshake(msgs)
                continue
            if self.state != "live":
                break  # dropped meanwhile; what it published before still goes out below
            self.last_packet = time.monotonic()
            if not msgs:
                log.info("client %s sent a packet with no messages", self.label)
                continue
            try:
                reply, had_notify = db.engine.handle_packet(self.name, msgs)
            except Exception:  # noqa: BLE001 - one client's packet must never take the DB down
                log.exception("packet from %s could not be processed", self.label)
                self.drop("a packet the DB could not process (see the traceback above)")
                break
            if reply is not None:
                out.append(reply)
            notified = notified or had_notify
        if out:
            self.send(b"".join(out))
        if notified:
            db._push_async_mail()

    def _handshake(self, msgs: list) -> None:
        if not msgs:
            self.drop("handshake packet holds no message",
                      poison="Failed to read receive client's name")
            return
        first = msgs[0]
        name = first.string.decode("utf-8", "surrogateescape")
        is_async = first.key.lower() == ASYNC_KEY
        accepted, packet = self.db.engine.connect(name, is_async, first.time)
        if not accepted:
            self.send(packet)
            self.drop(f"name {name!r} already in use", flush=True)
            return
        self.name, self.state = name, "live"
        self.last_packet = time.monotonic()
        self.db._by_name[name] = self
        log.info("client %s connected (%s)", self.label, "async" if is_async else "sync")
        self.send(packet)

    # ---- output and dropping -------------------------------------------------------------------
    def send(self, packet: bytes) -> None:
        transport = self.transport
        if transport is None or transport.is_closing():
            return
        queued = transport.get_write_buffer_size()
        if queued > self.db.send_queue_limit:
            self.drop(f"not reading: {queued} bytes queued for it")
            return
        transport.write(packet)

    def drop(self, reason: str, poison: Optional[str] = None, flush: bool = False) -> None:
        """Close this client, logging why; ``poison`` sends a Poison with that reason first."""
        transport = self.transport
        if self.state == "closed" or transport is None or transport.is_closing():
            return
        log.warning("dropping client %s: %s", self.label, reason)
        self.db.drops.append((self.label, reason))
        if poison is not None:
            transport.write(self.db.engine.poison(poison))
            flush = True
        if flush:
            transport.close()
        else:
            transport.abort()
        if self.state == "live":
            self.db._forget(self)
        self.state = "closed"

    def check_timeouts(self, now: float) -> None:
        if self.state in ("banner", "handshake") and now > self.deadline:
            if self.state == "banner":
                self.drop(f"no protocol banner within {self.db.handshake_timeout:g} s")
            else:
                self.drop(f"no handshake within {self.db.handshake_timeout:g} s",
                          poison="Failed to read receive client's name")
        elif self.state == "live" and now - self.last_packet > self.db.client_timeout:
            self.drop(f"{self.db.client_timeout:g} seconds of silence")


class MOOSDB:
    """A MOOSDB server for one community.

    ``MOOSDB(port=0)`` picks a free port (read ``db.port`` after start). Use ``await db.start()`` /
    ``await db.stop()`` inside an event loop, or ``with db.running_in_thread() as port:`` from
    synchronous code and tests.
    """

    def __init__(self, port: int = DEFAULT_PORT, community: str = DEFAULT_COMMUNITY,
                 host: str = "127.0.0.1", client_timeout: float = CLIENT_TIMEOUT,
                 handshake_timeout: float = HANDSHAKE_TIMEOUT, send_timeout: float = SEND_TIMEOUT,
                 max_packet: int = DEFAULT_MAX_PACKET,
                 send_queue_limit: int = SEND_QUEUE_LIMIT) -> None:
        self.host = host
        self.port = port
        self.client_timeout = client_timeout
        self.handshake_timeout = handshake_timeout
        self.send_timeout = send_timeout
        self.max_packet = max_packet
        self.send_queue_limit = send_queue_limit
        self.engine = DBEngine(community)
        # (client, reason) for the most recent drops: what `splash moos db` and tests inspect
        self.drops: Deque[Tuple[str, str]] = collections.deque(maxlen=1000)
        self._connections: Set[_Connection] = set()
        self._by_name: Dict[str, _Connection] = {}
        self._server: Optional[asyncio.AbstractServer] = None
        self._sweeper: Optional[asyncio.Task] = None

    @property
    def community(self) -> str:
        return self.engine.community

    @property
    def clients(self) -> List[str]:
        """Names of the connected clients, oldest first."""
        return self.engine.client_names

    async def start(self) -> None:
        """Listen; ``self.port`` is the real port afterwards."""
        loop = asyncio.get_running_loop()
        self._server = await loop.create_server(lambda: _Connection(self), self.host, self.port,
                                                reuse_address=True, backlog=LISTEN_BACKLOG)
        self.port = self._server.sockets[0].getsockname()[1]
        self._sweeper = loop.create_task(self._sweep())
        log.info("MOOSDB %s listening on %s:%d", self.engine.name, self.host, self.port)

    async def stop(self) -> None:
        """Stop listening and close every client."""
        if self._sweeper is not None:
            self._sweeper.cancel()
        if self._server is not None:
            self._server.close()
            await self._server.wait_closed()
            self._server = None
        for conn in list(self._connections):
            if conn.transport is not None:
                conn.transport.abort()
        await asyncio.sleep(0)  # let connection_lost run

    async def serve_forever(self) -> None:
        """Start and run until cancelled."""
        await self.start()
        try:
            await asyncio.Event().wait()
        finally:
            await self.stop()

    @contextlib.contextmanager
    def running_in_thread(self, timeout: float = 5.0) -> Iterator[int]:
        """Run the DB on its own event loop in a daemon thread; yields the port."""
        loop = asyncio.new_event_loop()
        ready = threading.Event()
        failure: List[BaseException] = []

        def run() -> None:
            asyncio.set_event_loop(loop)
            try:
                loop.run_until_complete(self.start())
            except BaseException as exc:  # noqa: BLE001 - handed to the starting thread
                failure.append(exc)
                ready.set()
                return
            ready.set()
            loop.run_forever()
            loop.run_until_complete(self.stop())
            loop.close()

        thread = threading.Thread(target=run, name=f"moosdb-{self.community}", daemon=True)
        thread.start()
        if not ready.wait(timeout):
            raise RuntimeError(f"MOOSDB did not start within {timeout} s")
        if failure:
            thread.join()
            raise failure[0]
        try:
            yield self.port
        finally:
            loop.call_soon_threadsafe(loop.stop)
            thread.join(timeout)

    # ---- internals used by connections ---------------------------------------------------------
    def _push_async_mail(self) -> None:
        for name, packet in self.engine.take_async_mail():
            conn = self._by_name.get(name)
            if conn is not None:
                conn.send(packet)

    def _forget(self, conn: _Connection) -> None:
        if self._by_name.get(conn.name) is conn:
            del self._by_name[conn.name]
            self.engine.disconnect(conn.name)
            log.info("client %s disconnected", conn.label)

    async def _sweep(self) -> None:
        while True:
            await asyncio.sleep(_SWEEP_PERIOD)
            now = time.monotonic()
            for conn in list(self._connections):
                conn.check_timeouts(now)
