"""The asynchronous MOOS client engine (MOOSAsyncCommClient semantics, moos_protocol.md §1.6-§1.8).

A writer thread owns the connection: it connects (retrying every second), handshakes, calls the
on-connect callback, then sends the outbox as one packet whenever there is work, putting a TIMING
message first when more than a second has passed since the last one, which keeps the DB from
timing us out. A reader thread per connection decodes incoming packets, learns the clock skew from
the echoed TIMING message, hands routed mail to active queues and the rest to the inbox, then calls
the mail callback. All threads are daemons.

A link that dies without the DB closing it (a WiFi drop on the water) would otherwise look
connected until TCP gives up, minutes later, while a backseat app acts on stale mail. The DB
echoes our TIMING message about every second, so silence for ``link_timeout`` seconds (default
5 s, ``None`` to wait forever as MOOS does) means the link is dead: we hang up and reconnect.

Where MOOS drops data quietly we do not: a full outbox refuses (or, if configured, blocks for a
bounded time) instead of discarding half of it; an overfull inbox discards its oldest mail with a
warning and a counter (never from the packet just received) rather than purging itself; mail already received survives a reconnect; and
``close()`` flushes the outbox before it hangs up.

MOOS has no acknowledgements, but the DB answers our TIMING message only after it has processed
the packet that carried it, so its echo confirms everything sent up to that packet. When a link
dies, what was written to the socket after the last confirmed packet may be lost with it (a killed
DB, a dead WiFi link): that number is counted in ``unconfirmed_at_hangup`` and logged, so a
message is delivered, refused at ``post``, counted as unsent, or counted as unconfirmed - never
lost without a word (docs/MOOS_GUARANTEES.md).
"""
import collections
import logging
import queue
import socket
import threading
import time as _time
from typing import Callable, Deque, Dict, List, Optional, Set, Tuple

from . import codec, moostime
from .codec import MOOSMsg

log = logging.getLogger(__name__)

TIMING_PERIOD = 1.0  # real seconds between TIMING messages
WRITER_IDLE_WAIT = 0.333
RECONNECT_PAUSE = 1.0
LINK_TIMEOUT = 5.0  # real seconds without a byte from the DB before the link counts as dead
HANDSHAKE_TIMEOUT = 10.0  # the DB handshakes one client at a time, 100 ms each
SOCKET_BUFFER = 128 * 1024
# one receive buffer per connection, read into and copied out at the size that arrived: recv()
# would allocate RECV_SIZE per call and shrink it, and across many reader threads those holes
# fragment glibc's heaps (a process of 24 subscribers grew 45 MB in 10 minutes, issue 14)
RECV_SIZE = 64 * 1024
DEFAULT_BOX_LIMIT = 2048
OUTBOX_POLICIES = ("reject", "block")


def _safe_call(what: str, func: Callable, *args) -> bool:
    """Run a user callback; an exception is logged (pymoos aborts the process) and gives False."""
    try:
        return bool(func(*args))
    except Exception:  # noqa: BLE001 - a user callback must never kill a comms thread
        log.exception("%s callback raised; carrying on", what)
        return False


def _receive(sock: socket.socket, buf: bytearray) -> bytes:
    """What one recv() brings, read into the connection's buffer and copied out at its size."""
    n = sock.recv_into(buf)
    return bytes(memoryview(buf)[:n])


def format_interval(interval: float) -> str:
    """An interval as C++ default stream formatting writes it (0, 0.5, 2) for wildcard specs."""
    return "%g" % interval


class ActiveQueue:
    """A named queue with its own daemon thread that calls ``func(msg)`` for each routed message."""

    def __init__(self, name: str, func: Callable[[MOOSMsg], object]) -> None:
        self.name = name
        self.func = func
        self._queue: "queue.Queue[Optional[MOOSMsg]]" = queue.Queue()
        self._thread = threading.Thread(target=self._run, name=f"moos-aq-{name}", daemon=True)
        self._thread.start()

    def put(self, msg: MOOSMsg) -> None:
        self._queue.put(msg)

    def _run(self) -> None:
        while True:
            msg = self._queue.get()
            if msg is None:
                return
            _safe_call(f"active queue {self.name!r}", self.func, msg)

    def stop(self, timeout: float = 1.0) -> None:
        """Deliver what is queued, then end the thread."""
        self._queue.put(None)
        if self._thread is not threading.current_thread():
            self._thread.join(timeout)


class AsyncClient:
    """One asynchronous connection to a MOOSDB, reconnecting until closed."""

    def __init__(self) -> None:
        self.host = ""
        self.port = 0
        self.name = ""
        self.community = ""
        self.db_hostname = ""
        self.on_connect: Optional[Callable[[], object]] = None
        self.on_mail: Optional[Callable[[], object]] = None
        self.on_disconnect: Optional[Callable[[], object]] = None
        self.quiet = False
        self.time_correction = True  # the user's wish (do_local_time_correction)
        self.timewarp_scale_factor = 0.2
        self.outbox_limit = DEFAULT_BOX_LIMIT
        self.outbox_policy = "reject"
        self.outbox_block_timeout = 1.0
        self.link_timeout: Optional[float] = LINK_TIMEOUT
        self.inbox_limit = DEFAULT_BOX_LIMIT
        self.published: Set[str] = set()
        self.registered: Set[str] = set()
        self.poison_reason: Optional[str] = None
        self.bytes_sent = self.bytes_read = self.messages_sent = self.messages_read = 0
        self.dropped_inbox = 0  # oldest unread mail discarded because the inbox overflowed
        self.dropped_outbox = 0  # queued mail that never left because the link went down
        self.unconfirmed_at_hangup = 0  # sent, but the DB never confirmed it before the link died
        self._lock = threading.Lock()
        # outbox became non-empty / has room / link went down; posters take the bare lock and
        # signal only the empty -> non-empty step, so a burst of posts wakes the writer once
        self._work = threading.Condition(self._lock)
        self._outbox: Deque[bytes] = collections.deque()  # encoded messages, in posting order
        self._inbox: Deque[MOOSMsg] = collections.deque()
        self._routes: Dict[str, Set[str]] = {}
        self._queues: Dict[str, ActiveQueue] = {}
        self._request_lock = threading.Lock()
        self._request_replies: "Optional[queue.Queue[List[MOOSMsg]]]" = None
        self._next_id = 0
        self._sock: Optional[socket.socket] = None
        self._rx = bytearray()  # this connection's receive buffer (see RECV_SIZE)
        self._connected = threading.Event()
        self._link_down = threading.Event()
        self._given_up = threading.Event()  # poisoned or closed: no connection will come
        self._stop = threading.Event()
        self._writer: Optional[threading.Thread] = None
        self._reader: Optional[threading.Thread] = None
        self._correcting = False  # skew learning actually on for this connection
        self._db_async = False
        self._outgoing_delay = 0.0
        self._packets_received = 0
        self._nice_close = True
        # this session: messages written to the socket, the (TIMING stamp, count written up to
        # its packet) still awaiting their echo, and the count the last echo confirmed
        self._session_sent = 0
        self._in_flight: Deque[Tuple[float, int]] = collections.deque()
        self._confirmed = 0

    # ---- lifecycle -------------------------------------------------------------------------

    @property
    def running(self) -> bool:
        return self._writer is not None

    @property
    def connected(self) -> bool:
        return self._connected.is_set()

    def run(self, host: str, port: int, name: str) -> bool:
        """Start the writer thread, which connects and keeps reconnecting. False if already running."""
        if self.running:
            log.warning("client %r is already running", self.name)
            return False
        self.host, self.port, self.name = host, int(port), name
        self.poison_reason = None
        self._stop.clear()
        self._given_up.clear()
        if self.on_connect is None:
            log.warning("client %r has no on-connect callback: nothing will be registered", name)
        self._writer = threading.Thread(target=self._writer_main, name=f"moos-writer-{name}",
                                        daemon=True)
        self._writer.start()
        return True

    def wait_until_connected(self, timeout: float) -> bool:
        """Wait up to ``timeout`` s; returns early with False once poisoned or closed."""
        deadline = _time.monotonic() + timeout
        while not self._connected.is_set():
            left = deadline - _time.monotonic()
            if left <= 0 or self._given_up.is_set():
                break
            self._given_up.wait(min(left, 0.1))
        return self._connected.is_set()

    def close(self, nice: bool = True, timeout: float = 2.0) -> bool:
        """Stop all threads. ``nice`` sends what is still in the outbox first."""
        writer = self._writer
        if writer is None:
            return True
        self._nice_close = nice
        with self._work:
            self._stop.set()
            self._given_up.set()
            self._work.notify_all()
        if not nice:
            self._abort_socket()
        if threading.current_thread() not in (writer, self._reader):  # not from a callback
            writer.join(timeout)
            if writer.is_alive():  # stuck sending to a DB that stopped reading
                self._abort_socket()
                writer.join(timeout)
        with self._lock:
            queues = list(self._queues.values())
            self._queues.clear()
            self._routes.clear()
            self._inbox.clear()
            unsent = len(self._outbox)
            self._outbox.clear()
        if unsent:
            self.dropped_outbox += unsent
            log.warning("%s: closed with %d messages unsent", self.name, unsent)
        for q in queues:
            q.stop()
        self._writer = None
        return True

    def _abort_socket(self) -> None:
        sock = self._sock
        if sock is not None:
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass

    # ---- posting ---------------------------------------------------------------------------

    def post(self, msg: MOOSMsg, count_id: bool = True, keep_source: bool = False) -> bool:
        """Stamp, encode and queue a message for the writer (the client's Post).

        Sets ``src`` to our name (unless ``keep_source``, as pShare forwards mail under its
        writer's name), the next id (unless ``count_id`` is False, as for server
        requests) and MOOSTime when ``time`` is -1. False while not connected, and when the outbox
        stays full: at once under the "reject" policy, after ``outbox_block_timeout`` s under
        "block". A message is either queued or the caller is told; it is never dropped silently.
        Encoding here, on the caller's thread, leaves the writer only a join per packet; a
        message that cannot be encoded raises here, before anything is queued.
        """
        outbox = self._outbox
        # The lock keeps ids in queue order and a post from racing a hang-up's count of what
        # was left unsent; acquire/release costs half of a ``with`` here (CPython 3.11).
        self._lock.acquire()
        try:
            if not self._connected.is_set():
                return False
            if len(outbox) >= self.outbox_limit:
                if self.outbox_policy == "block" and threading.current_thread() is not self._writer:
                    self._work.wait_for(self._outbox_has_room, self.outbox_block_timeout)
                if len(outbox) >= self.outbox_limit or not self._connected.is_set():
                    return False
            if not keep_source or not msg.src:
                msg.src = self.name
            if msg.time == -1.0:
                msg.time = moostime.moos_time()
            if count_id:
                msg.id = self._next_id
            outbox.append(codec.encode_message(msg))
            if count_id:
                self._next_id += 1
            if len(outbox) == 1:
                self._work.notify()  # only the writer waits for work
        finally:
            self._lock.release()
        return True

    def _outbox_has_room(self) -> bool:
        return (len(self._outbox) < self.outbox_limit or not self._connected.is_set()
                or self._stop.is_set())

    @property
    def unsent(self) -> int:
        return len(self._outbox)

    def server_request(self, what: str, timeout: float = 2.0) -> Optional[List[MOOSMsg]]:
        """Ask the DB (``ALL``, ``VAR_SUMMARY``, ``PROC_SUMMARY``, ...); None if no reply in time."""
        with self._request_lock:
            replies: "queue.Queue[List[MOOSMsg]]" = queue.Queue()
            self._request_replies = replies
            try:
                msg = MOOSMsg(codec.SERVER_REQUEST, codec.STRING, key=what,
                              id=codec.SERVER_REQUEST_ID)
                if not self.post(msg, count_id=False):
                    return None
                try:
                    return replies.get(timeout=timeout)
                except queue.Empty:
                    return None
            finally:
                self._request_replies = None

    # ---- inbox and active queues -------------------------------------------------------------

    def fetch(self) -> List[MOOSMsg]:
        """Take all pending mail."""
        with self._lock:
            mail = list(self._inbox)
            self._inbox.clear()
        return mail

    @property
    def unread(self) -> int:
        return len(self._inbox)

    def add_active_queue(self, name: str, func: Callable[[MOOSMsg], object]) -> bool:
        with self._lock:
            if name in self._queues:
                return False
            self._queues[name] = ActiveQueue(name, func)
        return True

    def remove_active_queue(self, name: str) -> bool:
        with self._lock:
            q = self._queues.pop(name, None)
            for queues in self._routes.values():
                queues.discard(name)
        if q is None:
            return False
        q.stop()
        return True

    def has_active_queue(self, name: str) -> bool:
        return name in self._queues

    def add_route(self, queue_name: str, msg_name: str) -> bool:
        with self._lock:
            if queue_name not in self._queues:
                return False
            self._routes.setdefault(msg_name, set()).add(queue_name)
        return True

    def remove_route(self, queue_name: str, msg_name: str) -> bool:
        with self._lock:
            queues = self._routes.get(msg_name, set())
            if queue_name not in queues:
                return False
            queues.discard(queue_name)
            if not queues:
                del self._routes[msg_name]
        return True

    def routing(self) -> Dict[str, Set[str]]:
        """Message name -> names of the active queues it goes to."""
        with self._lock:
            return {k: set(v) for k, v in self._routes.items()}

    # ---- the writer thread -----------------------------------------------------------------

    def _writer_main(self) -> None:
        while not self._stop.is_set():
            reader = self._connect()
            if reader is None:
                if self.poison_reason is not None:
                    self._given_up.set()
                    return  # MOOS never retries after Poison
                self._stop.wait(RECONNECT_PAUSE)
                continue
            self._serve(reader)
            if not self._stop.is_set():
                self._stop.wait(RECONNECT_PAUSE)

    def _connect(self) -> Optional[codec.PacketReader]:
        """Open the socket and handshake; the PacketReader holds any bytes after the Welcome."""
        try:
            sock = socket.create_connection((self.host, self.port), timeout=HANDSHAKE_TIMEOUT)
        except OSError as exc:
            log.debug("%s: cannot connect to %s:%d: %s", self.name, self.host, self.port, exc)
            return None
        self._rx = bytearray(RECV_SIZE)  # new per connection: a lingering old reader keeps its own
        try:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SOCKET_BUFFER)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, SOCKET_BUFFER)
            reader = self._handshake(sock)
        except (OSError, codec.ProtocolError) as exc:
            log.warning("%s: handshake with %s:%d failed: %s", self.name, self.host, self.port, exc)
            reader = None
        if reader is None:
            sock.close()
            return None
        sock.settimeout(self.link_timeout)  # recv and sendall both give up on a silent link
        self._sock = sock
        return reader

    def _handshake(self, sock: socket.socket) -> Optional[codec.PacketReader]:
        if self.time_correction:
            moostime.set_skew(0.0)
        hello = MOOSMsg(codec.DATA, codec.STRING, key=codec.ASYNC_KEY, string=self.name,
                        time=moostime.moos_time())
        sock.sendall(codec.BANNER)  # on its own: a banner split across segments confuses the DB
        sock.sendall(codec.encode_packet([hello]))
        reader = codec.PacketReader()
        packets: List[List[MOOSMsg]] = []
        while not packets:
            data = _receive(sock, self._rx)
            if not data:
                raise OSError("the DB closed the connection during the handshake")
            packets = reader.feed(data)
        reply = packets[0][0] if packets[0] else MOOSMsg()
        if reply.msg_type == codec.POISON:
            self.poison_reason = reply.string.decode("utf-8", "replace")
            log.error("%s: the DB refused us: %s", self.name, self.poison_reason)
            return None
        if reply.msg_type != codec.WELCOME:
            raise codec.ProtocolError(f"expected a Welcome, got message type {reply.msg_type!r}")
        self._welcome(reply)
        for extra in packets[1:]:
            self._handle_packet(extra)
        return reader

    def _welcome(self, msg: MOOSMsg) -> None:
        self.community = msg.community
        self._db_async = msg.string == codec.ASYNC_KEY.encode()
        self.db_hostname = ""
        for part in msg.src_aux.split(","):
            key, _, value = part.partition("=")
            if key.strip().lower() == "hostname":
                self.db_hostname = value.strip()
        same_host = bool(msg.src_aux) and self.db_hostname == socket.gethostname()
        # MOOS couples these oddly: only a non-quiet client skips correction on the DB's host
        self._correcting = self.time_correction and not (not self.quiet and same_host)
        if self._correcting:
            moostime.set_skew(msg.double)
        self._packets_received = 0
        self._outgoing_delay = 0.0

    def _serve(self, reader: codec.PacketReader) -> None:
        """One connected session: start the reader, call on-connect, write until the link drops."""
        sock = self._sock
        assert sock is not None
        self._link_down.clear()
        self._session_sent = self._confirmed = 0
        self._in_flight.clear()
        self._connected.set()
        self._reader = threading.Thread(target=self._reader_main, args=(sock, reader, self._rx),
                                        name=f"moos-reader-{self.name}", daemon=True)
        self._reader.start()
        if self.on_connect is not None:
            _safe_call("on-connect", self.on_connect)
        try:
            self._write_loop(sock)
        except OSError as exc:
            if not self._stop.is_set():
                log.warning("%s: lost the DB while sending: %s", self.name, exc)
        self._hang_up(sock)

    def _write_loop(self, sock: socket.socket) -> None:
        last_timing = -float("inf")
        outbox = self._outbox
        while True:
            with self._work:
                if not outbox and not self._stop.is_set() and not self._link_down.is_set():
                    self._work.wait(WRITER_IDLE_WAIT)
                if self._link_down.is_set() or (self._stop.is_set() and not self._nice_close):
                    return
                full = len(outbox) >= self.outbox_limit
                batch = list(outbox)
                outbox.clear()
                if full:
                    self._work.notify_all()  # room for blocked posters
            stopping = self._stop.is_set()
            now = _time.monotonic()
            mail = len(batch)
            stamp = None
            if now - last_timing > TIMING_PERIOD and not stopping:
                stamp = moostime.local_time()
                batch.insert(0, codec.encode_message(MOOSMsg(
                    codec.TIMING, codec.DOUBLE, key=codec.TIMING_KEY, double=0.0, time=stamp)))
                last_timing = now
            if batch:
                packet = codec.encode_packet_from_encoded(batch)
                self._session_sent += mail
                if stamp is not None:
                    with self._lock:
                        self._in_flight.append((stamp, self._session_sent))
                sock.sendall(packet)
                self.bytes_sent += len(packet)
                self.messages_sent += len(batch)
            if stopping:
                return
            delay = self._outgoing_delay
            warp = moostime.get_time_warp()
            if warp > 1.0:
                delay = max(delay, warp * self.timewarp_scale_factor / 1000.0)
            if delay > 0:
                self._stop.wait(delay)

    def _hang_up(self, sock: socket.socket) -> None:
        """Tear the session down: the reader ends, registrations are forgotten (as MOOS does)."""
        with self._work:
            self._mark_down()
            lost = len(self._outbox)
            self._outbox.clear()
            unconfirmed = 0 if self._stop.is_set() else self._session_sent - self._confirmed
            self._in_flight.clear()
        if lost:
            self.dropped_outbox += lost
            log.warning("%s: %d queued messages were not sent before the link went down",
                        self.name, lost)
        if unconfirmed:
            self.unconfirmed_at_hangup += unconfirmed
            log.warning("%s: the link went down before the DB confirmed the last %d messages "
                        "sent: they may be lost", self.name, unconfirmed)
        self._abort_socket()
        sock.close()
        if self._reader is not None and self._reader is not threading.current_thread():
            self._reader.join(2.0)
        self._sock = None
        if self.on_disconnect is not None:
            _safe_call("on-disconnect", self.on_disconnect)

    # ---- the reader thread -----------------------------------------------------------------

    def _reader_main(self, sock: socket.socket, reader: codec.PacketReader, rx: bytearray) -> None:
        try:
            while not self._link_down.is_set():
                data = _receive(sock, rx)
                if not data:
                    break
                self.bytes_read += len(data)
                try:
                    packets = reader.feed(data)
                except codec.ProtocolError as exc:
                    log.warning("%s: bad packet from the DB: %s", self.name, exc.reason)
                    packets = exc.packets + ([exc.messages] if exc.messages else [])
                    for packet in packets:
                        self._handle_packet(packet)
                    if reader.broken:
                        break
                    continue
                for packet in packets:
                    self._handle_packet(packet)
        except socket.timeout:
            if not self._link_down.is_set() and not self._stop.is_set():
                log.warning("%s: nothing from the DB for %g s: the link is dead, reconnecting",
                            self.name, self.link_timeout)
        except OSError as exc:
            if not self._link_down.is_set() and not self._stop.is_set():
                log.warning("%s: lost the DB while reading: %s", self.name, exc)
        with self._work:
            self._mark_down()

    def _mark_down(self) -> None:
        """Under the lock: the link is gone, and with it our registrations (as in MOOS)."""
        self._link_down.set()
        self._connected.clear()
        self.registered.clear()
        self._work.notify_all()

    def _confirm(self, stamp: float) -> None:
        """An echoed TIMING: the DB has processed every packet up to the one it came in."""
        with self._lock:
            in_flight = self._in_flight
            while in_flight and in_flight[0][0] <= stamp:
                self._confirmed = in_flight.popleft()[1]

    def _handle_packet(self, msgs: List[MOOSMsg]) -> None:
        rx = moostime.local_time()
        self._packets_received += 1
        self.messages_read += len(msgs)
        if msgs and msgs[0].msg_type == codec.TIMING:
            first = msgs[0]
            self._confirm(first.time)
            if self._packets_received > 1 and self._correcting:
                moostime.update_skew(first.time, first.double, rx)
            if self._db_async and first.double2 >= 0:
                self._outgoing_delay = first.double2
        elif msgs and msgs[0].msg_type == codec.NULL and self._correcting:
            moostime.update_skew(rx, msgs[0].double, rx)  # no send time: the legs are taken equal
        mail = [m for m in msgs if m.msg_type not in (codec.TIMING, codec.NULL)]
        if not mail:
            return
        waiting = self._request_replies
        if waiting is not None:
            replies = [m for m in mail if m.id == codec.SERVER_REQUEST_ID]
            if replies:
                waiting.put(replies)
                mail = [m for m in mail if m.id != codec.SERVER_REQUEST_ID]
        with self._lock:
            unread = len(self._inbox)
            if not self._routes:
                self._inbox.extend(mail)
            else:
                for msg in mail:
                    queues = self._routes.get(msg.key) if msg.msg_type == codec.NOTIFY else None
                    if queues:
                        for name in queues:
                            self._queues[name].put(msg)
                    else:
                        self._inbox.append(msg)
            added = len(self._inbox) - unread
            # mail left unread from earlier packets makes room; a new packet is kept whole
            overflow = min(unread, unread + added - self.inbox_limit)
            for _ in range(max(0, overflow)):
                self._inbox.popleft()
        if overflow > 0:
            self.dropped_inbox += overflow
            log.warning("%s: over %d unread messages: discarded the %d oldest", self.name,
                        self.inbox_limit, overflow)
        if added and self.on_mail is not None:
            _safe_call("on-mail", self.on_mail)
