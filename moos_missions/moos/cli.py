"""`splash moos ...`: run a MOOSDB, inspect alog files and mission files from the command line."""
import math

import click

MIN_CLIENT_TIMEOUT = 0.1  # seconds; shorter drops clients between two of their CommsTicks


@click.group()
def moos() -> None:
    """MOOS plumbing in pure Python: a MOOSDB, alog tools, mission files."""


@moos.group()
def alog() -> None:
    """Read pLogger .alog files (plain or .alog.gz)."""


def _alog_path(path: str) -> str:
    """PATH itself, or the one .alog/.alog.gz in PATH when it is a pLogger log directory."""
    import glob
    import os

    if not os.path.isdir(path):
        return path
    found = sorted(glob.glob(os.path.join(path, "*.alog")) + glob.glob(os.path.join(path, "*.alog.gz")))
    if len(found) != 1:
        raise click.ClickException("%s: expected one .alog or .alog.gz in the directory, found %d"
                                   % (path, len(found)))
    return found[0]


@alog.command("scan")
@click.argument("path", type=click.Path(exists=True))
@click.option("--sort", "sort_key", type=click.Choice(["proc", "vars", "start", "stop", "chars", "lines"]),
              default="proc", show_default=True, help="Row order, as alogscan's --sort.")
@click.option("-r", "--reverse", is_flag=True, help="Reverse the order.")
@click.option("--loglist", is_flag=True, help="Also list the variables as pLogger 'Log =' lines.")
@click.option("--rate-only", "--rate_only", is_flag=True, help="Print only the data rate.")
@click.option("--noaux", is_flag=True, help="Show sources without pHelmIvP's behaviour names.")
def alog_scan(path, sort_key, reverse, loglist, rate_only, noaux) -> None:
    """Summarise PATH (an alog, or a log directory) per variable exactly as MOOS-IvP's alogscan.

    Lines, characters, first and last time and the publishing apps of every variable, then the
    totals and the data rate. Damaged lines are skipped with a warning on standard error.

    \b
    Example:
      splash moos alog scan LOG_ABE_14_6_2025_____13_05_22.alog --sort=chars -r
    """
    from .alog_columns import read_columns
    from .alogscan import format_report, scan_columns

    path = _alog_path(path)
    cols = read_columns(path, problems=[])
    _echo_alog_problems(path, cols.problems)
    click.echo(format_report(scan_columns(cols, aux=not noaux), path, sort_key, reverse, loglist,
                             rate_only), nl=False)


@alog.command("grep")
@click.argument("path", type=click.Path(exists=True))
@click.argument("keys", nargs=-1, required=True)
@click.option("-s", "--sort", "sort_time", is_flag=True, help="Sort the lines by time.")
@click.option("-d", "--dedupe", is_flag=True, help="Drop repeated (time, var, source, value) lines.")
def alog_grep(path, keys, sort_time, dedupe) -> None:
    """Print the lines of PATH (an alog, or a log directory) whose variable or source is one of KEYS.

    ``KEY*`` matches every name that contains KEY, as aloggrep's trailing star does.

    The output is an alog (header included) as pLogger writes it, like aloggrep's.

    \b
    Example:
      splash moos alog grep shoreside.alog.gz 'TAG_RESULT*' FLAG_SUMMARY -sd
    """
    from .alog import format_header, format_line
    from .alog_columns import read_columns

    path = _alog_path(path)
    cols = read_columns(path, problems=[])
    _echo_alog_problems(path, cols.problems)
    if sort_time:
        cols = cols.sorted_by_time()
    if dedupe:
        cols = cols.without_duplicates()
    exact = {k for k in keys if not k.endswith("*")}
    parts = [k[:-1] for k in keys if k.endswith("*")]

    def wanted(name: str) -> bool:
        return name in exact or any(part in name for part in parts)

    click.echo(format_header(cols.header.log_file, cols.header.logstart, cols.header.opened_on), nl=False)
    for rec in cols.records():
        if wanted(rec.var) or wanted(rec.src):
            source = rec.src + (":" + rec.src_aux if rec.src_aux else "")
            click.echo(format_line(rec.time, rec.var, source, rec.value), nl=False)


def _echo_alog_problems(path, problems, shown: int = 20) -> None:
    """Damaged lines on standard error, named by file and line; the good lines were all read."""
    for problem in problems[:shown]:
        click.echo(f"warning: {path}: {problem}", err=True)
    if len(problems) > shown:
        click.echo(f"warning: {path}: {len(problems) - shown} more damaged line(s)", err=True)


def _logger_command() -> click.Command:
    from .logger import Logger

    return Logger.command()


moos.add_command(_logger_command(), "logger")


@moos.group()
def mission() -> None:
    """Build (nsplug) and inspect .moos mission files."""


def _echo_problems(problems, strict: bool) -> None:
    for problem in problems:
        click.echo(("error: " if strict else "warning: ") + str(problem), err=True)
    if strict and problems:
        raise click.exceptions.Exit(1)


@mission.command("render")
@click.argument("meta", type=click.Path(exists=True, dir_okay=False))
@click.option("-o", "--output", type=click.Path(dir_okay=False),
              help="File to write (default: standard output).")
@click.option("-D", "--define", "defines", multiple=True, metavar="NAME[=VALUE]",
              help="Macro to define, as nsplug's NAME=VALUE arguments; repeatable.")
@click.option("-I", "--path", "paths", multiple=True, type=click.Path(file_okay=False),
              help="Extra directory to search for #include files (nsplug --path).")
@click.option("-s", "--strict", is_flag=True, help="Fail on an undefined macro (nsplug -s).")
@click.option("-l", "--lenient", is_flag=True,
              help="Expand what can be expanded on lines with undefined macros (nsplug -l).")
@click.option("-f", "--force", is_flag=True, help="Overwrite an existing output file.")
def mission_render(meta, output, defines, paths, strict, lenient, force) -> None:
    """Expand META with the nsplug subset ($(X), %(X), #include <tag>, #ifdef, #define).

    Example: splash moos mission render meta_vehicle.moos -o targ_abe.moos -D VNAME=abe -D WARP=4
    """
    import os
    import tempfile

    from .nsplug import NsplugError, parse_macro_args, render

    try:
        rendered = render(meta, parse_macro_args(defines), paths, strict=strict, lenient=lenient)
    except (NsplugError, ValueError) as exc:
        raise click.ClickException(str(exc))
    _echo_problems(rendered.warnings, strict=False)
    if output is None:
        click.echo(rendered.text, nl=False)
        return
    if os.path.exists(output) and not force:
        raise click.ClickException("%s exists; pass --force to overwrite it" % output)
    directory = os.path.dirname(os.path.abspath(output))
    try:
        with tempfile.NamedTemporaryFile("w", dir=directory, delete=False, suffix=".tmp") as tmp:
            tmp.write(rendered.text)  # written aside, then renamed: a failed build never clobbers
        os.replace(tmp.name, output)
    except OSError as exc:
        raise click.ClickException("cannot write %s: %s" % (output, exc.strerror or exc))
    click.echo("wrote %s (%d lines)" % (output, len(rendered.lines)), err=True)


@mission.command("show")
@click.argument("path", type=click.Path(exists=True, dir_okay=False))
@click.option("--app", "apps", multiple=True, help="Show only this ProcessConfig block.")
@click.option("--compact", is_flag=True,
              help="Show block values with spaces removed, as most MOOS-IvP apps read them.")
@click.option("-D", "--define", "defines", multiple=True, metavar="NAME[=VALUE]",
              help="Render PATH with nsplug first, with these macros.")
@click.option("--strict", is_flag=True, help="Exit 1 if MOOS would misread anything.")
def mission_show(path, apps, compact, defines, strict) -> None:
    """Print the globals and ProcessConfig blocks of a .moos file as MOOS apps read them."""
    from .mission import MissionFile
    from .nsplug import NsplugError, parse_macro_args, render

    if defines:
        try:
            rendered = render(path, parse_macro_args(defines))
        except (NsplugError, ValueError) as exc:
            raise click.ClickException(str(exc))
        _echo_problems(rendered.warnings, strict=False)
        parsed = MissionFile.read(rendered.text)
    else:
        parsed = MissionFile.read(path)
    names = list(apps) or parsed.app_names()
    missing = [name for name in names if not parsed.has_process_config(name)]
    if missing:
        raise click.ClickException("%s has no ProcessConfig = %s (blocks: %s)"
                                   % (path, ", ".join(missing), ", ".join(parsed.app_names())))
    if not apps:
        click.echo("// globals")
        for key, value in parsed.globals.items():
            click.echo("%s = %s" % (key, value))
    for name in names:
        block = parsed.process_config(name)
        click.echo("\nProcessConfig = %s  // line %d\n{" % (block.name, block.line))
        for key, value in block.pairs(compact_values=compact):
            click.echo("  %s = %s" % (key, value))
        click.echo("}")
    _echo_problems(parsed.problems, strict)


def _mission_setting(parsed, key: str, kind, source: str, low: float = -math.inf,
                     high: float = math.inf):
    """A global of the mission as ``kind`` (int/float) within [low, high], None if absent.

    The same bounds as the matching command-line option, so a mission cannot smuggle in a value
    the option would refuse (a port past 65535 used to end in bind()'s OverflowError traceback).
    """
    if key not in parsed.globals:
        return None
    raw = parsed.globals[key]
    what = "whole number" if kind is int else "number"
    try:
        value = kind(raw)
        if math.isnan(value):
            raise ValueError(raw)
    except ValueError:
        raise click.ClickException("%s: %s = %r is not a %s" % (source, key, raw, what))
    if not low <= value <= high:
        raise click.ClickException("%s: %s = %s is outside [%g, %g]" % (source, key, raw, low, high))
    return value


@moos.command("db")
@click.argument("mission_file", metavar="[MISSION.moos]", required=False,
                type=click.Path(exists=True, dir_okay=False))
@click.option("--port", type=click.IntRange(0, 65535), default=None,
              help="TCP port (default: the mission's ServerPort, else 9000; 0 picks a free one).")
@click.option("--community", default=None,
              help="Community name (default: the mission's Community, else #1).")
@click.option("--host", default="127.0.0.1", show_default=True,
              help="Interface to listen on; 0.0.0.0 accepts clients from other hosts.")
@click.option("--client-timeout", type=click.FloatRange(min=MIN_CLIENT_TIMEOUT), default=None,
              help="Seconds of silence before a client is dropped (default: the mission's "
                   "ClientTimeout, else 5).")
@click.option("--time-warp", type=click.FloatRange(min=0, min_open=True, max=400), default=None,
              help="MOOS time warp (default: the mission's MOOSTimeWarp, else 1).")
@click.option("-v", "--verbose", is_flag=True, help="Log every connect and disconnect.")
def db(mission_file, port, community, host, client_timeout, time_warp, verbose) -> None:
    """Run a MOOSDB until interrupted (Ctrl-C).

    Speaks the core-moos v10 protocol, so real MOOS apps, pymoos and our own client connect to it.
    With MISSION.moos, ServerPort, Community, ClientTimeout and MOOSTimeWarp come from its globals;
    options given on the command line win. Dropped clients are logged with the reason.

    \b
    Examples:
      splash moos db --port 9000 --community shoreside
      splash moos db alpha.moos --host 0.0.0.0
    """
    import asyncio
    import logging

    from . import moostime
    from .db import CLIENT_TIMEOUT, DEFAULT_PORT, MOOSDB
    from .db_engine import DEFAULT_COMMUNITY

    if mission_file is not None:
        from .mission import MissionError, MissionFile

        try:
            parsed = MissionFile.read(mission_file)
        except MissionError as exc:
            raise click.ClickException(str(exc))
        if port is None:
            port = _mission_setting(parsed, "ServerPort", int, mission_file, 0, 65535)
        if community is None and "Community" in parsed.globals:
            community = parsed.globals["Community"]
        if client_timeout is None:
            client_timeout = _mission_setting(parsed, "ClientTimeout", float, mission_file,
                                              MIN_CLIENT_TIMEOUT)
        if time_warp is None:
            time_warp = _mission_setting(parsed, "MOOSTimeWarp", float, mission_file)
    if time_warp is not None and not moostime.set_time_warp(time_warp):
        raise click.ClickException("%s: MOOSTimeWarp = %r is outside (0, 400]"
                                   % (mission_file, time_warp))
    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING,
                        format="%(asctime)s %(levelname)s %(message)s")
    port = DEFAULT_PORT if port is None else port  # named in the error if it cannot be bound
    server = MOOSDB(port=port,
                    community=community or DEFAULT_COMMUNITY, host=host,
                    client_timeout=CLIENT_TIMEOUT if client_timeout is None else client_timeout)

    async def serve() -> None:
        await server.start()
        click.echo("%s listening on %s:%d (time warp %g)"
                   % (server.engine.name, host, server.port, moostime.get_time_warp()), err=True)
        await asyncio.Event().wait()

    try:
        asyncio.run(serve())
    except OSError as exc:
        raise click.ClickException("cannot listen on %s:%s: %s" % (host, port, exc.strerror))
    except KeyboardInterrupt:
        click.echo("MOOSDB stopped", err=True)
