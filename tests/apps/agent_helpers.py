"""Drive pSplashAgent tick by tick without a network: a settable MOOS clock, recording comms, and
mail made from a game state, so every safety duty is checked deterministically."""
import math
from typing import List, Optional

import numpy as np

from moos_missions.apps.psplashagent import SplashAgent
from moos_missions.missions import gamevars as gv
from moos_missions.missions.field import FIELDS
from moos_missions.moos.mission import MissionFile
from splash.ctf import CTFGame

NAMES = ["blue_one", "blue_two", "red_one", "red_two"]


class Clock:
    """Stands in for the pymoos module: time() is whatever the test says."""

    def __init__(self, now: float = 1000.0) -> None:
        self.now = now

    def time(self) -> float:
        return self.now


class Msg:
    def __init__(self, key: str, value, when: float, source: str = "feed") -> None:
        self._key, self._value, self._time, self._source = key, value, when, source

    def source(self) -> str:
        return self._source

    def key(self) -> str:
        return self._key

    def is_double(self) -> bool:
        return isinstance(self._value, float)

    def double(self) -> float:
        return self._value if isinstance(self._value, float) else 0.0

    def string(self) -> str:
        return "" if isinstance(self._value, float) else str(self._value)

    def time(self) -> float:
        return self._time


class Comms:
    """Records every notify; ``up`` says whether the link is connected."""

    def __init__(self) -> None:
        self.posts: List[tuple] = []
        self.up = True

    def notify(self, name, value, when=-1):
        if not self.up:
            return False
        self.posts.append((name, value))
        return True

    def is_connected(self) -> bool:
        return self.up

    def register(self, *args) -> bool:
        return True

    def get_published(self):
        return {p[0] for p in self.posts}

    def get_registered(self):
        return set()


def make_app(block: str = "", policy: str = "attacker:easy", vname: str = "blue_one",
             field: str = "popolopen") -> SplashAgent:
    text = ("Community = %s\nProcessConfig = pSplashAgent\n{\n  field = %s\n  policy = %s\n%s}\n"
            % (vname, field, policy, block))
    app = SplashAgent(MissionFile.read(text), pymoos=Clock())
    app.comms = Comms()
    app.on_connect()
    app.on_startup()
    return app


def game_state(field_name: str = "popolopen", seed: int = 0, steps: int = 0):
    """A simulator game state (after ``steps`` heuristic steps) and its MOOS rendering."""
    from splash.ctf.policy import make_policy
    field = FIELDS[field_name]()
    cfg = field.sim_config()
    game = CTFGame(cfg, n_games=1, seed=seed)
    pols = [make_policy("heuristic:hard", cfg, a, 1, seed) for a in range(4)]
    for _ in range(steps):
        raw = game.observe(normalized=False)
        game.step(np.stack([p.act(raw[:, a]) for a, p in enumerate(pols)], 1))
    return field, cfg, game


def mail_of(field, game, now: float, me: str = "blue_one", tagged_vehicles: Optional[List[str]] = None,
            holders: Optional[dict] = None) -> List[Msg]:
    """The mail a vehicle gets for the engine's current state (game 0), stamped ``now``."""
    mx, my = field.to_moos(game.pos[0, :, 0], game.pos[0, :, 1])
    hd = field.heading_to_moos(game.heading[0])
    out = []
    for a, name in enumerate(NAMES):
        if name == me:
            out += [Msg("NAV_X", float(mx[a]), now), Msg("NAV_Y", float(my[a]), now),
                    Msg("NAV_HEADING", float(hd[a]), now), Msg("NAV_SPEED", float(game.speed[0, a]), now)]
        else:
            report = gv.format_node_report(name, float(mx[a]), float(my[a]), float(game.speed[0, a]),
                                           float(hd[a]), group=name.split("_")[0], time=now)
            out.append(Msg("NODE_REPORT_" + name.upper(), report, now))
    flags = [gv.FlagSpec("red", *field.red_flag, (holders or {}).get("red"), 10.0, {}),
             gv.FlagSpec("blue", *field.blue_flag, (holders or {}).get("blue"), 10.0, {})]
    out.append(Msg("FLAG_SUMMARY", gv.format_flag_summary(flags), now))
    out.append(Msg("TAGGED_VEHICLES", gv.format_names(tagged_vehicles or []), now))
    return out


def posted(app, name: str) -> list:
    return [v for n, v in app.comms.posts if n == name]


def commands(app) -> list:
    """(speed, heading) pairs of the RLA_* commands posted so far."""
    return list(zip(posted(app, "RLA_SPEED"), posted(app, "RLA_HEADING")))


def angle_diff(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0) if math.isfinite(a) and math.isfinite(b) else math.inf
