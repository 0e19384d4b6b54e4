"""MOOS in pure Python: the one place for MOOS wire and file-format code.

Codec, a pymoos-compatible client, a MOOSDB, .moos mission files and .alog files live here; the rest
of the project uses them from here.
"""
import os
from types import ModuleType


def load_pymoos() -> ModuleType:
    """The real ``pymoos`` when importable, else our drop-in (``moos_missions.moos.pymoos``).

    ``SPLASH_PYMOOS=real`` insists on the real one (ImportError if missing); ``SPLASH_PYMOOS=python``
    forces ours, e.g. where pymoos' process-aborting callbacks are unwelcome.
    """
    choice = os.environ.get("SPLASH_PYMOOS", "").strip().lower()
    if choice not in ("", "real", "python"):
        raise ValueError(f"SPLASH_PYMOOS must be 'real' or 'python', not {choice!r}")
    if choice != "python":
        try:
            import pymoos
            return pymoos
        except ImportError as exc:
            if choice == "real":
                raise ImportError(f"SPLASH_PYMOOS=real but pymoos cannot be imported: {exc}") from exc
    from . import pymoos as ours
    return ours
