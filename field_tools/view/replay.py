"""The replay of pulled logs as one JSON bundle the page plays by itself.

Everything comes from the field tools' model of the game (``rebuild`` + ``grid``, the events, the
reward scores): the page gets each role's position and heading on the grid (played back and
sought on the client, so a seek costs no round trip), the tagged / has-flag changes, the option
changes, the events, the capture times (the score steps) and the reward curve of each team.
"""
import math
from typing import Dict, List, Optional, Sequence

import numpy as np
import pandas as pd

from moos_missions.missions import gamevars

from ..game import RebuiltGame
from ..scores import Scores
from .scene import scene


def _list(values: np.ndarray, digits: int) -> List[Optional[float]]:
    """Rounded floats, NaN as null (JSON has no NaN)."""
    arr = np.round(np.asarray(values, dtype=float), digits)
    return [None if not math.isfinite(v) else v for v in arr.tolist()]


def _changes(times: np.ndarray, values: Sequence[object]) -> List[List[object]]:
    """[[t, value], ...] at each change of a held value (the first sample included)."""
    out: List[List[object]] = []
    for t, v in zip(times.tolist(), values):
        if not out or out[-1][1] != v:
            out.append([round(t, 3), v])
    return out


def _policy_states(game: RebuiltGame, role: str) -> List[List[object]]:
    """[[t, state], ...] of the role's POLICY_STATUS (its own log, else the shore's bridged copy):
    waiting, acting, stale, stopped."""
    rows, var = game.vehicles.get(role), "POLICY_STATUS"
    if (rows is None or not len(rows.rows(var))) and game.shore is not None:
        rows, var = game.shore, "POLICY_STATUS_" + role.upper()
    if rows is None:
        return []
    t, values, _ = rows.strings(var)
    states = []
    for text in values:
        try:
            states.append(gamevars.parse_pairs(text, var).get("state", "?"))
        except ValueError:
            states.append("?")
    return _changes(t, states)


def bundle(game: RebuiltGame, frame: pd.DataFrame, rate: float, scores: Optional[Scores] = None,
           missing: Sequence[str] = ()) -> Dict[str, object]:
    """The replay bundle of a rebuilt game and its grid (``grid(game, rate)``)."""
    out = scene(game.geometry, game.roles)
    times = np.unique(frame["time"].to_numpy()) if len(frame) else np.zeros(0)
    tracks: Dict[str, object] = {}
    for role in game.roles:
        rows = frame[frame["role"] == role]
        tracks[role] = {"x": _list(rows["x"].to_numpy(), 2), "y": _list(rows["y"].to_numpy(), 2),
                        "h": _list(rows["heading"].to_numpy(), 1), "speed": _list(rows["speed"].to_numpy(), 2),
                        "option": _changes(rows["time"].to_numpy(), [str(v) for v in rows["option"]]),
                        "tagged": [[round(t, 3), v] for t, v in game.tagged.changes.get(role, [])],
                        "has_flag": [[round(t, 3), v] for t, v in game.has_flag.changes.get(role, [])],
                        "policy": _policy_states(game, role)}
    reward = None
    if scores is not None:
        reward = {"time": _list(scores.time, 2),
                  "teams": {team: _list(scores.team_reward(team), 4) for team in ("blue", "red")},
                  "sha256": scores.sha256, "path": scores.path}
    out.update({"mode": "replay", "mission_hash": game.game.mission_hash, "start": round(game.start, 3),
                "end": round(game.end, 3), "grid": {"t0": round(float(times[0]), 3) if len(times) else game.start,
                                                   "rate": rate, "n": int(len(times))},
                "tracks": tracks, "events": [e.as_json() for e in game.events],
                "captures": {team: [round(e.time, 3) for e in game.events if e.kind == "capture" and e.team == team]
                             for team in ("blue", "red")},
                "reward": reward, "warnings": list(game.warnings), "missing": list(missing),
                "logs": [log.alog for log in game.game.logs]})
    return out
