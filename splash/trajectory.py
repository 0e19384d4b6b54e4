"""The project's one trajectory type: one game seen from one team, and its pickle-free file format.

Demonstrations, rollouts and field logs all become `Trajectory` objects, so BC, the pair builder,
the reward and the field tools read one thing. Rows are the team's observations over time; row t
holds the observation *before* step t and the option / low-level action chosen from it, and the last
row is the final state (option and action -1: nothing was chosen from it).

File format (``save_trajectories`` / ``load_trajectories``), version 1: one ``.npz`` (zip, no
pickles) holding any number of trajectories. Ragged per-trajectory arrays are concatenated along
time, with ``offsets`` (n + 1,) giving each trajectory's rows: ``raw_obs`` float32 (sum T, A, D),
``option`` int8, ``action`` int8, ``time`` float64 (sum T,). ``header`` is a JSON string:
``{"format": "splash-trajectories", "version": 1, "trajectories": [meta, ...]}``. The normalized
observation is not stored: it is ``normalize(config, raw_obs)``, recomputed on load (it halves the
file and can never disagree with the raw one).
"""
import dataclasses
import io
import json
import os
import zipfile
import zlib
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from splash.ctf.config import CTFConfig, config_from_dict, config_to_dict
from splash.ctf.observation import normalize

FORMAT = "splash-trajectories"
VERSION = 1
SOURCES = ("demo", "rollout", "field")
# meta keys every trajectory carries (values may be None where a source cannot know them, e.g. the
# seed of a field game)
META_KEYS = ("config", "seed", "team", "agents", "initial_state", "captures", "psi", "eta", "source")
_ARRAYS = {"raw_obs": np.float32, "option": np.int8, "action": np.int8, "time": np.float64}


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """One game from one team's side: T rows of A agents' D-entry observations.

    ``obs`` (T, A, D) float32 normalized, ``raw_obs`` (T, A, D) float32 un-normalized, ``option``
    (T, A) int (index into ``splash.options.OPTIONS``, −1 unknown), ``action`` (T, A) int ACTION_MAP
    index (−1 unknown), ``time`` (T,) s since the start, ``meta`` a JSON-able dict with at least
    ``META_KEYS`` (see the module docstring of `splash.trajectory` and interfaces.md).
    """

    obs: np.ndarray
    raw_obs: np.ndarray
    option: np.ndarray
    action: np.ndarray
    time: np.ndarray
    meta: Dict[str, Any]

    def __post_init__(self) -> None:
        raw = np.asarray(self.raw_obs)
        if raw.ndim != 3:
            raise ValueError(f"Trajectory field 'raw_obs': shape {raw.shape}, expected (T, A, D)")
        T, A, _ = raw.shape
        if T < 1:
            raise ValueError("Trajectory field 'raw_obs': no rows (a trajectory has at least its start)")
        for name, want in (("obs", raw.shape), ("option", (T, A)), ("action", (T, A)), ("time", (T,))):
            shape = np.shape(getattr(self, name))
            if shape != want:
                raise ValueError(f"Trajectory field {name!r}: shape {shape}, expected {want}")
        for name in ("option", "action"):
            if np.asarray(getattr(self, name)).dtype.kind not in "iu":
                raise ValueError(f"Trajectory field {name!r}: dtype {np.asarray(getattr(self, name)).dtype}, "
                                 "expected integers")
        if not isinstance(self.meta, dict):
            raise ValueError(f"Trajectory field 'meta': {type(self.meta).__name__}, expected a dict")
        missing = [key for key in META_KEYS if key not in self.meta]
        if missing:
            raise ValueError(f"Trajectory field 'meta': missing key(s) {missing}")
        if self.meta["source"] not in SOURCES:
            raise ValueError(f"Trajectory field 'meta.source': {self.meta['source']!r} is not one of {SOURCES}")

    @classmethod
    def build(cls, cfg: CTFConfig, raw_obs: np.ndarray, option: np.ndarray, action: np.ndarray,
              time: np.ndarray, **meta: Any) -> "Trajectory":
        """A trajectory whose ``obs`` is normalized from ``raw_obs`` and whose ``meta.config`` is ``cfg``.

        ``meta`` must give the other ``META_KEYS`` (``seed``, ``team``, ...); extra keys are kept.
        """
        raw = np.asarray(raw_obs, dtype=np.float32)
        meta = dict(meta, config=config_to_dict(cfg))
        return cls(normalize(cfg, raw).astype(np.float32), raw, np.asarray(option), np.asarray(action),
                   np.asarray(time, dtype=np.float64), meta)

    def __len__(self) -> int:
        return int(self.raw_obs.shape[0])

    @property
    def n_agents(self) -> int:
        return int(self.raw_obs.shape[1])

    @property
    def psi(self) -> int:
        """Success ψ: +1 win, −1 loss, 0 draw (splash.md §5)."""
        return int(self.meta["psi"])

    @property
    def eta(self) -> int:
        """Score η: team captures − opponent captures (splash.md §5)."""
        return int(self.meta["eta"])

    def config(self) -> CTFConfig:
        """The game configuration the trajectory was played under."""
        return config_from_dict(self.meta["config"])

    def agent(self, i: int) -> np.ndarray:
        """(T, D) normalized observations of the team's i-th agent."""
        return self.obs[:, i]

    def downsample(self, every: int) -> "Trajectory":
        """Every ``every``-th row from the first (splash.md §5: 40 steps per sample, 7500 -> 188)."""
        if not isinstance(every, (int, np.integer)) or every < 1:
            raise ValueError(f"downsample: every must be an integer >= 1, got {every!r}")
        rows = slice(None, None, int(every))
        meta = dict(self.meta, downsample=int(self.meta.get("downsample", 1)) * int(every))
        return Trajectory(self.obs[rows], self.raw_obs[rows], self.option[rows], self.action[rows],
                          self.time[rows], meta)

    def normalized_for(self, cfg: CTFConfig) -> "Trajectory":
        """The same game with ``obs`` normalized by ``cfg``'s bounds instead of its own: a model trained
        under one configuration (a reward on 10-capture rollouts) must see a game played under another
        (2-capture demonstrations) on its own scale, or the score entries mean different numbers."""
        return dataclasses.replace(self, obs=normalize(cfg, self.raw_obs).astype(np.float32))



def save_trajectories(path: str, trajs: Sequence[Trajectory]) -> None:
    """Write ``trajs`` (one or many) to exactly ``path`` as one version-1 ``.npz`` (module docstring).

    The folder is created; an existing file is replaced only once the new one is complete.
    """
    write_trajectory_bytes(path, trajectory_bytes(trajs, path))


def trajectory_bytes(trajs: Sequence[Trajectory], where: str = "trajectories") -> bytes:
    """The content of the file `save_trajectories` writes (for a worker that has no shared file
    system with the process that writes it); ``where`` names it in errors."""
    trajs = list(trajs)
    if not trajs:
        raise ValueError(f"{where}: no trajectories to save")
    shapes = {t.raw_obs.shape[1:] for t in trajs}
    if len(shapes) != 1:
        raise ValueError(f"{where}: trajectories of different agent/observation shapes {sorted(shapes)} "
                         "cannot share one file")
    offsets = np.cumsum([0] + [len(t) for t in trajs]).astype(np.int64)
    arrays = {name: np.concatenate([np.asarray(getattr(t, name), dtype=dtype) for t in trajs])
              for name, dtype in _ARRAYS.items()}
    try:
        header = json.dumps({"format": FORMAT, "version": VERSION, "trajectories": [t.meta for t in trajs]})
    except TypeError as exc:
        raise ValueError(f"{where}: trajectory meta is not JSON-able ({exc})") from None
    buf = io.BytesIO()
    np.savez_compressed(buf, header=np.array(header), offsets=offsets, **arrays)
    return buf.getvalue()


def write_trajectory_bytes(path: str, data: bytes) -> None:
    """``data`` (from `trajectory_bytes`) to exactly ``path``; the folder is created, an existing
    file replaced only once the new one is complete."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    partial = path + ".part"
    with open(partial, "wb") as out:
        out.write(data)
    os.replace(partial, path)


def load_trajectories(path: str) -> List[Trajectory]:
    """Read a file written by `save_trajectories`.

    A damaged file, another format or version, or a missing / misshapen field is a ValueError that
    names the file and the field; a missing file stays FileNotFoundError.
    """
    if os.path.isfile(path) and not zipfile.is_zipfile(path):
        raise ValueError(f"{path}: not a trajectory file (not an .npz archive, or cut short)")
    try:
        with np.load(path, allow_pickle=False) as data:
            metas = _read_header(data)
            missing = sorted((set(_ARRAYS) | {"offsets"}) - set(data.files))
            if missing:
                raise ValueError(f"missing field(s) {missing}")
            arrays = {name: data[name] for name in _ARRAYS}
            offsets = data["offsets"]
        return _split(arrays, offsets, metas)
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError) as exc:
        if isinstance(exc, FileNotFoundError):
            raise
        raise ValueError(f"{path}: damaged trajectory file ({exc})") from None
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def _read_header(data: Any) -> List[Dict[str, Any]]:
    if "header" not in data.files:
        raise ValueError("not a trajectory file (no 'header' field)")
    try:
        header = json.loads(str(data["header"]))
    except json.JSONDecodeError as exc:
        raise ValueError(f"field 'header' is not valid JSON ({exc})") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise ValueError(f"field 'header': not a {FORMAT} file")
    if header.get("version") != VERSION:
        raise ValueError(f"field 'header.version': {header.get('version')!r}, this reader knows {VERSION}")
    metas = header.get("trajectories")
    if not isinstance(metas, list) or not all(isinstance(m, dict) for m in metas):
        raise ValueError("field 'header.trajectories': expected a list of JSON objects")
    return metas


def _split(arrays: Dict[str, np.ndarray], offsets: np.ndarray, metas: List[Dict[str, Any]]) -> List[Trajectory]:
    raw = arrays["raw_obs"]
    n_rows = raw.shape[0] if raw.ndim == 3 else -1
    if raw.ndim != 3:
        raise ValueError(f"field 'raw_obs': shape {raw.shape}, expected (rows, agents, obs_dim)")
    if (offsets.shape != (len(metas) + 1,) or offsets.dtype.kind not in "iu" or offsets[0] != 0
            or offsets[-1] != n_rows or (np.diff(offsets) < 1).any()):
        raise ValueError(f"field 'offsets': {offsets.shape} entries do not split {n_rows} rows into "
                         f"{len(metas)} trajectories")
    for name in ("option", "action"):
        if arrays[name].shape != raw.shape[:2]:
            raise ValueError(f"field {name!r}: shape {arrays[name].shape}, expected {raw.shape[:2]}")
    if arrays["time"].shape != (n_rows,):
        raise ValueError(f"field 'time': shape {arrays['time'].shape}, expected ({n_rows},)")
    out = []
    for k, meta in enumerate(metas):
        rows = slice(int(offsets[k]), int(offsets[k + 1]))
        missing = [key for key in META_KEYS if key not in meta]
        if missing:
            raise ValueError(f"trajectory {k}: field 'meta' lacks key(s) {missing}")
        cfg = config_from_dict(meta["config"])
        if cfg.obs_dim != raw.shape[2]:
            raise ValueError(f"trajectory {k}: field 'raw_obs' has {raw.shape[2]} entries per agent, "
                             f"its config needs {cfg.obs_dim}")
        try:
            out.append(Trajectory(normalize(cfg, raw[rows]).astype(np.float32), raw[rows],
                                  arrays["option"][rows].astype(np.int64), arrays["action"][rows].astype(np.int64),
                                  arrays["time"][rows], meta))
        except ValueError as exc:
            raise ValueError(f"trajectory {k}: {exc}") from None
    return out


def outcome_of(captures: Sequence[int], team: int) -> Dict[str, int]:
    """ψ and η of ``team`` (0 blue, 1 red) from per-team captures (blue, red)."""
    own, other = int(captures[team]), int(captures[1 - team])
    return {"psi": int(np.sign(own - other)), "eta": own - other}


def state_snapshot(game: Any, index: int) -> Dict[str, Optional[list]]:
    """JSON-able initial state of game ``index`` of a CTFGame: positions, headings, speeds."""
    return {"pos": np.asarray(game.pos[index]).tolist(), "heading": np.asarray(game.heading[index]).tolist(),
            "speed": np.asarray(game.speed[index]).tolist()}


class TrajectoryRecorder:
    """Collects one team's rows while a `CTFGame` batch plays, and cuts them into trajectories.

    Call ``record(raw_obs, option, action)`` before every step with the full (G, A_all, D) raw
    observation and the team's (G, A) choices, then ``finish(game, **meta)`` once every game is done:
    game g's trajectory is its rows 0..steps[g] (the last one its final state, option/action −1).
    """

    def __init__(self, cfg: CTFConfig, team: int, initial: List[Dict[str, Any]]):
        self.cfg, self.team, self.initial = cfg, team, initial
        n = cfg.team_size
        self.slots = slice(team * n, (team + 1) * n)
        self._raw: List[np.ndarray] = []
        self._option: List[np.ndarray] = []
        self._action: List[np.ndarray] = []

    def record(self, raw_obs: np.ndarray, option: np.ndarray, action: np.ndarray) -> None:
        self._raw.append(np.asarray(raw_obs[:, self.slots], dtype=np.float32))
        self._option.append(np.asarray(option, dtype=np.int8))
        self._action.append(np.asarray(action, dtype=np.int8))

    def finish(self, game: Any, **meta: Any) -> List[Trajectory]:
        """Trajectories of every game (final rows from ``game``'s current state); ``meta`` is shared
        (``seed``, ``source``, extras); per game it adds ``game``, ``captures``, ``psi``, ``eta``."""
        final = np.asarray(game.observe(normalized=False)[:, self.slots], dtype=np.float32)
        blank = np.full(final.shape[:2], -1, dtype=np.int8)
        raw = np.stack(self._raw + [final], axis=1)            # (G, T+1, A, D)
        option = np.stack(self._option + [blank], axis=1)
        action = np.stack(self._action + [blank], axis=1)
        step_dt = self.cfg.step_dt
        out = []
        for g in range(raw.shape[0]):
            length = int(game.steps[g])
            opt, act = option[g, :length + 1].astype(np.int64), action[g, :length + 1].astype(np.int64)
            opt[length], act[length] = -1, -1
            captures = [int(c) for c in game.captures[g]]
            out.append(Trajectory.build(
                self.cfg, raw[g, :length + 1], opt, act, np.arange(length + 1) * step_dt,
                team=self.team, agents=list(range(self.slots.start, self.slots.stop)),
                initial_state=self.initial[g], captures={"blue": captures[0], "red": captures[1]},
                game=g, **outcome_of(captures, self.team), **meta))
        return out

