"""Replay of pyquaticus 2024 step-by-step reference traces through CTFGame, to the first divergence.

A reference trace (tests/data/pyquaticus_traces/, README there) is one headless 2v2 game recorded
from the original: per step and agent the state after the step, the ACTION_MAP index taken, and the
running scores. Because the actions are recorded, a trace checks the engine independently of the
heuristics (``replay``), and, where the players were heuristics, the heuristics independently of the
engine's long-run drift (``replay(..., policies=...)`` compares the actions they choose).
Numpy and the standard library only, so the check runs wherever the engine runs.
"""
import csv
import gzip
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from splash.ctf.config import CTFConfig
from splash.ctf.game import CTFGame
from splash.ctf.observation import wrap180

# the original's settings for every trace (README): 2v2, 600 s, max score 100, default start
REFERENCE_CONFIG = CTFConfig(team_size=2, max_time=600.0, max_score=100, varied_start=False)
# tolerances of a match: the traces are written with 6 decimals
TOLERANCE = {"x": 1e-4, "y": 1e-4, "heading": 1e-3, "speed": 1e-5}
SCORES = ("blue_captures", "red_captures", "blue_tags", "red_tags", "blue_grabs", "red_grabs")
_FLOATS = ("time", "x", "y", "heading", "speed")
_FLAGS = ("tagged", "has_flag")


@dataclass
class ReferenceTrace:
    """One recorded game: ``state[name]`` (T, A) per step (row 0 = after reset), ``action`` (T, A)
    int (row 0 = -1), ``scores`` (T, 6) in the order of ``SCORES``."""

    path: str
    state: Dict[str, np.ndarray]
    action: np.ndarray
    scores: np.ndarray

    @property
    def steps(self) -> int:
        """Steps played (rows after the reset row)."""
        return len(self.action) - 1


@dataclass
class Divergence:
    """The first step at which the engine leaves the trace, and what differs there."""

    step: int
    fields: List[str]              # e.g. ["speed[3]", "x[3]", "blue_tags"]
    ours: Dict[str, float]
    reference: Dict[str, float]

    def __str__(self) -> str:
        parts = [f"{f}: ours {self.ours[f]:.6f} vs {self.reference[f]:.6f}" for f in self.fields]
        return f"step {self.step}: " + "; ".join(parts)


def load_trace(path: str) -> ReferenceTrace:
    """Read one ``.csv.gz`` trace; a missing column or a gap in the steps is a ValueError naming them."""
    with gzip.open(path, "rt", newline="") as fh:
        reader = csv.DictReader(fh)
        need = ("step", "agent", "action") + _FLOATS + _FLAGS + SCORES
        missing = [c for c in need if c not in (reader.fieldnames or ())]
        if missing:
            raise ValueError(f"{path}: missing column(s) {', '.join(missing)}")
        rows = list(reader)
    step = np.array([int(r["step"]) for r in rows])
    agent = np.array([int(r["agent"]) for r in rows])
    n_steps, n_agents = step.max() + 1, agent.max() + 1
    if len(rows) != n_steps * n_agents or len(set(zip(step, agent))) != len(rows):
        raise ValueError(f"{path}: expected one row per step 0..{n_steps - 1} and agent 0..{n_agents - 1}")
    order = np.lexsort((agent, step))

    def column(name: str, kind: type, blank: float = -1) -> np.ndarray:
        values = [kind(float(rows[i][name])) if rows[i][name] != "" else blank for i in order]
        return np.array(values).reshape(n_steps, n_agents)

    state = {name: column(name, float) for name in _FLOATS}
    state.update({name: column(name, int).astype(bool) for name in _FLAGS})
    scores = np.stack([column(name, int)[:, 0] for name in SCORES], axis=-1)
    return ReferenceTrace(str(path), state, column("action", int), scores)


def trace_paths(folder: str) -> List[Path]:
    """The ``.csv.gz`` traces in a folder, sorted by name."""
    return sorted(Path(folder).glob("*.csv.gz"))


def compare(game: CTFGame, trace: ReferenceTrace, step: int, g: int = 0) -> Optional[Divergence]:
    """Game ``g`` of ``game`` against row ``step`` of the trace; None when every field is within tolerance."""
    ref = trace.state
    ours = {"x": game.pos[g, :, 0], "y": game.pos[g, :, 1], "heading": game.heading[g],
            "speed": game.speed[g], "tagged": game.tagged[g], "has_flag": game.has_flag[g]}
    fields, mine, theirs = [], {}, {}
    for name, value in ours.items():
        want = ref[name][step]
        if name in TOLERANCE:
            gap = np.abs(wrap180(value - want)) if name == "heading" else np.abs(value - want)
            bad = gap > TOLERANCE[name]
        else:
            bad = value != want
        for a in np.nonzero(bad)[0]:
            key = f"{name}[{a}]"
            fields.append(key)
            mine[key], theirs[key] = float(value[a]), float(want[a])
    scores = np.concatenate([game.captures[g], game.tags[g], game.grabs[g]])  # SCORES order
    for k, name in enumerate(SCORES):
        got = int(scores[k])
        if got != trace.scores[step, k]:
            fields.append(name)
            mine[name], theirs[name] = float(got), float(trace.scores[step, k])
    return Divergence(step, fields, mine, theirs) if fields else None


def replay(trace: ReferenceTrace, policies: Optional[Sequence] = None,
           cfg: CTFConfig = REFERENCE_CONFIG) -> Optional[Divergence]:
    """Step the recorded actions through a fresh CTFGame; the first divergence, or None at the end.

    With ``policies`` (one per agent, each ``act(raw_obs (1, D)) -> (1,)``) every policy is also asked
    for its action from the engine's observation before each step, and a choice other than the
    recorded one is a divergence too (field ``action[i]``).
    """
    if policies is None:
        return replay_all([trace], cfg)[0]
    game = CTFGame(cfg, n_games=1, seed=0)
    for step in range(1, trace.steps + 1):
        actions = trace.action[step]
        raw = game.observe(normalized=False)
        chosen = np.array([int(p.act(raw[:, i])[0]) for i, p in enumerate(policies)])
        wrong = np.nonzero(chosen != actions)[0]
        if wrong.size:
            keys = [f"action[{a}]" for a in wrong]
            return Divergence(step, keys, {k: float(chosen[a]) for k, a in zip(keys, wrong)},
                              {k: float(actions[a]) for k, a in zip(keys, wrong)})
        game.step(actions[None].astype(np.int64))
        found = compare(game, trace, step)
        if found is not None:
            return found
    return None


def replay_all(traces: Sequence[ReferenceTrace], cfg: CTFConfig = REFERENCE_CONFIG) -> List[Optional[Divergence]]:
    """``replay`` of several traces at once, one game each in one batch: per trace its first
    divergence or None."""
    game = CTFGame(cfg, n_games=len(traces), seed=0)
    found: List[Optional[Divergence]] = [None] * len(traces)
    longest = max(t.steps for t in traces)
    for step in range(1, longest + 1):
        actions = np.stack([t.action[min(step, t.steps)] for t in traces]).astype(np.int64)
        game.step(actions)
        for g, t in enumerate(traces):
            if found[g] is None and step <= t.steps:
                found[g] = compare(game, t, step, g)
        if all(f is not None for f in found):
            break
    return found
