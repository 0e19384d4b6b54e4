"""The live view's connection to the shoreside MOOSDB: a pymoos client (the real one when present).

The client registers for every variable (the shore's traffic is what its pLogger logs anyway),
hands each message to the ``LiveGame`` and keeps reconnecting. pymoos says only "not connected",
so while it is not, a TCP probe of the DB's port says why (refused, timed out, no route), to
stderr and to the page, and the retrying goes on until the view is stopped.
"""
import os
import re
import socket
import sys
import threading
from typing import Any, Callable, Optional

from moos_missions.moos import load_pymoos
from moos_missions.moos.app import mail_value

from .live import LiveGame

PROBE_PERIOD = 2.0   # s between the probes (and messages) while the DB cannot be reached


def probe(host: str, port: int, timeout: float = 1.0) -> str:
    """'' if a TCP connection to host:port opens, else the reason it does not."""
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return ""
    except socket.timeout:
        return "no answer within %g s" % timeout
    except OSError as exc:
        return exc.strerror or str(exc)


class ShoreLink:
    """One client of the shoreside MOOSDB feeding ``game``; ``post`` sends a variable."""

    def __init__(self, game: LiveGame, host: str, port: int, name: Optional[str] = None, warp: float = 1.0,
                 say: Callable[[str], None] = lambda text: print(text, file=sys.stderr, flush=True),
                 pymoos: Any = None) -> None:
        # a MOOSDB refuses a second client of a name: every laptop on the dock may watch
        self.game, self.host, self.port = game, host, port
        self.name = name or "uSplashView_%s_%d" % (re.sub(r"[^A-Za-z0-9]", "_", socket.gethostname()), os.getpid())
        self.say = say
        self.pymoos = pymoos or load_pymoos()
        self.pymoos.set_moos_timewarp(max(warp, 1e-3))
        self.comms = self.pymoos.comms()
        self.comms.set_on_connect_callback(self._on_connect)
        self.comms.set_on_mail_callback(self._on_mail)
        self._stop = threading.Event()
        self._watch: Optional[threading.Thread] = None

    @property
    def where(self) -> str:
        return "%s:%d" % (self.host, self.port)

    def start(self) -> None:
        self.comms.run(self.host, self.port, self.name)
        self._watch = threading.Thread(target=self._watch_link, name="view-link", daemon=True)
        self._watch.start()

    def stop(self) -> None:
        self._stop.set()
        if self._watch is not None:
            self._watch.join(5.0)
        self.comms.close(True)

    def moos_time(self) -> float:
        return float(self.pymoos.time())

    def connected(self) -> bool:
        return bool(self.comms.is_connected())

    def post(self, var: str, value: Any) -> bool:
        """Notify one variable on the shoreside (False when not connected or refused)."""
        return bool(self.connected() and self.comms.notify(var, value, -1))

    def _on_connect(self) -> bool:
        self.comms.register("*", "*", 0)
        return True

    def _on_mail(self) -> bool:
        for msg in self.comms.fetch():
            self.game.handle(msg.key(), mail_value(msg), msg.time(), msg.source())
        return True

    def _watch_link(self) -> None:
        """Tell the page and the operator whether the DB is there, and why not."""
        was: Optional[bool] = None
        while not self._stop.is_set():
            up = self.connected()
            if up and was is not True:
                self.game.set_link("connected", "connected to the shoreside MOOSDB at %s" % self.where)
                self.say("connected to the shoreside MOOSDB at %s" % self.where)
            elif not up:
                reason = probe(self.host, self.port)
                text = ("cannot reach the shoreside MOOSDB at %s: %s; retrying every %g s"
                        % (self.where, reason or "it takes the TCP connection but the MOOS handshake does not "
                           "complete (see the client's message above)", PROBE_PERIOD)
                        if was is not None or reason else "connecting to the shoreside MOOSDB at %s" % self.where)
                self.game.set_link("down" if reason or was else "connecting", text)
                if reason or was:
                    self.say(text)
            was = up
            self._stop.wait(0.5 if up else PROBE_PERIOD)
