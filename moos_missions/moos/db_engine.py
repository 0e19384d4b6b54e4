"""What a MOOSDB does with messages, free of sockets and event loops (moos_protocol.md §3).

Kept apart from the asyncio server (`db.py`) so that every semantic rule (register replies with the
current value, type locking, intervals, wildcard filters, the pull/push mail rules, the DB_*
variables, server requests) can be driven and checked packet by packet. Mail is held as encoded
message bytes: a NOTIFY is encoded once however many clients receive it, and a delivery is a join.
"""
import logging
import socket
import time
from typing import Dict, List, Optional, Tuple, Union

from . import db_vars, moostime
from .codec import (ASYNC_KEY, DOUBLE, NOTIFY, NULL, POISON, REGISTER, SERVER_REQUEST, STRING,
                    TIMING, UNREGISTER, WELCOME, WILDCARD_REGISTER, WILDCARD_UNREGISTER, MOOSMsg,
                    encode_message, encode_packet, encode_packet_from_encoded)
from .wildcard import wildcard_match

log = logging.getLogger(__name__)

NOT_SET = "~"  # data type of a variable registered for but never written
REFRESH_PERIOD = 2.0  # DB_* variables are re-posted at most this often (DB seconds)
DEFAULT_COMMUNITY = "#1"
PUSH_PACKET_MAX = 1024  # messages per pushed packet


class _Variable:
    """One DB variable: its current value (the last accepted NOTIFY) and who subscribes to it."""

    __slots__ = ("name", "data_type", "current", "writes", "writers", "created", "moos_time",
                 "rate", "writes_at_refresh", "subscribers")

    def __init__(self, name: str, created: float, data_type: str = NOT_SET) -> None:
        self.name = name
        self.data_type = data_type
        self.current: Optional[MOOSMsg] = None
        self.writes = 0
        self.writers: set = set()
        self.created = created  # wall clock
        self.moos_time = -1.0  # DB MOOSTime of the last write
        self.rate = 0.0  # writes per DB second over the last refresh period
        self.writes_at_refresh = 0
        # subscriber name -> [minimum interval, DB time of the last delivery]
        self.subscribers: Dict[str, List[float]] = {}

    @property
    def last_writer(self) -> str:
        return self.current.src if self.current is not None else ""

    def clear(self) -> None:
        self.data_type = NOT_SET
        self.current = None
        self.writes = 0
        self.writers.clear()
        self.moos_time = -1.0
        self.rate = 0.0
        self.writes_at_refresh = 0


class _Client:
    """A connected client: its held mail (encoded messages) and timing statistics."""

    __slots__ = ("name", "is_async", "mail", "qos")

    def __init__(self, name: str, is_async: bool) -> None:
        self.name = name
        self.is_async = is_async
        self.mail: List[bytes] = []
        self.qos = db_vars.LatencyStats()


def parse_filter(spec: str) -> Tuple[str, str, float]:
    """``AppPattern=..,VarPattern=..,Interval=..`` -> (app, var, interval); absent parts are ''/0.

    Keys are case-sensitive and values trimmed, as the real DB reads them; an empty app pattern
    matches no one, so a spec without one registers nothing.
    """
    fields: Dict[str, str] = {}
    for part in spec.split(","):
        key, sep, value = part.partition("=")
        if sep:
            fields[key.strip()] = value.strip()
    try:
        interval = float(fields.get("Interval", "0") or 0)
    except ValueError:
        log.warning("wildcard registration %r: Interval is not a number, using 0", spec)
        interval = 0.0
    return fields.get("AppPattern", ""), fields.get("VarPattern", ""), interval


class DBEngine:
    """The variables, subscriptions and mailboxes of one MOOS community."""

    def __init__(self, community: str = DEFAULT_COMMUNITY) -> None:
        self.community = community
        self.name = f"MOOSDB_{community}"
        self.hostname = socket.gethostname()  # told to clients in the Welcome
        self.start_time = self.local_time()
        self._last_refresh = self.start_time
        self._vars: Dict[str, _Variable] = {}
        self._clients: Dict[str, _Client] = {}  # in connection order
        self._filters: Dict[str, Dict[Tuple[str, str], float]] = {}  # src -> (app, var) -> interval
        wall = time.time()
        for key in db_vars.DOUBLE_VARIABLES + db_vars.STRING_VARIABLES:
            self._vars[key] = _Variable(key, wall, DOUBLE if key in db_vars.DOUBLE_VARIABLES
                                        else STRING)

    @staticmethod
    def local_time() -> float:
        """The DB's MOOSTime: the warped local clock (a DB has no skew, §5.1)."""
        return moostime.local_time()

    # ---- connections -------------------------------------------------------------------------
    @property
    def client_names(self) -> List[str]:
        """Connected clients, oldest first."""
        return list(self._clients)

    def poison(self, reason: str) -> bytes:
        """A Poison packet (§1.5) carrying ``reason``."""
        return encode_packet([MOOSMsg(POISON, STRING, "", string=_raw(reason),
                                      time=self.local_time())])

    def connect(self, name: str, is_async: bool, client_time: float) -> Tuple[bool, bytes]:
        """Admit a handshaken client: (True, Welcome packet), or (False, Poison) on a name clash."""
        if name in self._clients:
            return False, self.poison(f'A client of this name ("{name}") already exists')
        now = self.local_time()
        welcome = MOOSMsg(WELCOME, DOUBLE, "", double=now - client_time, string=ASYNC_KEY,
                          time=now, src_aux=f"hostname={self.hostname}", community=self.community)
        self._clients[name] = _Client(name, is_async)
        self._post_self(db_vars.DB_EVENT, f"connected={name}", now)
        return True, encode_packet([welcome])

    def disconnect(self, name: str) -> None:
        """Forget a client's subscriptions, wildcard filters and held mail (§1.8)."""
        if self._clients.pop(name, None) is None:
            return
        self._filters.pop(name, None)
        for var in self._vars.values():
            var.subscribers.pop(name, None)
        self._post_self(db_vars.DB_EVENT, f"disconnected={name}", self.local_time())

    # ---- packets -----------------------------------------------------------------------------
    def handle_packet(self, name: str, msgs: List[MOOSMsg]) -> Tuple[Optional[bytes], bool]:
        """Process one packet from client ``name``: (reply packet or None, whether it held a NOTIFY).

        A sync client always gets exactly one reply starting with a NULL; an async client gets one
        only when there is something to say (an echoed timing message, mail, request answers).
        """
        client = self._clients[name]
        now = self.local_time()
        reply: List[bytes] = []
        if not client.is_async:
            reply.append(encode_message(MOOSMsg(NULL, DOUBLE, double=now)))
        if msgs and msgs[0].msg_type == TIMING:
            timing, msgs = msgs[0], msgs[1:]
            if client.is_async:
                client.qos.add((now - timing.time) * 1000.0)
            timing.double, timing.double2 = now, 0.0
            reply.append(encode_message(timing))
        answers: List[bytes] = []
        notified = False
        for msg in msgs:
            kind = msg.msg_type
            if kind == NOTIFY:
                self._notify(msg, now)
                notified = True
            elif kind == REGISTER:
                self._register(msg.src, msg.key, msg.double, now)
            elif kind == WILDCARD_REGISTER:
                self._wildcard_register(msg.src, msg.string.decode("utf-8", "replace"), now)
            elif kind == UNREGISTER:
                var = self._vars.get(msg.key)
                if var is not None:
                    var.subscribers.pop(msg.src, None)
            elif kind == WILDCARD_UNREGISTER:
                self._wildcard_unregister(msg.src, msg.string.decode("utf-8", "replace"))
            elif kind == SERVER_REQUEST:
                answers.extend(self._server_request(msg, now))
        if now - self._last_refresh >= REFRESH_PERIOD:
            self._refresh(now)
        if msgs and client.mail:
            reply.extend(client.mail)
            client.mail = []
        reply.extend(answers)
        return (encode_packet_from_encoded(reply) if reply else None), notified

    def take_async_mail(self) -> List[Tuple[str, bytes]]:
        """Every async client's held mail as packets: what a NOTIFY anywhere triggers.

        At most PUSH_PACKET_MAX messages go in one packet, so that a client that empties its
        inbox after each packet (pymoos keeps at most 2048 unread) never overflows it.
        """
        pushes = []
        for client in self._clients.values():
            if client.is_async and client.mail:
                mail = client.mail
                client.mail = []
                for start in range(0, len(mail), PUSH_PACKET_MAX):
                    pushes.append((client.name, encode_packet_from_encoded(
                        mail[start:start + PUSH_PACKET_MAX])))
        return pushes

    # ---- message kinds -----------------------------------------------------------------------
    def _variable(self, key: str) -> _Variable:
        var = self._vars.get(key)
        if var is None:
            var = self._vars[key] = _Variable(key, time.time())
        return var

    def _notify(self, msg: MOOSMsg, now: float) -> None:
        var = self._vars.get(msg.key) or self._variable(msg.key)
        if var.writes == 0:
            var.data_type = msg.data_type
            self._apply_filters(var, msg.src)
        elif var.data_type != msg.data_type:
            log.info('Attempting to update var "%s" which is type %s with data type %s by client %s '
                     "(=%s)", msg.key, var.data_type, msg.data_type, msg.src, _log_value(msg))
            return
        if not msg.community:
            msg.community = self.community
        data = encode_message(msg)  # once, for every subscriber
        var.current = msg
        var.writes += 1
        var.writers.add(msg.src)
        var.moos_time = now
        clients = self._clients
        for sub_name, sub in var.subscribers.items():
            if sub[0] > 0.0:
                if now - sub[1] < sub[0]:
                    continue  # inside the minimum interval: dropped, not deferred (B.1)
                sub[1] = now
            client = clients.get(sub_name)
            if client is not None:
                client.mail.append(data)

    def _register(self, name: str, key: str, interval: float, now: float) -> None:
        var = self._variable(key)
        cur = var.current
        if cur is None:
            var.subscribers[name] = [interval, float("-inf")]
            return
        var.subscribers[name] = [interval, now]
        is_double = cur.data_type == DOUBLE
        copy = MOOSMsg(NOTIFY, cur.data_type, key, cur.double if is_double else -1.0,
                       b"" if is_double else cur.string, cur.time, -1.0, -1, cur.src,
                       cur.src_aux, cur.community)
        client = self._clients.get(name)
        if client is not None:
            client.mail.append(encode_message(copy))

    def _apply_filters(self, var: _Variable, writer: str) -> None:
        """A variable's first write subscribes every client whose stored filter matches it."""
        for name, filters in self._filters.items():
            for (app, pattern), interval in filters.items():
                if wildcard_match(app, writer) and wildcard_match(pattern, var.name):
                    var.subscribers[name] = [interval, float("-inf")]

    def _matching(self, app: str, pattern: str) -> List[_Variable]:
        return [var for var in self._vars.values()
                if wildcard_match(app, var.last_writer) and wildcard_match(pattern, var.name)]

    def _wildcard_register(self, name: str, spec: str, now: float) -> None:
        app, pattern, interval = parse_filter(spec)
        self._filters.setdefault(name, {})[(app, pattern)] = interval
        for var in self._matching(app, pattern):
            self._register(name, var.name, interval, now)

    def _wildcard_unregister(self, name: str, spec: str) -> None:
        # the stored filter stays, as in the real DB: later first writes still subscribe (§3.3)
        app, pattern, _ = parse_filter(spec)
        for var in self._matching(app, pattern):
            var.subscribers.pop(name, None)

    def _server_request(self, msg: MOOSMsg, now: float) -> List[bytes]:
        key = msg.key
        if key == "ALL":
            return [encode_message(self._all_entry(var, msg.id)) for var in self._vars.values()]
        if "VAR_SUMMARY" in key:
            names = ",".join(sorted(self._vars))
            return [encode_message(MOOSMsg(NOTIFY, STRING, "VAR_SUMMARY", string=_raw(names),
                                           time=now, id=msg.id, src=self.name))]
        if "PROC_SUMMARY" in key:
            lists = self._rw_lists()
            return [encode_message(MOOSMsg(
                NOTIFY, STRING, "PROC_SUMMARY",
                string=_raw(db_vars.proc_summary_text(name, *lists.get(name, ((), ())))),
                time=now - self.start_time, id=msg.id, src=self.name)) for name in self._clients]
        if "DB_CLEAR" in key:
            for var in self._vars.values():
                var.clear()
            for client in self._clients.values():
                client.mail = []
        return []

    def _all_entry(self, var: _Variable, msg_id: int) -> MOOSMsg:
        cur = var.current
        if cur is None:
            return MOOSMsg(NOTIFY, var.data_type, var.name, time=-1.0, double2=var.rate, id=msg_id)
        return MOOSMsg(NOTIFY, var.data_type, var.name, cur.double, cur.string,
                       var.moos_time - self.start_time, var.rate, msg_id, cur.src, cur.src_aux,
                       cur.community)

    # ---- the DB's own variables ----------------------------------------------------------------
    def _post_self(self, key: str, value: Union[str, float], now: float) -> None:
        if isinstance(value, str):
            msg = MOOSMsg(NOTIFY, STRING, key, self.start_time, _raw(value), now, src=self.name,
                          community=self.community)
        else:
            msg = MOOSMsg(NOTIFY, DOUBLE, key, float(value), b"", now, src=self.name,
                          community=self.community)
        self._notify(msg, now)

    def _rw_lists(self) -> Dict[str, Tuple[List[str], List[str]]]:
        """client -> (sorted subscribed names, sorted published names), connected clients only."""
        lists: Dict[str, Tuple[List[str], List[str]]] = {n: ([], []) for n in self._clients}
        for key in sorted(self._vars):
            var = self._vars[key]
            for name in var.subscribers:
                if name in lists:
                    lists[name][0].append(key)
            for name in var.writers:
                if name in lists:
                    lists[name][1].append(key)
        return lists

    def _refresh(self, now: float) -> None:
        elapsed = now - self._last_refresh
        self._last_refresh = now
        for var in self._vars.values():
            var.rate = (var.writes - var.writes_at_refresh) / elapsed if elapsed > 0 else 0.0
            var.writes_at_refresh = var.writes
        newest_first = list(reversed(self._clients))
        self._post_self(db_vars.DB_TIME, now, now)
        self._post_self(db_vars.DB_UPTIME, now - self.start_time, now)
        self._post_self(db_vars.DB_CLIENTS, db_vars.clients_text(newest_first), now)
        self._post_self(db_vars.DB_QOS, db_vars.qos_text(
            {name: client.qos for name, client in self._clients.items()}), now)
        lists = self._rw_lists()
        self._post_self(db_vars.DB_RWSUMMARY, db_vars.rw_summary_text(
            [(name,) + lists[name] for name in newest_first]), now)
        self._post_self(db_vars.DB_VARSUMMARY, self._var_summary(), now)

    def _var_summary(self) -> str:
        lines = []
        warp = moostime.get_time_warp()
        for key in sorted(self._vars):
            var = self._vars[key]
            cur = var.current
            if cur is not None:
                writer, value = cur.src, db_vars.value_text(var.data_type, cur.double, cur.string)
            else:
                writer = (db_vars.PLACEHOLDER_WRITER if key in db_vars.STRING_VARIABLES
                          or key in db_vars.DOUBLE_VARIABLES else db_vars.NEVER_WRITTEN)
                value = ""
            wall = var.moos_time / warp if cur is not None else var.created
            lines.append(db_vars.var_summary_line(key, wall, writer, var.rate,
                                                  var.data_type, value))
        return "\n".join(lines)


def _raw(text: str) -> bytes:
    """Text built from client-supplied names, back to bytes: names that were not valid UTF-8 on
    the wire (decoded with surrogateescape) go out exactly as they came in."""
    return text.encode("utf-8", "surrogateescape")


def _log_value(msg: MOOSMsg) -> str:
    """The rejected value as the real DB prints it in its type-lock warning."""
    if msg.data_type == DOUBLE:
        return f"{msg.double:<20.4f}"
    if msg.data_type == "B":
        return f"BINARY DATA [{len(msg.string) / 1000:.3f} kB]"
    return msg.string.decode("utf-8", "replace")
