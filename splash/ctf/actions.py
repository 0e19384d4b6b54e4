"""The 17-entry discrete action map and conversion of actions into (speed, heading error) commands.

A discrete action's heading is a *relative* heading error applied afresh every step (ctf.md §3.1):
a constant +90 keeps turning right.
"""
from typing import List, Tuple

import numpy as np

from splash.ctf.config import CTFConfig, readonly

NOOP = 16
N_ACTIONS = 17

# relative heading (deg) of indices 0..7 (full speed) and 8..15 (half speed); 16 is the no-op
_HEADINGS = np.array([180.0, 135.0, 90.0, 45.0, 0.0, -45.0, -90.0, -135.0])


def action_map(cfg: CTFConfig) -> np.ndarray:
    """(17, 2) table of (speed m/s, relative heading deg) with the profile's speeds resolved."""
    full, half = cfg.action_speeds
    table = np.zeros((N_ACTIONS, 2))
    table[:8, 0], table[8:16, 0] = full, half
    table[:8, 1] = table[8:16, 1] = _HEADINGS
    return readonly(table)


# The 2024-IRL table (1.5 / 0.75 m/s), the one the SPLASH demonstrations were recorded with.
ACTION_MAP = action_map(CTFConfig())


def actions_to_commands(table: np.ndarray, actions: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Int action indices (any shape) -> (desired speed, relative heading) arrays of that shape.

    Negative indices count from the end as in Python (-1, the base policies' "no-op", is entry 16).
    """
    idx = np.asarray(actions)
    if idx.dtype.kind not in "iu":
        raise TypeError(f"discrete actions must be integers, got dtype {idx.dtype}")
    if idx.size and (idx.min() < -N_ACTIONS or idx.max() >= N_ACTIONS):
        where = tuple(int(i) for i in np.argwhere((idx < -N_ACTIONS) | (idx >= N_ACTIONS))[0])
        raise ValueError(f"action index {int(idx[where])} at position {list(where)} is outside the "
                         f"{N_ACTIONS}-entry ACTION_MAP (0..{N_ACTIONS - 1}, or -{N_ACTIONS}..-1 from the end)")
    cmd = table[idx]
    return cmd[..., 0], cmd[..., 1]


def joint_actions(table: np.ndarray, outputs: List[np.ndarray]) -> np.ndarray:
    """Per-agent policy outputs -> one engine action array (G, A) int, or (G, A, 2) float if any agent
    gave continuous (speed, relative heading) commands; discrete ones are then converted by ``table``.
    """
    if all(np.asarray(out).ndim == 1 for out in outputs):
        return np.stack(outputs, axis=1)
    columns = []
    for agent, out in enumerate(outputs):
        out = np.asarray(out)
        if out.ndim == 1:
            try:
                out = np.stack(actions_to_commands(table, out), axis=-1)
            except (TypeError, ValueError) as exc:
                raise type(exc)(f"agent {agent}: {exc}") from None
        elif out.ndim != 2 or out.shape[1] != 2 or out.dtype.kind != "f":
            raise ValueError(f"agent {agent}: policy output {out.dtype} {out.shape} is neither (N,) int "
                             "action indices nor (N, 2) float (speed m/s, relative heading deg)")
        columns.append(out)
    return np.stack(columns, axis=1)
