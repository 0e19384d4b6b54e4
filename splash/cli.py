"""The one `splash` command-line program.

Subcommand groups are found through the ``splash.commands`` entry-point group so that this package
never imports the packages above it (`moos_missions`, `field_tools`, `splash_demo`) while their commands still live
under the same program (``splash sim``, ``splash moos``, ...).
"""
import re
import sys
from typing import Dict, List, Optional, Sequence

import click

if sys.version_info >= (3, 10):
    from importlib.metadata import entry_points as _entry_points

    def _command_points(group: str = "splash.commands") -> list:
        return list(_entry_points(group=group))
else:  # Python 3.9: entry_points() returns a dict of lists
    from importlib.metadata import entry_points as _entry_points

    def _command_points(group: str = "splash.commands") -> list:
        return list(_entry_points().get(group, []))


def _norm(name: str) -> str:
    return name.lower().replace("-", "_").replace(".", "_")


def extra_for(module: Optional[str], dist: str = "splash-moos") -> Optional[str]:
    """The extra of ``dist`` whose requirements provide top-level ``module`` (None if none does).

    Read from the installed metadata, so a new extra in setup.cfg is known here without an edit;
    the ``test`` extra is only named when no other extra has the package.
    """
    if not module:
        return None
    from importlib import metadata
    try:
        requires = metadata.requires(dist) or []
    except metadata.PackageNotFoundError:
        return None
    found = []
    for req in requires:
        name = re.match(r"[A-Za-z0-9._-]+", req)
        extra = re.search(r"extra\s*==\s*[\"']([^\"']+)", req)
        if name and extra and _norm(name.group(0)) == _norm(module.split(".")[0]) and extra.group(1) not in found:
            found.append(extra.group(1))
    found.sort(key=lambda e: e == "test")
    return found[0] if found else None


def load_trajectory_files(files: Sequence[str]) -> list:
    """Every trajectory of the files, for a command; a bad file is a user error that names it."""
    from splash.trajectory import load_trajectories

    trajs: list = []
    for path in files:
        try:
            trajs += load_trajectories(path)
        except ValueError as exc:
            raise click.ClickException(str(exc) if str(path) in str(exc) else f"{path}: {exc}") from None
    return trajs


def missing_hint(exc: ImportError) -> str:
    """What to install for ``exc``: the extra that holds the missing package, or a reinstall."""
    module = getattr(exc, "name", None)
    extra = extra_for(module)
    if extra is not None:
        return "%s is not installed: install splash-moos[%s] (pip install 'splash-moos[%s]', or " \
               "`pip install -e '.[%s]'` in a checkout)" % (module, extra, extra, extra)
    return "%s. Reinstall the project with `make venv`" % exc


class _PluginGroup(click.Group):
    """A click group whose subcommands are loaded lazily from entry points."""

    entry_group = "splash.commands"

    def _points(self) -> Dict[str, object]:
        return {ep.name: ep for ep in _command_points(self.entry_group)}

    def list_commands(self, ctx: click.Context) -> List[str]:
        return sorted(set(super().list_commands(ctx)) | set(self._points()))

    def get_command(self, ctx: click.Context, cmd_name: str) -> Optional[click.Command]:
        cmd = super().get_command(ctx, cmd_name)
        if cmd is not None:
            return cmd
        ep = self._points().get(cmd_name)
        if ep is None:
            return None
        try:
            return ep.load()
        except ImportError as exc:  # a lean (boat) install or a broken one must not take the program down
            return _unavailable(cmd_name, ep.value, exc)

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except ImportError as exc:  # a command that imports an extra's package only when it runs
            if extra_for(getattr(exc, "name", None)) is None:
                raise
            raise click.ClickException(missing_hint(exc)) from exc


def plugin_group(entry_group: str) -> type:
    """A click.Group class that also takes subcommands from the entry points of ``entry_group``, so
    a lower package's group (``splash mission``) can hold a command of a higher one (``watch``)."""
    return type("PluginGroup", (_PluginGroup,), {"entry_group": entry_group})


def _unavailable(name: str, target: str, exc: ImportError) -> click.Command:
    """A placeholder command that says what to install for the real one."""
    hint = missing_hint(exc)
    extra = extra_for(getattr(exc, "name", None))
    short = "needs splash-moos[%s]" % extra if extra else "%s could not be imported" % target

    @click.command(name=name, help=f"(unavailable: {short}) {hint}", short_help=f"(unavailable: {short})",
                   context_settings={"ignore_unknown_options": True, "allow_extra_args": True,
                                     "help_option_names": []})
    def _cmd() -> None:
        raise click.ClickException(f"'splash {name}' is unavailable: {hint}.")

    return _cmd


@click.group(cls=_PluginGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="splash-moos")
def main() -> None:
    """SPLASH field-operations toolkit.

    Learn reward functions from options-level capture-the-flag demonstrations, run the learned
    policies on MOOS-IvP Heron vehicles, and analyse the field logs they leave behind.
    """


if __name__ == "__main__":
    main()
