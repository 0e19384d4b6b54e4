"""`splash moos ...`: run a MOOSDB, inspect alog files and mission files from the command line."""
import click


@click.group()
def moos() -> None:
    """MOOS plumbing in pure Python: a MOOSDB, alog tools, mission files."""


@moos.group()
def alog() -> None:
    """Read pLogger .alog files."""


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
    with tempfile.NamedTemporaryFile("w", dir=directory, delete=False, suffix=".tmp") as tmp:
        tmp.write(rendered.text)  # written aside, then renamed: a failed build never clobbers
    os.replace(tmp.name, output)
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
