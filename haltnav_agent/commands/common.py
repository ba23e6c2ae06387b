"""What the command modules share: exit statuses and how an error ends a command.

Exit statuses of ``haltnav`` (README, "Exit status"):

- 0: done (the episode succeeded, the route was found, ...);
- 1: the command ran but its result is a failure (episode failed, map has errors, prompts
  differ, did not arrive);
- 2: bad usage or input (an unknown map, place or option value; click's own usage errors);
- 3: ``plan`` found no route;
- 4: a result could not be written (the result itself is printed first where there is one).
"""

from __future__ import annotations

from typing import NoReturn

import click

from haltnav_agent.errors import HaltnavError, OutputError
from haltnav_agent.outputs import WriteOutcome

__all__ = [
    "EXIT_FAILED",
    "EXIT_NO_ROUTE",
    "EXIT_OK",
    "EXIT_OUTPUT",
    "EXIT_USAGE",
    "exit_after_writes",
    "fail",
]

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_NO_ROUTE = 3
EXIT_OUTPUT = 4


def fail(exc: HaltnavError, code: int = EXIT_USAGE) -> NoReturn:
    """Print ``error: <message>`` on stderr; exit 4 for an :class:`OutputError`, else ``code``."""
    click.echo(f"error: {exc.message}", err=True)
    raise SystemExit(EXIT_OUTPUT if isinstance(exc, OutputError) else code)


def exit_after_writes(output: WriteOutcome, code: int) -> NoReturn:
    """Exit with ``code``, or report each failed write on stderr and exit 4."""
    for exc in output.errors:
        click.echo(f"error: {exc.message}", err=True)
    raise SystemExit(EXIT_OUTPUT if output.errors else code)
