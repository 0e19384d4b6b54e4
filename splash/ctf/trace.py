"""A compact recording of games over time, for plots, animations and checks after the fact.

Rendering only ever reads a `Trace`, so drawing a game can never change its physics. A trace holds a
chosen subset of the games a `CTFGame` steps (usually game 0 of a match): one snapshot at reset and
one after every step, with arrays shaped ``(n_steps, n_games, ...)``. It saves to a versioned,
pickle-free ``.npz`` (plain arrays plus the game configuration as JSON).
"""
import dataclasses
import json
import os
import zipfile
import zlib
from typing import Dict, List, Optional, Sequence, Union

import numpy as np

from splash.ctf.config import CTFConfig, config_from_dict, config_to_dict

TRACE_VERSION = 1

# field -> dtype of the stored array; float32 keeps positions to ~1e-5 m on a 160 m field
FIELDS = {
    "time": np.float64,
    "pos": np.float32,
    "heading": np.float32,
    "speed": np.float32,
    "tagged": np.bool_,
    "has_flag": np.bool_,
    "captures": np.int32,
    "grabs": np.int32,
    "tags": np.int32,
    "flag_pos": np.float32,
    "done": np.bool_,
}

# trailing shape of each field given (n_agents,), used to check loaded files
_TRAILING = {
    "time": lambda a: (), "pos": lambda a: (a, 2), "heading": lambda a: (a,),
    "speed": lambda a: (a,), "tagged": lambda a: (a,), "has_flag": lambda a: (a,),
    "captures": lambda a: (2,), "grabs": lambda a: (2,), "tags": lambda a: (2,),
    "flag_pos": lambda a: (2, 2), "done": lambda a: (),
}


@dataclasses.dataclass(frozen=True)
class Trace:
    """Recorded state of ``n_games`` games at ``n_steps`` instants (reset first).

    Arrays are ``(n_steps, n_games, ...)`` in the engine's conventions: agents blue then red,
    per-team counters blue = 0, red = 1. ``games`` are the indices the games had in the engine.
    """

    config: CTFConfig
    games: np.ndarray
    arrays: Dict[str, np.ndarray]

    def __post_init__(self) -> None:
        missing = sorted(set(FIELDS) - set(self.arrays))
        if missing:
            raise ValueError(f"Trace: missing field(s) {missing}")
        time_shape = np.shape(self.arrays["time"])
        if len(time_shape) != 2:
            raise ValueError(f"Trace field 'time': shape {time_shape}, expected (n_steps, n_games)")
        steps, n = time_shape
        games = np.asarray(self.games)
        if games.shape != (n,) or games.dtype.kind not in "iu":
            raise ValueError(f"Trace field 'games': {games.dtype} shape {games.shape}, "
                             f"expected {n} integer engine game indices")
        for name, dtype in FIELDS.items():
            arr = np.asarray(self.arrays[name])
            want = (steps, n) + _TRAILING[name](self.config.n_agents)
            if arr.shape != want:
                raise ValueError(f"Trace field {name!r}: shape {arr.shape}, expected {want}")
            if arr.dtype != dtype:
                raise ValueError(f"Trace field {name!r}: dtype {arr.dtype}, expected {np.dtype(dtype)}")

    def __getattr__(self, name: str) -> np.ndarray:
        # attribute access to the recorded fields: trace.pos, trace.tagged, ...
        if name in FIELDS:
            return self.arrays[name]
        raise AttributeError(name)

    @property
    def n_steps(self) -> int:
        return int(self.arrays["time"].shape[0])

    @property
    def n_games(self) -> int:
        return int(self.arrays["time"].shape[1])

    def length(self, game: int = 0) -> int:
        """Snapshots of ``game`` up to and including the one where it ended (the rest are frozen copies)."""
        done = np.flatnonzero(self.arrays["done"][:, game])
        return int(done[0]) + 1 if done.size else self.n_steps

    def select(self, games: Union[int, Sequence[int]]) -> "Trace":
        """A trace of some of the recorded games (positions in this trace, not engine indices)."""
        idx = np.atleast_1d(np.asarray(games, dtype=np.int64))
        return Trace(self.config, self.games[idx], {k: v[:, idx] for k, v in self.arrays.items()})

    def save(self, path: str) -> None:
        """Write a pickle-free ``.npz`` to exactly ``path`` (no ".npz" appended), creating its folder:
        every field, the engine game indices, version and config JSON. An existing file is replaced
        only once the new one is complete."""
        meta = {"trace_version": TRACE_VERSION, "config": config_to_dict(self.config)}
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        partial = path + ".part"   # a failed write never leaves a cut file where a good one was
        with open(partial, "wb") as out:
            np.savez_compressed(out, meta=np.array(json.dumps(meta)), games=self.games, **self.arrays)
        os.replace(partial, path)

    @classmethod
    def load(cls, path: str) -> "Trace":
        """Read a file written by `save`; errors name the file and the field at fault.

        A file that is not a readable ``.npz`` (cut short, corrupted, another format) is a
        ValueError naming it; a missing file stays FileNotFoundError.
        """
        if os.path.isfile(path) and not zipfile.is_zipfile(path):
            raise ValueError(f"{path}: not a trace file (not an .npz archive, or cut short)")
        try:
            with np.load(path, allow_pickle=False) as data:
                if "meta" not in data.files:
                    raise ValueError("not a trace file (no 'meta' entry)")
                cfg = _config_from_meta(data["meta"])
                missing = sorted((set(FIELDS) | {"games"}) - set(data.files))
                if missing:
                    raise ValueError(f"missing field(s) {missing}")
                arrays = {name: data[name] for name in FIELDS}
                games = data["games"]
            return cls(cfg, games, arrays)
        except (zipfile.BadZipFile, zlib.error, EOFError) as exc:
            raise ValueError(f"{path}: damaged trace file ({exc})") from None
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None


def _config_from_meta(stored: np.ndarray) -> CTFConfig:
    """The game configuration from a trace file's ``meta`` entry, after the version check."""
    try:
        meta = json.loads(str(stored))
    except json.JSONDecodeError as exc:
        raise ValueError(f"field 'meta' is not valid JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"field 'meta' holds {type(meta).__name__}, expected a JSON object")
    version = meta.get("trace_version")
    if version != TRACE_VERSION:
        raise ValueError(f"trace_version {version!r}, this reader knows {TRACE_VERSION}")
    return config_from_dict(meta.get("config"))


class TraceRecorder:
    """Collects snapshots of selected games of a running `CTFGame` (call `record` after reset and each step)."""

    def __init__(self, config: CTFConfig, games: Optional[Sequence[int]] = None) -> None:
        self.config = config
        self.games = None if games is None else np.asarray(games, dtype=np.int64)
        self._frames: Dict[str, List[np.ndarray]] = {name: [] for name in FIELDS}

    def record(self, game: object) -> None:
        """Copy the current state of the selected games out of ``game`` (any object with the fields)."""
        sel = slice(None) if self.games is None else self.games
        for name, dtype in FIELDS.items():
            self._frames[name].append(np.array(getattr(game, name)[sel], dtype=dtype))

    def trace(self) -> Trace:
        """The recording so far as a `Trace`."""
        if not self._frames["time"]:
            raise ValueError("TraceRecorder.trace: nothing recorded yet (call record() after reset)")
        arrays = {name: np.stack(frames) for name, frames in self._frames.items()}
        n = arrays["time"].shape[1]
        games = np.arange(n) if self.games is None else self.games
        return Trace(self.config, games, arrays)


def trace_events(trace: Trace, game: int = 0) -> List[Dict[str, object]]:
    """Grabs, captures and tags of one recorded game, in time order, read off the state changes.

    Each event: ``kind`` ("grab" | "capture" | "tag"), ``step``, ``time``, ``agent`` (the grabber,
    the scorer, or the agent that became tagged), ``team`` (the team credited) and ``x``, ``y``.
    Out-of-bounds bounces also raise the opponents' tag counter but tag nobody, so they don't appear
    (with ``tag_on_wall_collision`` the bounced agent is tagged and shows as a tag by the opponents).
    """
    n = trace.length(game)
    has_flag, tagged = trace.has_flag[:n, game], trace.tagged[:n, game]
    captures = trace.captures[:n, game]
    team_of = trace.config.team_of
    events = []
    for kind, step, agent in _transitions(has_flag, tagged, captures, team_of):
        team = int(team_of[agent]) if kind != "tag" else 1 - int(team_of[agent])
        x, y = trace.pos[step, game, agent]
        events.append({"kind": kind, "step": int(step), "time": float(trace.time[step, game]),
                       "agent": int(agent), "team": team, "x": float(x), "y": float(y)})
    events.sort(key=lambda e: (e["step"], e["agent"]))
    return events


def _transitions(has_flag: np.ndarray, tagged: np.ndarray, captures: np.ndarray,
                 team_of: np.ndarray) -> List[tuple]:
    """(kind, step, agent) for every flag pickup, capture and new tag (steps where the change is seen)."""
    gained = ~has_flag[:-1] & has_flag[1:]
    lost = has_flag[:-1] & ~has_flag[1:]
    scored = np.diff(captures, axis=0)[:, team_of] > 0          # (steps-1, agents): my team scored
    new_tag = ~tagged[:-1] & tagged[1:]
    out = []
    for kind, mask in (("grab", gained), ("capture", lost & scored), ("tag", new_tag)):
        steps, agents = np.nonzero(mask)
        out.extend((kind, s + 1, a) for s, a in zip(steps, agents))
    return out
