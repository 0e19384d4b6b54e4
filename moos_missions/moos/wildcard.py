"""MOOS wildcard patterns (MOOSWildCmp): ``*`` any run of characters, ``?`` exactly one.

Matching is case-sensitive and anchored at both ends, unlike :mod:`fnmatch`, which also knows
``[...]`` classes and folds case on some platforms; the DB's wildcard registrations (§3.3) depend on
these exact rules (``NAV_?`` does not match ``NAV_``, ``NAV_*`` does not match ``nav_y``).
"""
import functools
import re
from typing import Pattern


@functools.lru_cache(maxsize=1024)
def _compile(pattern: str) -> Pattern:
    parts = []
    for char in pattern:
        if char == "*":
            parts.append(".*")
        elif char == "?":
            parts.append(".")
        else:
            parts.append(re.escape(char))
    return re.compile("".join(parts), re.DOTALL)


def wildcard_match(pattern: str, text: str) -> bool:
    """True if ``text`` matches the MOOS wildcard ``pattern`` as a whole."""
    return _compile(pattern).fullmatch(text) is not None
