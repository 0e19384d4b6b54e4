"""MOOS time: the warped local clock, the process-wide skew learned from the DB, and skew checks.

As in core-moos (moos_protocol.md §1.7, §5.1), time warp and skew are process-wide: every client in
a process shares them, and ``moos_time()`` is what a message timestamp means everywhere in MOOS.
Warped time is not offset from start-up, so at warp 10 it is about ten times unix time.
"""
import time as _time
from typing import Optional

MAX_TIME_WARP = 400.0
SKEW_TOLERANCE = 5.0  # seconds; IsSkewed() in MOOS
SKEW_FILTER_GAIN = 0.1  # new skew = 0.9 old + 0.1 measured

_warp = 1.0
_skew = 0.0


def local_time(apply_warp: bool = True) -> float:
    """The local clock in seconds since the epoch, times the time warp (no skew)."""
    now = _time.time()
    return now * _warp if apply_warp else now


def moos_time(apply_warp: bool = True) -> float:
    """Community time: the warped local clock plus the skew learned from the DB."""
    return local_time(apply_warp) + _skew


def set_time_warp(warp: float) -> bool:
    """Set the process-wide warp; False (and unchanged) outside (0, 400] as SetMOOSTimeWarp."""
    global _warp
    try:
        warp = float(warp)
    except (TypeError, ValueError):
        return False
    if not 0.0 < warp <= MAX_TIME_WARP:
        return False
    _warp = warp
    return True


def get_time_warp() -> float:
    return _warp


def stale_limit(moos_seconds: float, floor_real: float, warp: Optional[float] = None) -> float:
    """A staleness limit in MOOS s that is never below ``floor_real`` real seconds at the time warp.

    At warp W a limit of L MOOS s lasts L/W real s: at warp 5 a 2 s nostarve is 0.4 s of wall clock,
    which one scheduler stall of a loaded machine exceeds although nothing is stale in game time.
    At warp 1 a floor below the limit changes nothing, so a real boat keeps the configured limit.
    """
    return max(float(moos_seconds), float(floor_real) * (_warp if warp is None else float(warp)))


def warped_seconds(seconds: float) -> float:
    """Real seconds a MOOS pause of ``seconds`` lasts: MOOS intervals run in warped time."""
    return seconds / _warp


def get_skew() -> float:
    return _skew


def set_skew(skew: float) -> None:
    global _skew
    _skew = float(skew)


def update_skew(tx: float, db_time: float, rx: float) -> float:
    """Fold one clock exchange into the skew (UpdateMOOSSkew) and return the new skew.

    ``tx``/``rx`` are our warped local send and receive times and ``db_time`` the DB's clock in
    between; the measurement assumes both legs took equally long. The first sample (skew still 0)
    is taken as is; later ones pass through a 0.9/0.1 filter so one slow round trip cannot jerk
    the community clock.
    """
    measured = 0.5 * ((db_time - rx) + (db_time - tx))
    if _skew == 0.0:
        set_skew(measured)
    else:
        set_skew((1.0 - SKEW_FILTER_GAIN) * _skew + SKEW_FILTER_GAIN * measured)
    return _skew


def is_skewed(msg_time: float, now: float, tolerance: float = SKEW_TOLERANCE) -> bool:
    """True when a message stamp is more than ``tolerance`` seconds off ``now`` (MOOS drops such mail)."""
    return abs(now - msg_time) > tolerance
