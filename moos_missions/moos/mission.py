""".moos mission files, read the way MOOS apps read them (CMOOSFileReader, CProcessConfigReader).

A mission file has global ``Name = value`` lines and ``ProcessConfig = <App>`` blocks between a
``{`` line and a ``}`` line (moos_protocol.md §5.3). The rules real apps apply, and that this reader
copies because a mission has to mean the same thing to our apps as to the C++ ones:

* ``//`` starts a comment, except inside the first pair of double quotes on a line; those two
  quotes are removed (MOOS "verbatim quoting").
* ``${NAME}`` expands from ``define: NAME = value`` lines, then from the environment.
* Keys are compared case-insensitively, values keep their case.
* Globals lose every space and tab (``ServerHost = local host`` is ``localhost``). In a block the
  single-value lookup keeps inner spaces (GetConfigurationParam) while the list that most MOOS-IvP
  apps iterate removes them all (GetConfiguration): :meth:`ProcessConfig.get` and
  :meth:`ProcessConfig.pairs` give each.
* Block lines without ``=`` (unless they hold ``[`` or ``]``) and with an empty value are dropped.

Where MOOS would silently misread a broken file (a block never closed, a ``ProcessConfig`` line
without its ``{``, a stray ``}``) the reader keeps everything that is well formed and records a
:class:`Problem` naming the file and line; ``strict=True`` turns problems into a :class:`MissionError`
that still carries the good part.
"""
import os
import re
from typing import Dict, Iterator, List, Mapping, NamedTuple, Optional, Tuple, Union

PathLike = Union[str, "os.PathLike[str]"]

_SHELL_VAR = re.compile(r"\$\{([^}]*)\}")
_WHITESPACE = re.compile(r"[ \t\r]+")


class Problem(NamedTuple):
    """Something in a file that MOOS reads differently from what its author probably meant."""

    source: str
    line: int
    message: str

    def __str__(self) -> str:
        return "%s:%d: %s" % (self.source, self.line, self.message)


class MissionError(ValueError):
    """A mission file with problems, read strictly; ``mission`` holds the well-formed part."""

    def __init__(self, problems: List[Problem], mission: Optional["MissionFile"] = None) -> None:
        super().__init__("\n".join(str(p) for p in problems))
        self.problems = problems
        self.mission = mission


class Param(NamedTuple):
    """One ``key = value`` line of a block: ends trimmed, inner spaces kept, quotes/comments gone."""

    key: str
    value: str
    line: int

    @property
    def compact(self) -> Tuple[str, str]:
        """The pair as GetConfiguration hands it to most apps: every space and tab removed."""
        return compact(self.key), compact(self.value)


def compact(text: str) -> str:
    """Remove every space, tab and CR, as MOOS does to global values and block list entries."""
    return _WHITESPACE.sub("", text)


def moos_bool(value: str) -> bool:
    """MOOS truth: ``true`` in any case, or a number above zero."""
    if value.strip().upper() == "TRUE":
        return True
    try:
        return float(value) > 0
    except ValueError:
        return False


class NoCaseDict(Mapping):
    """Read-only mapping with case-insensitive keys that remembers each key's first spelling."""

    def __init__(self, pairs: Optional[List[Tuple[str, str]]] = None) -> None:
        self._items: Dict[str, Tuple[str, str]] = {}
        for key, value in pairs or []:
            self._items.setdefault(key.upper(), (key, value))

    def __getitem__(self, key: str) -> str:
        return self._items[key.upper()][1]

    def __contains__(self, key: object) -> bool:
        return isinstance(key, str) and key.upper() in self._items

    def __iter__(self) -> Iterator[str]:
        return (spelled for spelled, _ in self._items.values())

    def __len__(self) -> int:
        return len(self._items)

    def __repr__(self) -> str:
        return "NoCaseDict(%r)" % dict(self.items())


class ProcessConfig:
    """One ``ProcessConfig = <name>`` block: ordered params plus case-insensitive lookup."""

    def __init__(self, name: str, line: int, params: Optional[List[Param]] = None) -> None:
        self.name = name
        self.line = line
        self.params: List[Param] = params if params is not None else []

    def get(self, key: str, default: Optional[str] = None) -> Optional[str]:
        """First value of ``key`` with inner spaces kept (GetConfigurationParam)."""
        wanted = key.upper()
        for param in self.params:
            if param.key.upper() == wanted:
                return param.value
        return default

    def get_all(self, key: str) -> List[str]:
        """Every value of a repeatable key (``Log``, ``Run``, ...) in file order, spaces kept."""
        wanted = key.upper()
        return [p.value for p in self.params if p.key.upper() == wanted]

    def get_float(self, key: str, default: Optional[float] = None) -> Optional[float]:
        """A number, or ``default`` when absent; a malformed value raises naming the line."""
        for param in self.params:
            if param.key.upper() == key.upper():
                try:
                    return float(param.value)
                except ValueError:
                    raise ValueError("ProcessConfig %s line %d: %s = %r is not a number"
                                     % (self.name, param.line, param.key, param.value)) from None
        return default

    def get_bool(self, key: str, default: bool = False) -> bool:
        value = self.get(key)
        return default if value is None else moos_bool(value)

    def pairs(self, compact_values: bool = True) -> List[Tuple[str, str]]:
        """(key, value) in file order; by default with whitespace removed, as GetConfiguration.

        GetConfiguration itself returns the list in *reverse* file order; apps that take the last
        of a repeated key therefore see the first one. Use :meth:`get` for single values.
        """
        if compact_values:
            return [p.compact for p in self.params]
        return [(p.key, p.value) for p in self.params]

    def __getitem__(self, key: str) -> str:
        value = self.get(key)
        if value is None:
            raise KeyError("ProcessConfig %s (line %d) has no %r" % (self.name, self.line, key))
        return value

    def __contains__(self, key: object) -> bool:
        return isinstance(key, str) and self.get(key) is not None

    def __iter__(self) -> Iterator[str]:
        return (p.key for p in self.params)

    def __len__(self) -> int:
        return len(self.params)

    def __repr__(self) -> str:
        return "ProcessConfig(%r, %d params)" % (self.name, len(self.params))


def _strip_comment(line: str) -> str:
    """Drop a ``//`` comment and the first pair of double quotes, as GetNextValidLine does."""
    q1 = line.find('"')
    q2 = line.find('"', q1 + 1) if q1 >= 0 else -1
    cut = line.find("//")
    if q1 < 0 or q2 < 0 or (0 <= cut < q1):
        return line[:cut] if cut >= 0 else line
    cut = line.find("//", q2 + 1)
    tail = line[q2 + 1:cut] if cut >= 0 else line[q2 + 1:]
    return line[:q1] + line[q1 + 1:q2] + tail


class MissionFile:
    """A parsed .moos file. ``globals`` are the top-level lines; blocks via :meth:`process_config`."""

    def __init__(self, source: str, text: str, env: Optional[Mapping[str, str]] = None,
                 strict: bool = False) -> None:
        self.source = source
        self.text = text
        self.problems: List[Problem] = []
        self.blocks: List[ProcessConfig] = []
        self.defines: Dict[str, str] = {}
        self._env = os.environ if env is None else env
        self._values: List[Tuple[str, str]] = []  # every key=value line, in file order
        global_pairs: List[Tuple[str, str]] = []
        self._parse(global_pairs)
        self.globals = NoCaseDict(global_pairs)
        self._by_name: Dict[str, ProcessConfig] = {}
        for block in self.blocks:
            if block.name.upper() in self._by_name:
                first = self._by_name[block.name.upper()]
                self._problem(block.line, "second ProcessConfig = %s ignored: MOOS reads only the "
                                          "first (line %d)" % (block.name, first.line))
            else:
                self._by_name[block.name.upper()] = block
        self.problems.sort(key=lambda p: p.line)
        if strict and self.problems:
            raise MissionError(self.problems, self)

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def read(cls, source: Union[PathLike, str], env: Optional[Mapping[str, str]] = None,
             strict: bool = False) -> "MissionFile":
        """Read a path, or mission text (a ``str`` holding a newline)."""
        if isinstance(source, str) and "\n" in source:
            return cls("<text>", source, env, strict)
        path = os.fspath(source)
        try:
            with open(path, "rb") as handle:
                raw = handle.read()
        except OSError as exc:
            raise MissionError([Problem(path, 0, "cannot read mission file: %s" % exc.strerror)])
        try:
            text = raw.decode("utf-8")
            bad_line = 0
        except UnicodeDecodeError as exc:
            text = raw.decode("utf-8", errors="replace")
            bad_line = raw.count(b"\n", 0, exc.start) + 1
        mission = cls(path, text, env, strict=False)
        if bad_line:
            mission.problems.insert(0, Problem(path, bad_line, "bytes that are not UTF-8 replaced"))
        if strict and mission.problems:
            raise MissionError(mission.problems, mission)
        return mission

    def _problem(self, line: int, message: str) -> None:
        self.problems.append(Problem(self.source, line, message))

    def _clean_lines(self) -> List[Tuple[int, str]]:
        """(line number, text) of every non-comment, non-blank line after quoting and ${} rules."""
        lines = []
        for number, line in enumerate(self.text.split("\n"), 1):
            stripped = line.strip()
            if stripped and not stripped.startswith("//"):
                lines.append((number, _strip_comment(stripped)))
        for _, text in lines:  # MOOS collects every define: before expanding anything
            _, found, rest = text.partition("define:")
            key, eq, value = compact(rest).partition("=")
            if found and eq:
                self.defines[key] = value
        cleaned = []
        for number, text in lines:
            if "${" in text:
                text = _SHELL_VAR.sub(lambda m: self._expand(m.group(1), number), text)
            text = text.strip()
            if text:
                cleaned.append((number, text))
        return cleaned

    def _expand(self, name: str, line: int) -> str:
        if name in self.defines:
            return self.defines[name]
        if name in self._env:
            return self._env[name]
        self._problem(line, "${%s} is neither a define: nor an environment variable; MOOS "
                            "leaves the bare name" % name)
        return name

    def _parse(self, global_pairs: List[Tuple[str, str]]) -> None:
        block: Optional[ProcessConfig] = None
        pending: Optional[Tuple[str, int]] = None  # ProcessConfig line still waiting for "{"
        for number, text in self._clean_lines():
            squeezed = compact(text)
            opens = squeezed.upper().startswith("PROCESSCONFIG=")
            if pending is not None:
                name, opened_at = pending
                pending = None
                if text.startswith("{"):
                    block = ProcessConfig(name, opened_at)
                    self.blocks.append(block)
                    if text[1:].strip():
                        self._problem(number, "text after '{' ignored: %r" % text[1:].strip())
                    continue
                self._problem(opened_at, "ProcessConfig = %s is not followed by a '{' line; "
                                         "MOOS cannot find this block" % name)
            if block is not None:
                if text.startswith("}"):
                    if text[1:].strip():
                        self._problem(number, "text after '}' ignored: %r" % text[1:].strip())
                    block = None
                    continue
                if not opens:
                    self._block_line(block, number, text)
                    continue
                self._problem(block.line, "ProcessConfig = %s is not closed before line %d"
                              % (block.name, number))
                block = None
            if opens:
                name = squeezed[len("PROCESSCONFIG="):]
                if name.endswith("{"):
                    self._problem(number, "'{' must be on the line after ProcessConfig = %s"
                                  % name[:-1])
                    block = ProcessConfig(name[:-1], number)
                    self.blocks.append(block)
                else:
                    pending = (name, number)
                self._values.append(("ProcessConfig", name))
            elif text.startswith("{") or text.startswith("}"):
                self._problem(number, "'%s' outside a ProcessConfig block ignored" % text[0])
            elif "=" in text:
                key, _, value = squeezed.partition("=")
                if not key.lower().startswith("define:"):
                    global_pairs.append((key, value))
                    self._values.append((key, value))
            elif not text.startswith("%"):  # pLogger's copy starts with a %% banner
                self._problem(number, "line without '=' ignored: %r" % text)
        if pending is not None:
            self._problem(pending[1], "ProcessConfig = %s is not followed by a '{' line"
                          % pending[0])
        if block is not None:
            self._problem(block.line, "ProcessConfig = %s is never closed with '}'" % block.name)

    def _block_line(self, block: ProcessConfig, number: int, text: str) -> None:
        if text.startswith("{"):
            self._problem(number, "nested '{' inside ProcessConfig = %s ignored" % block.name)
            return
        key, eq, value = text.partition("=")
        key, value = key.strip(), value.strip()
        if eq and key and value:
            block.params.append(Param(key, value, number))
            self._values.append((compact(key), compact(value)))
        elif "[" in text or "]" in text:
            block.params.append(Param(text, "", number))
        elif not eq:
            self._problem(number, "line without '=' in ProcessConfig = %s ignored: %r"
                          % (block.name, text))
        elif not key:
            self._problem(number, "line without a name in ProcessConfig = %s ignored" % block.name)
        else:
            self._problem(number, "%s has no value in ProcessConfig = %s; MOOS drops it"
                          % (key, block.name))

    # -- queries ------------------------------------------------------------------------------

    def process_config(self, app_name: str) -> ProcessConfig:
        """The block MOOS would give an app started under ``app_name`` (case-insensitive)."""
        try:
            return self._by_name[app_name.upper()]
        except KeyError:
            raise KeyError("%s has no ProcessConfig = %s (blocks: %s)"
                           % (self.source, app_name, ", ".join(self.app_names()) or "none")) from None

    def has_process_config(self, app_name: str) -> bool:
        return app_name.upper() in self._by_name

    def app_names(self) -> List[str]:
        """Block names in file order, first spelling of each."""
        return [b.name for b in self.blocks if self._by_name.get(b.name.upper()) is b]

    def antler_apps(self) -> List[Tuple[str, str]]:
        """(program, MOOS name) of every ``Run = PROG @ ... [~ NAME]`` line of the ANTLER block."""
        if not self.has_process_config("ANTLER"):
            return []
        apps = []
        for line in self.process_config("ANTLER").get_all("Run"):
            program, _, rest = line.partition("@")
            name = rest.partition("~")[2].strip() if "~" in rest else ""
            apps.append((program.strip(), name or program.strip()))
        return apps

    def value(self, name: str) -> Optional[str]:
        """MOOS's global lookup (GetValue): the first ``name = ...`` line *anywhere* in the file.

        Unlike :attr:`globals` this also sees lines inside blocks, exactly as the C++ reader does
        when an app asks for ``ServerHost`` or ``MOOSTimeWarp``.
        """
        wanted = name.upper()
        for key, value in self._values:
            if key.upper() == wanted:
                return value
        return None
