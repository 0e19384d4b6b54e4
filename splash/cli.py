"""The one `splash` command-line program.

Subcommand groups are found through the ``splash.commands`` entry-point group so that this package
never imports the packages above it (`moos_missions`, `field_tools`) while their commands still live
under the same program (``splash sim``, ``splash moos``, ...).
"""
import sys
from typing import Dict, List, Optional

import click

if sys.version_info >= (3, 10):
    from importlib.metadata import entry_points as _entry_points

    def _command_points(group: str = "splash.commands") -> list:
        return list(_entry_points(group=group))
else:  # Python 3.9: entry_points() returns a dict of lists
    from importlib.metadata import entry_points as _entry_points

    def _command_points(group: str = "splash.commands") -> list:
        return list(_entry_points().get(group, []))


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
        except ImportError as exc:  # a broken install must not take the whole program down
            return _unavailable(cmd_name, ep.value, exc)


def plugin_group(entry_group: str) -> type:
    """A click.Group class that also takes subcommands from the entry points of ``entry_group``, so
    a lower package's group (``splash mission``) can hold a command of a higher one (``watch``)."""
    return type("PluginGroup", (_PluginGroup,), {"entry_group": entry_group})


def _unavailable(name: str, target: str, exc: Exception) -> click.Command:
    """A placeholder command that explains why the real one could not be loaded."""
    reason = f"{target} could not be imported: {exc}"

    @click.command(name=name, help=f"(unavailable: {reason})",
                   context_settings={"ignore_unknown_options": True, "allow_extra_args": True})
    def _cmd() -> None:
        raise click.ClickException(f"'splash {name}' is unavailable: {reason}. "
                                   "Reinstall the project with `make venv`.")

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
