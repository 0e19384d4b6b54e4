"""`splash moos ...`: run a MOOSDB, inspect alog files and mission files from the command line."""
import click


@click.group()
def moos() -> None:
    """MOOS plumbing in pure Python: a MOOSDB, alog tools, mission files."""


@moos.group()
def alog() -> None:
    """Read pLogger .alog files."""
