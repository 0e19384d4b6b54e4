"""Find the pLogger log directories of field games and group them into games (field.md A.5.4).

A game is every log that carries the same MISSION_HASH (pMissionHash / pMarineViewer post it and the
shore broker bridges it to every vehicle). Each log is one community: ``shoreside`` or a role such as
``blue_one``; the boat name (``kirk``) appears only in the directory name
(``C001_LOG_KIRK_BLUE_ONE_13_12_2026_____12_46_22``) and is kept with the role (A.3.4). The
``._moos`` copy next to the alog says the community, the origin and, on the shoreside, the zones and
flags. Problems never stop the search: they become warnings naming the file (and line).
"""
import os
import re
from dataclasses import dataclass, field
from typing import Dict, Iterable, List, Optional, Tuple

from moos_missions.missions import gamevars
from moos_missions.moos.alog import ALogProblem
from moos_missions.moos.alog_columns import ALogColumns, read_columns
from moos_missions.moos.mission import MissionFile

_ALOG_SUFFIXES = (".alog", ".alog.gz")
# <stem>_<D>_<M>_<YYYY>_____<hh>_<mm>_<ss>: pLogger's FileTimeStamp directory name
_STAMP = re.compile(r"_\d{1,2}_\d{1,2}_\d{4}_____\d{1,2}_\d{1,2}_\d{1,2}$")
_ROLE = re.compile(r"(?:^|_)((?:RED|BLUE)_[A-Z0-9]+)$", re.IGNORECASE)
UNKNOWN_GAME = "(no MISSION_HASH)"


@dataclass
class FieldLog:
    """One community's log: where it is, who wrote it, and its rows (read lazily by ``load``)."""

    alog: str
    community: str
    boat: str
    logstart: float = float("nan")
    mission_hash: str = UNKNOWN_GAME
    moos: Optional[MissionFile] = None
    columns: Optional[ALogColumns] = None
    problems: List[ALogProblem] = field(default_factory=list)

    @property
    def is_shoreside(self) -> bool:
        return self.community.lower() == "shoreside"

    @property
    def name(self) -> str:
        return os.path.basename(self.alog)


@dataclass
class FieldGame:
    """The logs of one mission, shoreside first."""

    mission_hash: str
    logs: List[FieldLog]
    warnings: List[str] = field(default_factory=list)

    @property
    def shoreside(self) -> Optional[FieldLog]:
        return next((log for log in self.logs if log.is_shoreside), None)

    @property
    def vehicles(self) -> List[FieldLog]:
        return [log for log in self.logs if not log.is_shoreside]

    @property
    def roles(self) -> Dict[str, str]:
        """role -> boat (boat is '' when the log name does not say)."""
        return {log.community: log.boat for log in self.vehicles}

    @property
    def t0(self) -> float:
        """The game's clock origin: the shoreside LOGSTART, else the earliest LOGSTART."""
        shore = self.shoreside
        if shore is not None:
            return shore.logstart
        return min(log.logstart for log in self.logs)


def find_alogs(paths: Iterable[str]) -> Tuple[List[str], List[str]]:
    """Every .alog / .alog.gz under the given files or directories, and a warning per bad path."""
    found, warnings = [], []
    for path in paths:
        if os.path.isfile(path):
            if path.endswith(_ALOG_SUFFIXES):
                found.append(path)
            else:
                warnings.append(f"{path}: not an .alog or .alog.gz file, skipped")
        elif os.path.isdir(path):
            hits = [os.path.join(root, name) for root, _, names in os.walk(path) for name in names
                    if name.endswith(_ALOG_SUFFIXES)]
            if not hits:
                warnings.append(f"{path}: no .alog or .alog.gz file in this directory")
            found.extend(sorted(hits))
        else:
            warnings.append(f"{path}: no such file or directory")
    return sorted(dict.fromkeys(os.path.normpath(p) for p in found)), warnings


def _stem(alog: str) -> str:
    base = os.path.basename(alog)
    for suffix in _ALOG_SUFFIXES[::-1]:
        if base.endswith(suffix):
            base = base[:-len(suffix)]
            break
    return _STAMP.sub("", base)


def names_from_stem(stem: str) -> Tuple[str, str]:
    """(community, boat) from a log stem: ``C001_LOG_KIRK_BLUE_ONE`` -> ('blue_one', 'kirk')."""
    body = re.sub(r"^(?:C\d+_)?LOG_", "", stem, flags=re.IGNORECASE)
    if body.upper() == "SHORESIDE" or body.upper().startswith("SHORE"):
        return "shoreside", ""
    match = _ROLE.search(body)
    if match is None:
        return body.lower(), ""
    boat = body[:match.start()].strip("_")
    return match.group(1).lower(), boat.lower()


def _mission_copy(alog: str) -> Optional[str]:
    folder = os.path.dirname(alog)
    stem = os.path.basename(alog).split(".alog")[0]
    exact = os.path.join(folder, stem + "._moos")
    if os.path.isfile(exact):
        return exact
    copies = sorted(n for n in os.listdir(folder or ".") if n.endswith("._moos"))
    return os.path.join(folder, copies[0]) if copies else None


def read_mission_copy(path: str) -> MissionFile:
    """A ``._moos`` copy; pLogger's ``%%`` header lines are blanked (they are not .moos syntax)."""
    with open(path, "rb") as handle:
        text = handle.read().decode("utf-8", errors="replace")
    lines = ["" if line.startswith("%%") else line for line in text.split("\n")]
    return MissionFile(path, "\n".join(lines))


def mission_hash_of(columns: ALogColumns) -> Optional[str]:
    """The most common MISSION_HASH ``mhash=`` in a log (it is re-posted ~24 times a game)."""
    code = columns.var_code("MISSION_HASH")
    if code < 0:
        return None
    rows = (columns.var == code) & ~columns.is_double
    index = (rows[~columns.is_double]).nonzero()[0]
    counts: Dict[str, int] = {}
    for value in columns.strings[index]:
        try:
            mhash = gamevars.parse_mission_hash(value)[0]
        except ValueError:
            continue
        counts[mhash] = counts.get(mhash, 0) + 1
    return max(counts, key=counts.get) if counts else None  # type: ignore[arg-type]


def load_log(alog: str, progress=None) -> Tuple[FieldLog, List[str]]:  # noqa: ANN001
    """Read one alog (and its ._moos copy) into a FieldLog, with warnings naming file and line."""
    warnings: List[str] = []
    community, boat = names_from_stem(_stem(alog))
    log = FieldLog(alog=alog, community=community, boat=boat)
    moos_path = _mission_copy(alog)
    if moos_path is not None:
        try:
            log.moos = read_mission_copy(moos_path)
            named = log.moos.value("Community")
            if named:
                log.community = named.strip().lower()
        except OSError as exc:
            warnings.append(f"{moos_path}: cannot read the mission copy ({exc.strerror})")
    try:
        log.columns = read_columns(alog, log.problems)
    except OSError as exc:
        warnings.append(f"{alog}: cannot read ({exc.strerror or exc}); this log is left out")
        return log, warnings
    for problem in log.problems[:20]:
        warnings.append(f"{alog}:{problem.line}: {problem.reason} {problem.text!r}")
    if len(log.problems) > 20:
        warnings.append(f"{alog}: {len(log.problems) - 20} more damaged lines skipped")
    log.logstart = float(log.columns.header.logstart)
    if not log.logstart or log.logstart != log.logstart:
        warnings.append(f"{alog}: no usable LOGSTART in the header; its times cannot be aligned, left out")
        log.columns = None
        return log, warnings
    log.mission_hash = mission_hash_of(log.columns) or UNKNOWN_GAME
    if log.mission_hash == UNKNOWN_GAME:
        warnings.append(f"{alog}: no MISSION_HASH; grouped with the other logs that have none")
    if progress is not None:
        progress(alog)
    return log, warnings


def find_games(paths: Iterable[str], progress=None) -> Tuple[List[FieldGame], List[str]]:  # noqa: ANN001
    """Group every readable log under ``paths`` into games by MISSION_HASH (largest game first).

    The warnings name each bad path, file and line; a game without a shoreside or with a role
    logged twice is still returned, with a warning.
    """
    alogs, warnings = find_alogs(paths)
    by_hash: Dict[str, List[FieldLog]] = {}
    for alog in alogs:
        log, found = load_log(alog, progress)
        warnings.extend(found)
        if log.columns is not None:
            by_hash.setdefault(log.mission_hash, []).append(log)
    games = []
    for mhash, logs in by_hash.items():
        logs.sort(key=lambda lg: (not lg.is_shoreside, lg.community, lg.logstart))
        game = FieldGame(mhash, logs)
        seen: Dict[str, FieldLog] = {}
        for log in list(logs):
            if log.community in seen:
                game.warnings.append(f"{log.alog}: a second log of {log.community} in game {mhash} "
                                     f"(first: {seen[log.community].alog}); only the first is used")
                logs.remove(log)
            else:
                seen[log.community] = log
        if game.shoreside is None:
            game.warnings.append(f"game {mhash}: no shoreside log; events are inferred from the vehicles' "
                                 "TAGGED/HAS_FLAG/FLAG_SUMMARY and captures from flag transitions")
        games.append(game)
    games.sort(key=lambda g: -len(g.logs))
    return games, warnings
