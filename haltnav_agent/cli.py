"""The ``haltnav`` command line: a thin click group over library calls.

Each command group lives in ``haltnav_agent/commands/<group>.py`` and registers itself here.
"""

from __future__ import annotations

import importlib

import click

from haltnav_agent import __version__
from haltnav_agent.commands.common import EXIT_STATUS_HELP

# Command modules, each exposing ``register(cli: click.Group) -> None``.
COMMAND_MODULES = (
    "haltnav_agent.commands.maps",
    "haltnav_agent.commands.plan",
    "haltnav_agent.commands.ground",
    "haltnav_agent.commands.sim",
    "haltnav_agent.commands.policy",
    "haltnav_agent.commands.agent",
    "haltnav_agent.commands.bench",
    "haltnav_agent.commands.synth",
    "haltnav_agent.commands.embed",
    "haltnav_agent.commands.record",
)


@click.group(epilog=EXIT_STATUS_HELP)
@click.version_option(__version__, prog_name="haltnav")
def cli() -> None:
    """HaltNav: robust goal-oriented navigation over an osmAG map."""


for _name in COMMAND_MODULES:
    importlib.import_module(_name).register(cli)


def main() -> None:
    """Entry point of the ``haltnav`` script."""
    cli()


if __name__ == "__main__":
    main()
