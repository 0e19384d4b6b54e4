"""`splash mission ...`: run the project's MOOS apps and missions (one group other commands join)."""
import click

from .apps.psplashagent import SplashAgent


@click.group()
def mission() -> None:
    """Missions on MOOS: run a player app against a vehicle's MOOSDB (more: games, launchers)."""


mission.add_command(SplashAgent.command(), "agent")
