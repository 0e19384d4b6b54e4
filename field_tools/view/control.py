"""The operator's buttons of the live view: exactly what `splash mission deploy|return|stop` posts.

What a button posts is ``moos_missions.launch.control.shore_posts`` and it is posted by that
module's ``send``, as the command line does: signed with the operator's name (MOOS client
``uSplashCtl_<operator>`` in pLogger's source column, aux ``operator=..,host=..,pid=..``) and read
back from the shoreside DB before the press counts as done. One more post, ``SPLASH_VIEW_PRESS``
(action, target, the page's address), lets the shoreside's log say which browser pressed it.
"""
from typing import Callable, List, Optional

from moos_missions.launch import control

from .live import LiveGame

PRESS_VAR = "SPLASH_VIEW_PRESS"


class Operator:
    """``press(action, target, operator, client)``: one button, posted to the shoreside at host:port."""

    def __init__(self, host: str, port: int, game: LiveGame, default_operator: Optional[str] = None,
                 say: Callable[[str], None] = print, timeout: float = 5.0) -> None:
        self.host, self.port, self.game = host, port, game
        self.default_operator = default_operator
        self.say, self.timeout = say, timeout

    def press(self, action: str, target: str, operator: str, client: str) -> List[List[object]]:
        """Post ``action`` (deploy, return, stop) for ``target`` (all, or a boat's role); returns
        [variable, value, confirmed] per post. ValueError (ControlError) for a bad action, boat or
        operator name; ConnectionError when the shoreside cannot be reached."""
        target = target.strip().lower() or "all"
        if target != "all" and target not in self.game.boats:
            raise control.ControlError("no boat %r in the game (known: %s)"
                                       % (target, ", ".join(sorted(self.game.boats)) or "none"))
        posts = control.shore_posts(action.strip().lower(), None if target == "all" else target)
        who = operator.strip() or self.default_operator
        record = "action=%s,target=%s,client=%s" % (action, target, "".join(c for c in client if c not in ",="))
        sent = control.send(self.host, self.port, posts + [(PRESS_VAR, record)], operator=who, timeout=self.timeout)
        self.say("%s (%s) pressed %s on %s: %s%s" % (sent.src_aux, client, action.upper(), target,
                                                    ", ".join("%s=%s" % p for p in posts),
                                                    "" if sent.ok else " (NOT all confirmed by the shoreside)"))
        return [[var, value, ok] for (var, value), ok in zip(sent.posts, sent.confirmed)]
