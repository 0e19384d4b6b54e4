"""DEPLOY / RETURN / STOP without pMarineViewer: what the shoreside expects, and posting it there.

The shoreside's uFldShoreBroker qbridges ``FOO_ALL`` and ``FOO_<VNAME>`` to ``FOO`` on the vehicles
(``VNAME`` upper-cased, as pMarineViewer's per-vehicle commands post it), so an operator acts by
posting those names in the shoreside MOOSDB. :func:`shore_posts` is the one table of what each
action posts, taken from the charles-2025 / wp-2025 shoreside viewer (field.md A.3.8):

* deploy: the DEPLOY button (``DEPLOY_ALL=true``, ``MOOS_MANUAL_OVERRIDE_ALL=false``,
  ``RETURN_ALL=false``, ``STATION_KEEP_ALL=false``); for one boat the viewer's DEPLOY command with
  station keeping cleared too;
* return: the viewer's RETURN command (``DEPLOY=true``, override off, ``RETURN=true``) with the
  RETURN button's ``STATION_KEEP=false`` (and ``OZONE_TAGS=false`` for all boats). The command, not
  the bare button, because ``RETURN_ALL=true`` alone leaves a stopped boat (``DEPLOY=false``) where it
  is: the .bhv's RETURNING mode lives under ``DEPLOY=true``;
* stop: the PAUSE button (``DEPLOY_ALL=false``, ``MOOS_MANUAL_OVERRIDE_ALL=true``,
  ``AQUATICUS_GAME_STATE=pause``); for one boat its DEPLOY and override only. The helm all-stops
  and pMarinePID zeroes thrust (field.md A.1.5).

:func:`send` connects with our client, posts, and reads every variable back from the DB, so a
press is reported as done only when the shoreside holds it. Every post carries its sender: the MOOS
client name (``uSplashCtl_<operator>``, pLogger's source column) and the aux source
``operator=..,host=..,pid=..`` (the shoreside's pLogger has ``LogAuxSrc = true``). The live view
calls the same two functions.
"""
import getpass
import os
import re
import socket
import threading
import time
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple

from moos_missions.moos import codec, moostime
from moos_missions.moos.client import AsyncClient
from moos_missions.moos.codec import MOOSMsg

ACTIONS = ("deploy", "return", "stop")
DEFAULT_SHORE_PORT = 9000
APP_PREFIX = "uSplashCtl"
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


class ControlError(ValueError):
    """A control request that cannot be posted as asked; says which part."""


def shore_posts(action: str, boat: Optional[str] = None) -> List[Tuple[str, str]]:
    """The (variable, string value) posts, in order, that ``action`` makes in the shoreside MOOSDB.

    ``boat`` is a vehicle's community name (``blue_one``); None means every boat (``*_ALL``).
    """
    if action not in ACTIONS:
        raise ControlError("action %r is not one of %s" % (action, ", ".join(ACTIONS)))
    if boat is not None and not _NAME.match(boat):
        raise ControlError("boat %r is not a MOOS community name (letters, digits, _)" % boat)
    suffix = "_ALL" if boat is None else "_" + boat.upper()
    if action == "deploy":
        posts = [("DEPLOY", "true"), ("MOOS_MANUAL_OVERRIDE", "false"), ("RETURN", "false"),
                 ("STATION_KEEP", "false")]
    elif action == "return":
        posts = [("DEPLOY", "true"), ("MOOS_MANUAL_OVERRIDE", "false"), ("RETURN", "true"),
                 ("STATION_KEEP", "false")]
    else:
        posts = [("DEPLOY", "false"), ("MOOS_MANUAL_OVERRIDE", "true")]
    out = [(var + suffix, value) for var, value in posts]
    if boat is None:  # shore-local switches the buttons add
        out += {"deploy": [], "return": [("OZONE_TAGS", "false")],
                "stop": [("AQUATICUS_GAME_STATE", "pause")]}[action]
    return out


def posts_for(action: str, boats: Sequence[str] = ()) -> List[Tuple[str, str]]:
    """:func:`shore_posts` for each boat in turn, or for all boats when ``boats`` is empty."""
    if not boats:
        return shore_posts(action)
    return [post for boat in boats for post in shore_posts(action, boat)]


def parse_shore(shore: str) -> Tuple[str, int]:
    """``HOST[:PORT]`` -> (host, port); the port defaults to the shoreside MOOSDB's 9000."""
    host, sep, port = shore.strip().rpartition(":")
    if not sep:
        host, port = port, str(DEFAULT_SHORE_PORT)
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ControlError("--shore %r is not HOST[:PORT]" % shore)
    return host, int(port)


def sender(operator: Optional[str] = None) -> Tuple[str, str]:
    """(MOOS client name, aux source) that name who posts: the operator, this host and process."""
    op = operator if operator is not None else (os.environ.get("SPLASH_OPERATOR") or _login())
    op = op.strip()
    if not op or not re.match(r"^[A-Za-z0-9_.-]+$", op):
        raise ControlError("operator %r: use letters, digits, '.', '_' or '-'" % op)
    return "%s_%s" % (APP_PREFIX, re.sub(r"[.-]", "_", op)), \
        "operator=%s,host=%s,pid=%d" % (op, socket.gethostname(), os.getpid())


def _login() -> str:
    try:
        return getpass.getuser()
    except (KeyError, OSError):  # no passwd entry, as in some containers
        return "operator"


class Sent(NamedTuple):
    """What :func:`send` did: each post and what the shoreside DB holds for it afterwards."""
    host: str
    port: int
    name: str
    src_aux: str
    posts: List[Tuple[str, str]]
    held: Dict[str, Tuple[str, str, float]]  # variable -> (value, source, MOOS time) read back

    @property
    def confirmed(self) -> List[bool]:
        """Per post: the DB holds our value from us (a later post by someone else is not ours)."""
        return [self.held.get(var, ())[:2] == (value, self.name) for var, value in self.posts]

    @property
    def ok(self) -> bool:
        return all(self.confirmed)

    def as_dict(self) -> dict:
        return {"shore": "%s:%d" % (self.host, self.port), "sender": self.name, "src_aux": self.src_aux,
                "ok": self.ok,
                "posts": [{"var": var, "value": value, "confirmed": c,
                           "held": list(self.held[var]) if var in self.held else None}
                          for (var, value), c in zip(self.posts, self.confirmed)]}


def send(host: str, port: int, posts: Sequence[Tuple[str, str]], operator: Optional[str] = None,
         timeout: float = 5.0) -> Sent:
    """Post ``posts`` in the MOOSDB at host:port and read each back; ConnectionError if unreachable.

    The client takes the DB's clock (time correction on, also on the DB's host), so the posts carry
    the community's warped MOOS time, as the viewer's would: a vehicle helm ignores mail more than
    ``ok_skew`` (60 s) off its clock, and at warp W unwarped stamps are that far off.
    """
    name, aux = sender(operator)
    posts = [(str(var), str(value)) for var, value in posts]
    if not posts:
        raise ControlError("nothing to post")
    skew = moostime.get_skew()  # process-wide: put back for the process's other clients
    client = AsyncClient()
    client.quiet = True  # MOOS corrects a quiet client's clock also on the DB's own host
    wanted = {var for var, _ in posts}
    held: Dict[str, Tuple[str, str, float]] = {}
    got = threading.Event()

    def on_mail() -> bool:
        for msg in client.fetch():
            if msg.msg_type == codec.NOTIFY and msg.key in wanted:
                value = msg.text if msg.data_type != codec.DOUBLE else "%g" % msg.double
                held[msg.key] = (value, msg.src, msg.time)
        if all(held.get(var, ())[:2] == (value, name) for var, value in posts):
            got.set()
        return True

    client.on_connect = lambda: True
    client.on_mail = on_mail
    client.run(host, port, name)
    try:
        deadline = time.monotonic() + timeout
        if not client.wait_until_connected(timeout):
            why = client.poison_reason or "no MOOSDB answered"
            raise ConnectionError("shoreside MOOSDB %s:%d: %s within %g s" % (host, port, why, timeout))
        for var, value in posts:
            if not client.post(MOOSMsg(codec.NOTIFY, codec.STRING, key=var, string=value, src_aux=aux)):
                raise ConnectionError("shoreside MOOSDB %s:%d: could not queue %s" % (host, port, var))
        for var in wanted:  # the DB answers a registration with the value it holds
            client.post(MOOSMsg(codec.REGISTER, codec.DOUBLE, key=var, double=0.0))
        got.wait(max(0.0, deadline - time.monotonic()))
    finally:
        client.close()
        moostime.set_skew(skew)
    return Sent(host, port, name, aux, posts, dict(held))
