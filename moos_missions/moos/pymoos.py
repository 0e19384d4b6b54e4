"""A pure-Python drop-in for ``pymoos`` 2021.1 (moos_protocol.md §4), over :mod:`.client`.

Same module functions, class names, method and argument names, return types and callback threads
(on-connect on the writer thread, mail on the reader thread, each active queue on its own), so code
written for pymoos runs unchanged; ``moos_missions.moos.load_pymoos()`` picks this or the real one.

Deliberate differences, all harmless for pymoos code:

* a callback that raises is logged and the client carries on (pymoos aborts the process);
* active-queue routing is exact: a routed variable never lands in ``fetch()`` (pymoos misroutes
  messages that follow an unrouted one in the same packet);
* nothing is lost quietly: ``notify`` keeps text after a NUL (pymoos cuts it), a full outbox makes
  ``notify`` return False, or block for a bounded time under ``set_outbox_policy("block")``
  (pymoos drops half its outbox and returns True), and mail already received survives a reconnect;
* waiting methods release the GIL; ``close()`` takes no argument if you like;
* extensions: ``unregister``, ``server_request``, ``set_on_disconnect_callback``,
  ``set_outbox_policy``, ``get_number_of_dropped_messages``.
"""
import inspect
import numbers
import sys
from typing import Callable, List, Optional, Set

from . import codec, moostime
from .client import AsyncClient, format_interval
from .codec import MOOSMsg


class pyMOOSException(Exception):  # noqa: N801 - pymoos' name
    """Registered by pymoos; its callbacks actually raise RuntimeError."""


def time(apply_timewartping: bool = True) -> float:
    """MOOSTime: the local clock (times the warp) plus the skew learned from the DB."""
    return moostime.moos_time(apply_timewartping)


def local_time(apply_timewartping: bool = True) -> float:
    """The local clock (times the warp), without the DB skew."""
    return moostime.local_time(apply_timewartping)


def set_moos_timewarp(warp: float) -> bool:
    """Process-wide time warp; False outside (0, 400]."""
    return moostime.set_time_warp(warp)


def get_moos_timewarp() -> float:
    return moostime.get_time_warp()


def is_little_end_in() -> bool:
    return sys.byteorder == "little"


class moos_msg:  # noqa: N801 - pymoos' name
    """Read-only view of one received message, with pymoos' accessors."""

    __slots__ = ("_msg",)

    def __init__(self, msg: MOOSMsg) -> None:
        self._msg = msg

    def time(self) -> float:
        return self._msg.time

    def name(self) -> str:
        return self._msg.key

    key = name

    def is_name(self, name: str) -> bool:
        """Case-insensitive, as CMOOSMsg::IsName."""
        return self._msg.key.upper() == name.upper()

    def source(self) -> str:
        return self._msg.src

    def source_aux(self) -> str:
        return self._msg.src_aux

    def community(self) -> str:
        return self._msg.community

    def is_double(self) -> bool:
        return self._msg.is_double()

    def double(self) -> float:
        return self._msg.double

    def double_aux(self) -> float:
        return self._msg.double2

    def is_string(self) -> bool:
        return self._msg.is_string()

    def string(self) -> str:
        """The string value; UnicodeDecodeError for binary that is not UTF-8, as pymoos."""
        return self._msg.text

    def is_binary(self) -> bool:
        return self._msg.is_binary()

    def binary_data(self) -> bytes:
        return self._msg.string

    def binary_data_size(self) -> int:
        return len(self._msg.string) if self._msg.is_binary() else 0

    def mark_as_binary(self) -> None:
        self._msg.data_type = codec.BINARY

    def trace(self) -> None:
        m = self._msg
        value = m.double if m.is_double() else (
            f"*binary* {len(m.string)} B" if m.is_binary() else m.string.decode("utf-8", "replace"))
        print(f"type={m.msg_type} time={m.time:.3f} {m.key}={value} source={m.src}:{m.src_aux} "
              f"community={m.community}")

    def __repr__(self) -> str:
        return f"moos_msg({self._msg!r})"


class moos_msg_list(list):  # noqa: N801 - pymoos' name
    """What ``fetch()`` returns: a list of :class:`moos_msg`."""


def _signature(*names: str, **defaults: object) -> inspect.Signature:
    params = [inspect.Parameter(n, inspect.Parameter.POSITIONAL_OR_KEYWORD,
                                default=defaults.get(n, inspect.Parameter.empty)) for n in names]
    return inspect.Signature(params)


# pymoos' overloads, in the order pybind11 tries them
_REGISTER = _signature("name", "interval", interval=0.0)
_REGISTER_WILDCARD = _signature("var_pattern", "app_pattern", "interval")
_UNREGISTER = _signature("name")
_UNREGISTER_WILDCARD = _signature("var_pattern", "app_pattern")


_UNSET = object()  # an argument not given


def _is_number(value: object) -> bool:
    return isinstance(value, numbers.Real)


def _bind(what: str, overloads: List[inspect.Signature], args: tuple, kwargs: dict,
          accept: Callable[[dict], bool]) -> dict:
    """Pick the first overload the arguments fit, as pybind11 does; TypeError otherwise."""
    for sig in overloads:
        try:
            bound = sig.bind(*args, **kwargs)
        except TypeError:
            continue
        bound.apply_defaults()
        if accept(bound.arguments):
            return dict(bound.arguments)
    shapes = "; ".join(f"{what}{sig}" for sig in overloads)
    raise TypeError(f"{what}(): incompatible function arguments. Supported: {shapes}")


class comms:  # noqa: N801 - pymoos' name
    """An asynchronous MOOS client with pymoos' interface."""

    def __init__(self) -> None:
        self._client = AsyncClient()

    def __del__(self) -> None:
        # as pymoos' destructor: a forgotten comms must not keep its name taken at the DB
        client = getattr(self, "_client", None)
        if client is not None and client.running:
            client.close(nice=False, timeout=0.5)

    # ---- connection ------------------------------------------------------------------------

    def run(self, server: str, port: int, name: str) -> bool:
        """Start the comms threads; they connect (retrying every second). False if running."""
        return self._client.run(server, port, name)

    def close(self, nice: bool = True) -> bool:
        """Flush the outbox (if ``nice``), stop the threads and drop active queues."""
        return self._client.close(nice)

    def wait_until_connected(self, n_ms: int) -> bool:
        return self._client.wait_until_connected(n_ms / 1000.0)

    def is_running(self) -> bool:
        return self._client.running

    def is_connected(self) -> bool:
        return self._client.connected

    def is_asynchronous(self) -> bool:
        return True

    def get_community_name(self) -> str:
        return self._client.community

    def get_moos_name(self) -> str:
        return self._client.name

    def get_description(self) -> str:
        return f"{self._client.host}:{self._client.port}"

    def set_on_connect_callback(self, func: Callable[[], object]) -> bool:
        """``func()`` runs on the writer thread after every (re)connect: register there."""
        self._client.on_connect = func
        return True

    def set_on_mail_callback(self, func: Callable[[], object]) -> bool:
        """``func()`` runs on the reader thread after each packet that leaves mail to fetch."""
        self._client.on_mail = func
        return True

    def set_on_disconnect_callback(self, func: Callable[[], object]) -> bool:
        """Extension: ``func()`` runs on the writer thread whenever the link to the DB is lost."""
        self._client.on_disconnect = func
        return True

    # ---- mail ------------------------------------------------------------------------------

    def fetch(self) -> moos_msg_list:
        return moos_msg_list(map(moos_msg, self._client.fetch()))

    def notify(self, name: str, value: object, aux_src: object = _UNSET,
               time: object = _UNSET) -> bool:
        """``notify(name, value, time=-1)`` or ``notify(name, value, aux_src, time=-1)``.

        As pymoos' overloads: a number in third place is the time, a str the aux source. str and
        bytes go out as strings (type S), numbers as doubles (D); time -1 means now. False if not
        connected or the outbox is full; nothing is queued then.
        """
        if aux_src is _UNSET or isinstance(aux_src, str):
            stamp = -1.0 if time is _UNSET else time
        elif time is _UNSET:
            aux_src, stamp = _UNSET, aux_src
        else:
            raise TypeError("notify(): aux_src must be a str")
        if type(stamp) is not float and not _is_number(stamp):  # the ABC check is slow
            raise TypeError(f"notify(): time must be a number, not {type(stamp).__name__}")
        aux = "" if aux_src is _UNSET else str(aux_src)
        if value is None:
            raise RuntimeError("basic_string: construction from null is not valid")
        # positional: the hot path of every publisher
        if isinstance(value, (str, bytes, bytearray)):
            msg = MOOSMsg(codec.NOTIFY, codec.STRING, name, -1.0, value, float(stamp), -1.0, -1,
                          "", aux)
        elif isinstance(value, (float, int)) or _is_number(value):
            msg = MOOSMsg(codec.NOTIFY, codec.DOUBLE, name, float(value), b"", float(stamp), -1.0,
                          -1, "", aux)
        else:
            raise TypeError(f"notify(): value must be str, bytes or a number, not "
                            f"{type(value).__name__}")
        self._client.published.add(name)
        return self._client.post(msg)

    def notify_binary(self, name: str, binary_data: object, time: float = -1) -> bool:
        """Publish bytes as type B; every byte is kept."""
        self._client.published.add(name)
        return self._client.post(MOOSMsg(codec.NOTIFY, codec.BINARY, key=name,
                                         string=binary_data, time=float(time)))

    def register(self, *args: object, **kwargs: object) -> bool:
        """``register(name, interval=0)`` or ``register(var_pattern, app_pattern, interval)``."""
        a = _bind("register", [_REGISTER, _REGISTER_WILDCARD], args, kwargs,
                  lambda b: _is_number(b["interval"]))
        if "name" in a:
            return self._subscribe(codec.REGISTER, a["name"], float(a["interval"]))
        return self._wildcard(codec.WILDCARD_REGISTER, a["var_pattern"], a["app_pattern"],
                              float(a["interval"]))

    def unregister(self, *args: object, **kwargs: object) -> bool:
        """Extension: ``unregister(name)`` or ``unregister(var_pattern, app_pattern)``."""
        a = _bind("unregister", [_UNREGISTER, _UNREGISTER_WILDCARD], args, kwargs, lambda b: True)
        if "name" in a:
            return self._subscribe(codec.UNREGISTER, a["name"], 0.0)
        return self._wildcard(codec.WILDCARD_UNREGISTER, a["var_pattern"], a["app_pattern"], 0.0)

    def _subscribe(self, msg_type: str, name: str, interval: float) -> bool:
        if not name:
            return False
        ok = self._client.post(MOOSMsg(msg_type, codec.DOUBLE, key=name, double=interval))
        if ok and msg_type == codec.REGISTER:
            self._client.registered.add(name)
        elif ok:
            self._client.registered.discard(name)
        return ok

    def _wildcard(self, msg_type: str, var_pattern: str, app_pattern: str,
                  interval: float) -> bool:
        spec = f"AppPattern={app_pattern},VarPattern={var_pattern},Interval={format_interval(interval)}"
        return self._client.post(MOOSMsg(msg_type, codec.STRING, key=self._client.name,
                                         string=spec))

    def server_request(self, name: str, timeout: float = 2.0) -> Optional[moos_msg_list]:
        """Extension: ask the DB (``ALL``, ``VAR_SUMMARY``, ``PROC_SUMMARY``); None on no reply."""
        replies = self._client.server_request(name, timeout)
        return None if replies is None else moos_msg_list(moos_msg(m) for m in replies)

    def is_registered_for(self, name: str) -> bool:
        return name in self._client.registered

    def get_registered(self) -> Set[str]:
        return set(self._client.registered)

    def get_published(self) -> Set[str]:
        return set(self._client.published)

    # ---- active queues ---------------------------------------------------------------------

    def add_active_queue(self, queue_name: str, func: Callable[[moos_msg], object]) -> bool:
        """A queue with its own thread calling ``func(msg)`` for each message routed to it."""
        return self._client.add_active_queue(queue_name, lambda m: func(moos_msg(m)))

    def add_message_route_to_active_queue(self, queue_name: str, msg_name: str) -> bool:
        return self._client.add_route(queue_name, msg_name)

    def remove_message_route_to_active_queue(self, queue_name: str, msg_name: str) -> bool:
        return self._client.remove_route(queue_name, msg_name)

    def remove_active_queue(self, queue_name: str) -> bool:
        return self._client.remove_active_queue(queue_name)

    def has_active_queue(self, queue_name: str) -> bool:
        return self._client.has_active_queue(queue_name)

    def print_message_to_active_queue_routing(self) -> None:
        for msg_name, queues in sorted(self._client.routing().items()):
            print(f"{msg_name} -> {', '.join(sorted(queues))}")

    # ---- counters and settings -------------------------------------------------------------

    def get_number_of_unread_messages(self) -> int:
        return self._client.unread

    def get_number_of_unsent_messages(self) -> int:
        return self._client.unsent

    def get_number_bytes_sent(self) -> int:
        return self._client.bytes_sent

    def get_number_bytes_read(self) -> int:
        return self._client.bytes_read

    def get_number_messages_sent(self) -> int:
        return self._client.messages_sent

    def get_number_message_read(self) -> int:
        return self._client.messages_read

    def get_number_of_dropped_messages(self) -> int:
        """Extension: mail discarded by an overfull inbox or left unsent when the link dropped."""
        return self._client.dropped_inbox + self._client.dropped_outbox

    def get_number_of_unconfirmed_messages(self) -> int:
        """Extension: messages sent that the DB had not confirmed (by echoing our timing message)
        when a link went down: they may have been lost with it."""
        return self._client.unconfirmed_at_hangup

    def set_link_timeout(self, seconds: Optional[float]) -> bool:
        """Extension: real seconds of silence from the DB after which the link counts as dead and
        the client reconnects (default 5; the DB echoes our timing message every ~1 s). ``None``
        waits forever, as pymoos does. Applies from the next connection."""
        if seconds is not None and not (seconds > 0 and seconds == seconds):
            return False
        self._client.link_timeout = None if seconds is None else float(seconds)
        return True

    def set_outbox_policy(self, policy: str, limit: Optional[int] = None,
                          timeout: Optional[float] = None) -> bool:
        """Extension: what ``notify`` does on a full outbox.

        ``"reject"`` (default) returns False at once; ``"block"`` waits up to ``timeout`` s for
        room, then returns False. ``limit`` is the outbox size (default 2048, as MOOS).
        """
        if policy not in ("reject", "block") or (limit is not None and limit < 1):
            return False
        self._client.outbox_policy = policy
        if limit is not None:
            self._client.outbox_limit = int(limit)
        if timeout is not None:
            self._client.outbox_block_timeout = float(timeout)
        return True

    def set_comms_control_timewarp_scale_factor(self, scale_factor: float) -> None:
        """Writer pause per packet at warp > 1 is warp x this (ms); clamped to [0, 10]."""
        self._client.timewarp_scale_factor = min(max(float(scale_factor), 0.0), 10.0)

    def get_comms_control_timewarp_scale_factor(self) -> float:
        return self._client.timewarp_scale_factor

    def do_local_time_correction(self, b: bool) -> None:
        """Whether this client learns the process-wide clock skew from the DB."""
        self._client.time_correction = bool(b)

    def set_quiet(self, b: bool) -> None:
        """As MOOS, quiet also skips the same-host shortcut that turns time correction off."""
        self._client.quiet = bool(b)

    def set_verbose_debug(self, b: bool) -> None:
        """Verbose debugging is Python logging here: set the level of 'moos_missions.moos'."""

    def set_comms_tick(self, comms_tick: int) -> bool:
        """Meaningless for an asynchronous client, as in pymoos."""
        return True

    def enable_comms_status_monitoring(self, enable: bool) -> None:
        """Comms status monitoring is not offered (pymoos' status objects cannot be built)."""

    def get_client_comms_status(self, client: str, status: object) -> bool:
        return False

    def get_client_comms_statuses(self, statuses: object) -> bool:
        return False
