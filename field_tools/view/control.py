"""The operator's buttons of the live view: what `splash mission deploy|return|stop` posts.

What each button posts comes from ``moos_missions.launch.control`` (the same function the command
line uses); before it, the press itself is posted as ``SPLASH_VIEW_PRESS`` (action, target,
operator, the page's address), so the shoreside's pLogger keeps who pressed what and when.
"""
from typing import Callable, List

from moos_missions.launch import control

from .link import ShoreLink
from .live import LiveGame

PRESS_VAR = "SPLASH_VIEW_PRESS"


class Operator:
    """``press(action, target, operator, client)`` posts one button's variables via ``link``."""

    def __init__(self, link: ShoreLink, game: LiveGame, say: Callable[[str], None] = print) -> None:
        self.link, self.game, self.say = link, game, say

    def press(self, action: str, target: str, operator: str, client: str) -> List[List[str]]:
        """Post what ``action`` (deploy, return, stop) on ``target`` (all or a role) needs; the
        posted (variable, value) pairs. ValueError for an unknown action or boat, ConnectionError
        when the shoreside is not connected or refuses a post."""
        target = target.strip().lower() or "all"
        if target != "all" and target not in self.game.boats:
            raise ValueError("no boat %r in the game (known: %s)" % (target, ", ".join(sorted(self.game.boats)) or "none"))
        posts = control.posts(action.strip().lower(), None if target == "all" else target)
        if not self.link.connected():
            raise ConnectionError("not connected to the shoreside MOOSDB at %s: nothing posted" % self.link.where)
        record = "action=%s,target=%s,operator=%s,client=%s" % (action, target, _clean(operator), _clean(client))
        sent = []
        for var, value in [(PRESS_VAR, record)] + list(posts):
            if not self.link.post(var, value):
                raise ConnectionError("the shoreside MOOSDB at %s refused %s=%s (posted before it: %s)"
                                      % (self.link.where, var, value, ", ".join("%s=%s" % p for p in sent) or "nothing"))
            sent.append((var, str(value)))
        self.say("%s pressed %s on %s: posted %s" % (operator, action, target, ", ".join("%s=%s" % p for p in sent[1:])))
        return [list(p) for p in sent]


def _clean(text: str) -> str:
    """A value safe inside a MOOS comma list of KEY=value."""
    return "".join("_" if c in ",=\n" else c for c in text.strip())[:60] or "?"
