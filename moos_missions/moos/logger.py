"""pLogger in Python: log a community's mail to the files MOOS-IvP's tools read.

What it writes follows moos_protocol.md §6.1-6.3 so that alogscan, aloggrep, alogview and our own
readers take the files as pLogger's: a ``<File>_<D>_<M>_<YYYY>_____<hh>_<mm>_<ss>/`` directory
holding ``<root>.alog`` (every message of a logged variable, TIME relative to the logger's start
MOOSTime with 5 decimals), ``<root>.blog`` (binary payloads), ``<root>._moos`` (the mission, with
the banner), ``<root>.ylog`` (MOOS_DEBUG and MOOS_SYSTEM, minus skewed mail) and, with
WildCardExclusionLog, ``<root>.xlog`` (what the omit patterns dropped). Variables come from
``Log = VAR @ period`` lines and/or wildcard logging with omit patterns.

A full disk (ENOSPC, EDQUOT, or the file-size limit's EFBIG) stops the logger cleanly: it says so
(error log, run warning, exit status 1), closes its files and cuts each plain-text log back to its
last whole line, so every reader takes the file as valid up to there. Binary payloads go to the
.blog unbuffered, before the .alog line that points at them, so no kept line points past its end.

Not done (a config warning says so): the synchronous ``.slog`` table (SyncLog).
"""
import errno
import gzip
import logging
import os
import shutil
import time
from typing import IO, Any, Dict, List, Optional, Tuple

from .alog import BinaryRef, format_header, format_line
from .app import MOOSApp, Setting, Var
from .wildcard import wildcard_match

DIRECTORY_PERIOD = 10.0  # MOOS seconds between LOGGER_DIRECTORY posts
SYSTEM_VARS = ("MOOS_DEBUG", "MOOS_SYSTEM")  # what the .ylog holds
SKEW_TOLERANCE = 5.0  # seconds; the .ylog drops mail stamped further from now (CMOOSMsg::IsSkewed)
ALWAYS_OMITTED = "MISSION_FILE"
SUMMARY_FILE = ".LastOpenedMOOSLogDirectory"
MAX_PRECISION = 17  # decimals past which a double has nothing more to say
DISK_FULL = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)

log = logging.getLogger(__name__)


def trim_to_last_line(path: str) -> int:
    """Cut ``path`` after its last newline (a line half-written when the disk filled); the new size."""
    with open(path, "rb+") as f:
        size = pos = f.seek(0, os.SEEK_END)
        end = 0
        while pos > 0:
            step = min(1 << 16, pos)
            f.seek(pos - step)
            cut = f.read(step).rfind(b"\n")
            if cut >= 0:
                end = pos - step + cut + 1
                break
            pos -= step
        if end < size:
            f.truncate(end)
    return end


def session_name(stem: str, when: float, utc: bool = False, stamp: bool = True) -> str:
    """pLogger's directory and file root: day and month not zero-padded, five underscores."""
    if not stamp:
        return stem
    t = time.gmtime(when) if utc else time.localtime(when)
    return "%s_%d_%d_%d_____%02d_%02d_%02d" % (stem, t.tm_mday, t.tm_mon, t.tm_year, t.tm_hour,
                                               t.tm_min, t.tm_sec)


def system_line(time: float, var: str, source: str, text: str) -> str:
    """One .ylog line: time to 7 significant digits in 10 columns, var and source in 20 (§6.3)."""
    return "%-10.7g %-20s %-20s %s \n" % (time, var, source, text)


def parse_log_line(spec: str) -> Tuple[str, float, List[str]]:
    """``VAR @ period [NOSYNC] [MONITOR]`` -> (var, period, flags); raises ValueError naming it."""
    var, _, rest = spec.partition("@")
    fields = rest.split()
    var = var.strip()
    if not var or " " in var:
        raise ValueError("Log = %s: expected VAR @ period" % spec)
    try:
        period = float(fields[0]) if fields else 0.0
    except ValueError:
        raise ValueError("Log = %s: period %r is not a number" % (spec, fields[0])) from None
    return var, period, [f.upper() for f in fields[1:]]


def _precision(text: str) -> int:
    """DoublePrecision as decimals; refused at start-up, not at the first double it would format."""
    try:
        value = int(text)
    except ValueError:
        raise ValueError("DoublePrecision = %s: not a whole number" % text) from None
    if not 0 <= value <= MAX_PRECISION:
        raise ValueError("DoublePrecision = %s: outside [0, %d]" % (text, MAX_PRECISION))
    return value


class Logger(MOOSApp):
    """The pLogger-like app; see the module docstring."""

    app_name = "pLogger"
    summary = "Log MOOS mail to pLogger-format .alog files (a pure-Python pLogger)."
    settings = (
        Setting("Path", "./logs", "directory the log directories go in (default ./; GlobalLogPath)"),
        Setting("File", "MOOSLog", "stem of the log directory and file names"),
        Setting("FileTimeStamp", "true", "append _D_M_YYYY_____hh_mm_ss to the stem"),
        Setting("UTCLogDirectories", "false", "time stamp in UTC instead of local time"),
        Setting("AsyncLog", "true", "write the .alog (every message)"),
        Setting("Log", "NAV_X @ 0", "a variable to log (repeatable); period 0 = every change"),
        Setting("WildCardLogging", "true", "log every variable the patterns match"),
        Setting("WildCardPattern", "*", "comma list of MOOS wildcards to log"),
        Setting("WildCardOmitPattern", "*_STATUS", "wildcard not to log (repeatable)"),
        Setting("WildCardExclusionLog", "false", "write what the omit patterns dropped to .xlog"),
        Setting("LogAuxSrc", "true", "write the source as src:aux when there is an aux"),
        Setting("MarkExternalCommunityMessages", "false", "append @community to foreign sources"),
        Setting("MarkDataType", "false", "prefix values with D: or S:"),
        Setting("DoublePrecision", "5", "decimals of double values"),
        Setting("CompressAlogs", "false", "write <root>.alog.gz (gzip) instead of <root>.alog"),
        Setting("SyncLog", "false", "not supported here: the .slog table is not written"),
    )
    subscribes = (
        Var("<Log variables>", "the variables named by Log lines"),
        Var("*", "everything the wildcard patterns match, with WildCardLogging"),
        Var("LOGGER_RESTART", "close this session and start a new log directory"),
        Var("PLOGGER_CMD", "COPY_FILE_REQUEST=<path> copies a file in; LOG_REQUEST=<var>@<period>"),
        Var("MOOS_DEBUG", "debug text for the .ylog"),
        Var("MOOS_SYSTEM", "system text for the .ylog"),
    )
    publishes = (Var("LOGGER_DIRECTORY", "the open log directory, at start and every 10 s"),)
    write_error = ""  # why logging stopped (a full disk), once it has

    def on_startup(self) -> bool:
        cfg = self.config
        self.path = cfg.get("Path") or self._global("GlobalLogPath") or "./"
        self.stem = cfg.get("File", "MOOSLog") or "MOOSLog"
        self.stamp = cfg.get_bool("FileTimeStamp", True)
        self.utc = cfg.get_bool("UTCLogDirectories", False)
        self.async_log = cfg.get_bool("AsyncLog", True)
        self.wildcard = cfg.get_bool("WildCardLogging", False)
        self.patterns = [p for p in (cfg.get("WildCardPattern", "*") or "*").replace(" ", "").split(",") if p]
        self.omit = [p.replace(" ", "") for p in cfg.get_all("WildCardOmitPattern")] + [ALWAYS_OMITTED]
        self.exclusion_log = cfg.get_bool("WildCardExclusionLog", False)
        self.aux_src = cfg.get_bool("LogAuxSrc", False)
        self.mark_community = cfg.get_bool("MarkExternalCommunityMessages", False)
        self.mark_type = cfg.get_bool("MarkDataType", False)
        self.compress = cfg.get_bool("CompressAlogs", False)
        try:
            self.precision = _precision(cfg.get("DoublePrecision", "5") or "5")
            self.logged = {}
            for spec in cfg.get_all("Log"):
                var, period, _ = parse_log_line(spec)
                self.logged[var] = period
        except ValueError as exc:
            self.report_config_warning(str(exc))
            return False
        if cfg.get_bool("SyncLog", False):
            self.report_config_warning("SyncLog is not supported: no .slog is written")
        self.directory = ""
        self._files: List[IO[Any]] = []
        self._last_directory_post = -1e300
        self.lines_logged: Dict[str, int] = {}  # per variable, this session and before
        try:
            self._open_session()
        except OSError as exc:  # quit before any mail is accepted: nothing could be kept
            self.report_config_warning("Path = %s: cannot write the log there: %s" % (self.path, exc))
            self._close_session()
            return False
        for var, period in self.logged.items():  # on_connect ran before the config was read
            self.register(var, period)
        self._register_wildcards()
        return True

    def on_connect(self) -> None:
        for name in ("LOGGER_RESTART", "PLOGGER_CMD") + SYSTEM_VARS:
            self.register(name)
        for var, period in getattr(self, "logged", {}).items():
            self.register(var, period)
        if getattr(self, "wildcard", False):
            self._register_wildcards()

    def _register_wildcards(self) -> None:
        if self.wildcard:
            for pattern in self.patterns:
                self.register_wildcard(pattern, "*", 0.0)

    # -- files ---------------------------------------------------------------------------------

    def _open_session(self) -> None:
        self._close_session()
        root = session_name(self.stem, time.time(), self.utc, self.stamp)
        self.root = root
        self.directory = os.path.join(self.path, root)
        os.makedirs(self.directory, exist_ok=True)
        label = self.path.rstrip("/") + "/" + root + "/" + root
        self.alog: Optional[IO[Any]] = None
        if self.async_log:
            if self.compress:
                self.alog = gzip.open(os.path.join(self.directory, root + ".alog.gz"), "wt",
                                      encoding="utf-8", errors="surrogateescape")
            else:
                self.alog = open(os.path.join(self.directory, root + ".alog"), "w", encoding="utf-8",
                                 errors="surrogateescape")
            self.alog.write(format_header(label + ".alog", self.start_time, datatype_marking=self.mark_type))
            self._files.append(self.alog)
        self.blog = open(os.path.join(self.directory, root + ".blog"), "wb", buffering=0)
        self._files.append(self.blog)
        self.ylog = open(os.path.join(self.directory, root + ".ylog"), "w", encoding="utf-8",
                         errors="surrogateescape")
        self.ylog.write(format_header(label + ".ylog", self.start_time))
        self._files.append(self.ylog)
        self.xlog: Optional[IO[Any]] = None
        if self.mission is not None:
            with open(os.path.join(self.directory, root + "._moos"), "w", encoding="utf-8") as copy:
                copy.write(format_header(label + "._moos", self.start_time))
                copy.write(self.mission.text)
        with open(SUMMARY_FILE, "w") as summary:
            summary.write("LastOpenedLoggingDirectory=%s\n" % self.directory)
        self.report_event("logging to " + self.directory)
        self._last_directory_post = -1e300

    def _close_session(self) -> None:
        for f in getattr(self, "_files", []):
            f.close()
        self._files = []

    def _write_failed(self, exc: OSError) -> None:
        """The disk is full (or the log cannot be written): stop, keeping every file valid."""
        self.write_error = "%s: %s" % (getattr(exc, "filename", None) or self.directory,
                                       exc.strerror or exc)
        log.error("%s: cannot write the log (%s): logging stopped; the files end at their last "
                  "whole line", self.moos_name, self.write_error)
        self.report_run_warning("log write failed (%s): logging stopped" % self.write_error)
        plain = [f.name for f in self._files if isinstance(getattr(f, "name", None), str)
                 and not isinstance(f, gzip.GzipFile) and f is not self.blog]
        for f in self._files:
            try:
                f.close()  # what is still buffered cannot be written either
            except OSError:
                pass
        self._files = []
        self.alog = None
        for path in plain:
            try:
                trim_to_last_line(path)
            except OSError as trim_exc:
                log.error("%s: could not cut %s back to its last line: %s", self.moos_name, path,
                          trim_exc)
        self.stop()

    def run(self) -> int:
        """As MOOSApp.run; 1 when logging stopped because the log could not be written."""
        rc = super().run()
        return 1 if self.write_error else rc

    def _exclusion_file(self) -> IO[Any]:
        if self.xlog is None:
            self.xlog = open(os.path.join(self.directory, self.root + ".xlog"), "w", encoding="utf-8",
                             errors="surrogateescape")
            self.xlog.write(format_header(self.path.rstrip("/") + "/" + self.root + "/" + self.root + ".xlog",
                                          self.start_time))
            self._files.append(self.xlog)
        return self.xlog

    # -- mail ----------------------------------------------------------------------------------

    def wants(self, var: str) -> bool:
        """Is ``var`` logged: named by a Log line, or matched by a pattern and by no omit pattern."""
        if var in self.logged:
            return True
        return self.wildcard and any(wildcard_match(p, var) for p in self.patterns) and not self.omitted(var)

    def omitted(self, var: str) -> bool:
        return any(wildcard_match(p, var) for p in self.omit)

    def on_new_mail(self, mail: List[Any]) -> bool:
        if self.write_error:
            return True
        try:
            self._log_mail(mail)
        except OSError as exc:
            if exc.errno not in DISK_FULL:
                raise
            self._write_failed(exc)
        return True

    def _log_mail(self, mail: List[Any]) -> None:
        for msg in mail:
            key = msg.key()
            if key == "LOGGER_RESTART":
                self._open_session()
            elif key == "PLOGGER_CMD":
                self._command(msg.string())
            elif key in SYSTEM_VARS and abs(self.curr_time - msg.time()) <= SKEW_TOLERANCE:
                self.ylog.write(system_line(msg.time() - self.start_time, key, msg.source(), msg.string()))
            if self.wants(key):
                if self.alog is not None:
                    self._write(self.alog, msg)
            elif self.exclusion_log and self.wildcard and self.omitted(key):
                self._write(self._exclusion_file(), msg)

    def _source(self, msg: Any) -> str:
        src = msg.source()
        if self.aux_src and msg.source_aux():
            src += ":" + msg.source_aux()
        if self.mark_community and msg.community() and msg.community() != self.community:
            src += "@" + msg.community()
        return src

    def _write(self, out: IO[Any], msg: Any) -> None:
        when = msg.time() - self.start_time
        src = self._source(msg)
        if msg.is_binary():
            payload = msg.binary_data()
            prefix = format_line(when, msg.key(), src, "")[:-2]  # the alog line up to its value
            self._write_binary(prefix.encode("utf-8", "surrogateescape"))
            offset = self.blog.tell()
            self._write_binary(payload + b"\n")
            value: Any = BinaryRef(self.root + ".blog", offset, len(payload))
        elif msg.is_double():
            value = msg.double()
        else:
            value = msg.string()
        out.write(format_line(when, msg.key(), src, value, self.precision, self.mark_type))
        self.lines_logged[msg.key()] = self.lines_logged.get(msg.key(), 0) + 1

    def _write_binary(self, data: bytes) -> None:
        """Straight to the .blog (unbuffered): a short write means the disk is full."""
        written = self.blog.write(data)
        if written is not None and written < len(data):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), self.blog.name)

    def _command(self, text: str) -> None:
        key, _, arg = text.partition("=")
        key = key.strip().upper()
        if key == "COPY_FILE_REQUEST":
            source = arg.strip()
            if not os.path.isfile(source):
                self.report_run_warning("COPY_FILE_REQUEST: no file %s" % source)
                return
            try:
                shutil.copy(source, os.path.join(self.directory, os.path.basename(source)))
            except OSError as exc:  # e.g. a file of the log itself: a warning, logging goes on
                self.report_run_warning("COPY_FILE_REQUEST: cannot copy %s: %s" % (source, exc))
        elif key == "LOG_REQUEST":
            try:
                var, period, _ = parse_log_line(arg)
            except ValueError as exc:
                self.report_run_warning(str(exc))
                return
            if var not in self.logged:
                self.logged[var] = period
                self.register(var, period)
        else:
            self.report_run_warning("PLOGGER_CMD: unknown request %r" % text)

    # -- loop ----------------------------------------------------------------------------------

    def iterate(self) -> bool:
        if self.write_error:
            return True
        try:
            for f in self._files:
                f.flush()
        except OSError as exc:
            if exc.errno not in DISK_FULL:
                raise
            self._write_failed(exc)
            return True
        if self.curr_time - self._last_directory_post >= DIRECTORY_PERIOD:
            self.notify("LOGGER_DIRECTORY", self.directory)
            self._last_directory_post = self.curr_time
        return True

    def build_report(self) -> str:
        return "directory: %s\nlines logged: %d of %d variables\nwildcard: %s (omit %s)" % (
            self.directory, sum(self.lines_logged.values()), len(self.lines_logged), ",".join(self.patterns) if self.wildcard else "off",
            ",".join(self.omit))

    def on_shutdown(self) -> None:
        self._close_session()

