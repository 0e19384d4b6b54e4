"""The observation layout a network was trained on, stored in its runtime file and checked on load.

A network's inputs are only meaningful for the observation they were trained on: the entry order
(names, which follow the team size), the profile, and the normalization bounds (which follow the
field size, tag cooldown and score cap). The layout records all of them as plain JSON values.
"""
from typing import Dict, List, Optional

import numpy as np

from splash.ctf.config import CTFConfig
from splash.ctf.observation import obs_bounds, obs_names

LAYOUT_FIELDS = ("names", "team_size", "profile", "low", "high")


def obs_layout(cfg: CTFConfig) -> Dict[str, object]:
    """JSON-able description of ``cfg``'s observation: names, team size, profile, bounds (low, high)."""
    low, high = obs_bounds(cfg)
    return {"names": obs_names(cfg.team_size), "team_size": cfg.team_size, "profile": cfg.profile,
            "low": [float(v) for v in low], "high": [float(v) for v in high]}


def layout_mismatch(stored: Dict[str, object], wanted: Dict[str, object],
                    fields: tuple = LAYOUT_FIELDS) -> Optional[str]:
    """None when the two layouts agree on ``fields``, else a sentence saying which field differs how."""
    for field in fields:
        a, b = stored.get(field), wanted.get(field)
        if field in ("low", "high"):
            if a is None or b is None or len(a) != len(b) or not np.array_equal(np.asarray(a, float),
                                                                                 np.asarray(b, float)):
                return f"obs_layout.{field} differs: {_where(a, b, stored.get('names'))}"
        elif field == "names":
            if a != b:
                return f"obs_layout.names differs: {_where(a, b, None)}"
        elif a != b:
            return f"obs_layout.{field} is {a!r} in the file, {b!r} expected"
    return None


def _where(a: Optional[List], b: Optional[List], names: Optional[List[str]]) -> str:
    if a is None or b is None:
        return f"{'missing in the file' if a is None else 'missing in the expected layout'}"
    if len(a) != len(b):
        return f"{len(a)} entries in the file, {len(b)} expected"
    k = next(i for i, (x, y) in enumerate(zip(a, b)) if x != y)
    label = names[k] if names and k < len(names) else f"entry {k}"
    return f"{label} (entry {k}) is {a[k]!r} in the file, {b[k]!r} expected"
