"""The subset of MOOS-IvP's ``nsplug`` macro pre-processor that mission files use.

Launch scripts build ``targ_*.moos`` from ``meta_*.moos`` with nsplug (field.md A.3.1); doing the
same in Python lets a mission be built where MOOS-IvP is not installed, with the same output.
Supported, with nsplug's semantics (moos_protocol.md §5.3):

* ``$(NAME)`` and ``%(NAME)`` (the value upper-cased), ``$(NAME=default)`` (default when NAME is
  undefined) and ``$(NAME:=default)`` (also when it is defined but empty); macro values may hold
  macros themselves.
* ``#define NAME [value]`` (also ``#define $(NAME) value``); a bare ``NAME`` given on the command
  line or defined without a value counts as defined and expands to nothing.
* ``#include file`` or ``#include "file"``, optionally ``<tag>``: then only the lines after the
  ``<tag><tag>`` line up to the next ``<tag>`` line are taken. nsplug drops every ``#`` line
  there, directives included (the lines they guard stay); we warn about each such directive.
* ``#ifdef NAME [value] [|| NAME2 value2 ...]`` (or ``&&``), ``#elseifdef``, ``#else``, ``#endif``,
  ``#ifndef NAME [NAME2 ...]``. A value may also name another macro to compare against.
* A line whose macros cannot all be expanded is kept *unexpanded* and reported, as nsplug does;
  ``lenient`` expands what it can (nsplug ``-l``), ``strict`` makes it an error (``-s``).

Structural mistakes (a dangling ``#else``, an ``#ifdef`` never closed, an include that is missing or
loops) raise :class:`NsplugError` naming the file and line, and no output is produced.
"""
import os
import re
from typing import Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple

from .mission import PathLike, Problem

DEFINED = "<defined>"  # nsplug's value for a macro defined without one
_MACRO = re.compile(r"([$%])\(([^()]*)\)")
_MAX_ROUNDS = 100  # nsplug's cap on substitutions per line; stops self-referencing macros
_NO_MODES = ("ifdefno", "ifdefnomore", "elseno", "ifndefno")
_DIRECTIVES = ("#ifdef", "#ifndef", "#elseifdef", "#else", "#endif", "#define", "#include")


class NsplugError(ValueError):
    """A meta file that cannot be expanded; names the file and line."""

    def __init__(self, source: str, line: int, message: str) -> None:
        super().__init__("%s:%d: %s" % (source, line, message))
        self.source = source
        self.line = line
        self.message = message


class Rendered(NamedTuple):
    """The expanded lines and the warnings nsplug would print while making them."""

    lines: List[str]
    warnings: List[Problem]

    @property
    def text(self) -> str:
        return "".join(line + "\n" for line in self.lines)


def parse_macro_args(args: Sequence[str]) -> Dict[str, str]:
    """``["VNAME=abe", "SIM"]`` -> macros, as nsplug reads its command line."""
    macros = {}
    for arg in args:
        name, eq, value = arg.partition("=")
        if not name:
            raise ValueError("macro definition %r has no name" % arg)
        macros[name] = value if eq else DEFINED
    return macros


class _Renderer:
    def __init__(self, macros: Mapping[str, str], include_paths: Sequence[PathLike],
                 strict: bool, lenient: bool) -> None:
        self.macros = dict(macros)
        self.include_paths = [os.fspath(p) for p in include_paths]
        self.strict = strict
        self.lenient = lenient
        self.warnings: List[Problem] = []

    def warn(self, source: str, line: int, message: str) -> None:
        if self.strict:
            raise NsplugError(source, line, message)
        self.warnings.append(Problem(source, line, message))

    # -- macros ---------------------------------------------------------------------------------

    def _substitute(self, match: "re.Match") -> str:
        sigil, body = match.group(1), match.group(2)
        name, default, kind = body, "", ""
        for separator in (":=", "="):
            if separator in body:
                name, default = body.split(separator, 1)
                kind = separator
                break
        if name in self.macros:
            value = self.macros[name]
            value = "" if value == DEFINED else value
            if kind == ":=" and not value:
                value = default
        elif kind:
            value = default
        else:
            return match.group(0)
        return value.upper() if sigil == "%" else value

    def expand(self, line: str, source: str, number: int) -> Optional[str]:
        """The line with its macros expanded, or None when some stay undefined (after warning)."""
        if "(" not in line:
            return line
        expanded = line
        for _ in range(_MAX_ROUNDS):
            new = _MACRO.sub(self._substitute, expanded)
            if new == expanded:
                break
            expanded = new
        if "$(" not in expanded and "%(" not in expanded:
            return expanded
        if not line.strip().startswith("//"):
            names = sorted(set(m.group(0) for m in _MACRO.finditer(expanded)))
            if names:
                self.warn(source, number, "undefined macro %s" % ", ".join(names))
            else:  # a "$(" or "%(" with no closing parenthesis
                self.warn(source, number, "unterminated macro: no ')' after '%s'"
                          % ("$(" if "$(" in expanded else "%("))
        return expanded if self.lenient else None

    # -- conditionals ---------------------------------------------------------------------------

    def _clause(self, clause: str, conjunction: bool) -> bool:
        name, _, wanted = clause.strip().partition(" ")
        wanted = wanted.strip()
        if name not in self.macros:
            return False
        value = self.macros[name]
        if not wanted:
            return True if conjunction else value != ""
        return value == wanted or (wanted in self.macros and value == self.macros[wanted])

    def ifdef(self, entry: str, source: str, number: int) -> bool:
        if "||" in entry and "&&" in entry:
            self.warn(source, number, "#ifdef mixes || and &&; nsplug takes it as false")
            return False
        if "&&" in entry:
            return all(self._clause(c, True) for c in entry.split("&&"))
        return any(self._clause(c, False) for c in entry.split("||"))

    def ifndef(self, entry: str) -> bool:
        names = entry.split()
        return bool(names) and all(self.macros.get(n, "") == "" for n in names)

    # -- files ----------------------------------------------------------------------------------

    def find_include(self, name: str, including: str) -> Optional[str]:
        if os.path.isabs(name):
            return name if os.path.isfile(name) else None
        for directory in [os.path.dirname(including) or "."] + self.include_paths:
            candidate = os.path.join(directory, name)
            if os.path.isfile(candidate):
                return candidate
        return None

    def render_file(self, path: str, lines: List[str], chain: Tuple[str, ...],
                    tag: str = "") -> List[str]:
        out: List[str] = []
        modes: List[Tuple[str, int]] = []
        current_tag = ""
        tag_seen = False
        for number, raw in enumerate(lines, 1):
            raw = raw.rstrip("\r")
            stripped = raw.replace("\t", " ").strip()
            if stripped.startswith("<tag>"):
                current_tag = stripped[5:].strip().strip("<>")
                tag_seen = tag_seen or current_tag == tag
                continue
            directive, _, rest = stripped.partition(" ")
            if tag and (current_tag != tag or stripped.startswith("#")):
                if current_tag == tag and directive in _DIRECTIVES:
                    self.warnings.append(Problem(path, number, "nsplug ignores %s inside a <tag> "
                                                               "section" % directive))
                continue
            rest = rest.strip()
            skipping = any(mode in _NO_MODES for mode, _ in modes)
            if directive == "#ifdef":
                modes.append(("ifdefyes" if self.ifdef(rest, path, number) else "ifdefno", number))
            elif directive == "#ifndef":
                modes.append(("ifndefyes" if self.ifndef(rest) else "ifndefno", number))
            elif directive == "#elseifdef":
                mode = modes[-1][0] if modes else ""
                if mode not in ("ifdefyes", "ifdefno", "ifdefnomore"):
                    raise NsplugError(path, number, "dangling #elseifdef")
                if mode == "ifdefyes":
                    modes[-1] = ("ifdefnomore", modes[-1][1])
                elif mode == "ifdefno" and self.ifdef(rest, path, number):
                    modes[-1] = ("ifdefyes", modes[-1][1])
            elif directive == "#else":
                mode = modes[-1][0] if modes else ""
                if mode in ("", "elseyes", "elseno"):
                    raise NsplugError(path, number, "dangling #else")
                if mode in ("ifdefyes", "ifndefyes"):
                    modes[-1] = ("elseno", modes[-1][1])
                elif mode in ("ifdefno", "ifndefno"):
                    modes[-1] = ("elseyes", modes[-1][1])
            elif directive == "#endif":
                if not modes:
                    raise NsplugError(path, number, "#endif with no open #ifdef or #ifndef")
                modes.pop()
            elif skipping:
                continue
            elif directive == "#define":
                self.define(rest, path, number)
            elif directive == "#include":
                out.extend(self.include(rest, path, number, chain))
            else:
                expanded = self.expand(raw, path, number)
                out.append(raw if expanded is None else expanded)
        if tag and not tag_seen:
            self.warnings.append(Problem(path, len(lines), "no <tag><%s> section: nothing "
                                                           "included" % tag))
        if modes:
            raise NsplugError(path, modes[-1][1], "#%s is never closed with #endif"
                              % ("ifndef" if modes[-1][0].startswith("ifndef") else "ifdef"))
        return out

    def define(self, rest: str, source: str, number: int) -> None:
        name, _, value = " ".join(rest.split()).partition(" ")
        if len(name) > 3 and name.startswith("$(") and name.endswith(")"):
            name = name[2:-1]
        if not name:
            raise NsplugError(source, number, "#define needs a macro name")
        value = value or DEFINED
        if name in self.macros and self.macros[name] != value:
            self.warnings.append(Problem(source, number, "%s redefined from %r to %r"
                                         % (name, self.macros[name], value)))
        self.macros[name] = value

    def include(self, rest: str, source: str, number: int, chain: Tuple[str, ...]) -> List[str]:
        expanded = self.expand(rest, source, number)
        target = (rest if expanded is None else expanded).strip()
        tag = ""
        head, _, last = target.rpartition(" ")
        if head and last.startswith("<") and last.endswith(">"):
            target, tag = head.strip(), last[1:-1]
        if len(target) >= 2 and target[0] == target[-1] == '"':
            target = target[1:-1]
        found = self.find_include(target, source)
        if found is None:
            raise NsplugError(source, number, "#include file %r not found (searched %s)"
                              % (target, ", ".join([os.path.dirname(source) or "."]
                                                   + self.include_paths)))
        real = os.path.realpath(found)
        if real in chain:
            raise NsplugError(source, number, "#include loop: %s includes itself" % target)
        lines = _read_lines(found)
        if not lines:
            self.warnings.append(Problem(source, number, "#include file %s is empty" % target))
        return self.render_file(found, lines, chain + (real,), tag)


def _read_lines(path: str) -> List[str]:
    """A file's lines as nsplug reads them: split on newlines, so a file that ends with one has a
    last, empty line (nsplug writes it out; checked against MOOS-IvP 24.8's nsplug)."""
    with open(path, encoding="utf-8", errors="replace") as handle:
        text = handle.read()
    return text.split("\n") if text else []


def render(path: PathLike, macros: Optional[Mapping[str, str]] = None,
           include_paths: Sequence[PathLike] = (), strict: bool = False,
           lenient: bool = False) -> Rendered:
    """Expand a meta mission (or behaviour) file; includes are searched next to the including
    file first, then in ``include_paths`` (nsplug ``--path``)."""
    source = os.fspath(path)
    try:
        lines = _read_lines(source)
    except OSError as exc:
        raise NsplugError(source, 0, "cannot read: %s" % exc.strerror) from None
    renderer = _Renderer(macros or {}, include_paths, strict, lenient)
    out = renderer.render_file(source, lines, (os.path.realpath(source),))
    return Rendered(out, renderer.warnings)


def render_text(text: str, macros: Optional[Mapping[str, str]] = None, source: str = "<text>",
                include_paths: Sequence[PathLike] = (), strict: bool = False,
                lenient: bool = False) -> Rendered:
    """Expand meta text held in memory; relative includes resolve against ``include_paths``."""
    renderer = _Renderer(macros or {}, include_paths, strict, lenient)
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return Rendered(renderer.render_file(source, lines, ()), renderer.warnings)
