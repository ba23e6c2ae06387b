"""What the command modules share: exit statuses and how an error ends a command.

Exit statuses of ``haltnav`` (README, "Exit status"):

- 0: done (the episode succeeded, the route was found, ...);
- 1: the command ran but its result is a failure (episode failed, map has errors, prompts
  differ, did not arrive);
- 2: bad usage or input (an unknown map, place or option value; click's own usage errors);
- 3: no route between the places asked for, whichever command planned it (``plan``,
  ``sim drive``, ``render --from/--to``, and ``run``/``demo`` when the episode ends ``no_route``);
- 4: a result could not be written (the result itself is printed first where there is one).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NoReturn, TypeVar

import click

from haltnav_agent.commands.choices import RegistryChoice
from haltnav_agent.errors import HaltnavError, OutputError
from haltnav_agent.outputs import WriteOutcome
from haltnav_agent.registry import OBJECT_DETECTORS, SCORERS

__all__ = [
    "EXIT_FAILED",
    "EXIT_NO_ROUTE",
    "EXIT_OK",
    "EXIT_OUTPUT",
    "EXIT_STATUS_HELP",
    "EXIT_USAGE",
    "belief_option",
    "episode_exit_code",
    "exit_after_writes",
    "fail",
    "record_option",
    "recording_options",
    "scorer_options",
    "snippet_budget_options",
]

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_NO_ROUTE = 3
EXIT_OUTPUT = 4

EXIT_STATUS_HELP = f"""\b
Exit status (every command):
  {EXIT_OK}  done (episode succeeded, route found, map usable, ...)
  {EXIT_FAILED}  ran, but the result is a failure (episode failed, did not arrive, ...)
  {EXIT_USAGE}  bad usage or input (unknown map, place or option value)
  {EXIT_NO_ROUTE}  no route (plan, sim drive, render --from/--to; run, demo: episode no_route)
  {EXIT_OUTPUT}  a result could not be written"""
"""The table ``haltnav --help`` ends with (README, "Exit status")."""


F = TypeVar("F", bound=Callable[..., Any])


def episode_exit_code(status: str) -> int:
    """The exit status of a command that ran one episode which ended with ``status``."""
    if status == "succeeded":
        return EXIT_OK
    # An episode that found no route ends like ``plan`` with no route, not like any failure.
    return EXIT_NO_ROUTE if status == "no_route" else EXIT_FAILED


def snippet_budget_options(fn: F) -> F:
    """``--snippet-steps`` and ``--snippet-factor``: how many steps each snippet gets."""
    fn = click.option(
        "--snippet-factor", type=click.FloatRange(min=1.0), default=None,
        help="Scale each snippet's step budget with its leg's planned length: factor x length "
        "/ forward step + 36 turn steps, at least the default minimum [default: 2.0].",
    )(fn)  # fmt: skip
    return click.option(
        "--snippet-steps", type=click.IntRange(min=1), default=None,
        help="One fixed step budget for every snippet instead of the scaled one.",
    )(fn)  # fmt: skip


def belief_option() -> Callable[[F], F]:
    """``--belief STORE``: a belief store shared with other robots."""
    return click.option(
        "--belief", "belief", default=None, metavar="STORE", envvar="HALTNAV_BELIEF",
        show_envvar=True,
        help="Share the belief through this store: sqlite:PATH (robots on one machine) or a "
        "postgresql:// URL (a fleet). Its entries are read first; every update is written.",
    )  # fmt: skip


def route_options(fn: F) -> F:
    """``--via``, ``--avoid`` and ``--profile``: what routes pass, avoid and can use."""
    fn = click.option(
        "--profile", default="default", show_default=True, metavar="PROFILE",
        help="Robot profile: default, wheeled or wheelchair (no stairs; doors at least "
        "0.6 / 0.8 m), NAME:WIDTH, or a width in metres.",
    )(fn)  # fmt: skip
    fn = click.option(
        "--avoid", "avoid", multiple=True, metavar="AREA|KIND",
        help="Never enter this area (name or id) or kind (stairs, elevator, corridor). "
        "Repeatable.",
    )(fn)  # fmt: skip
    return click.option(
        "--via", "via", multiple=True, metavar="PLACE",
        help="Pass this area or object on the way, in the order given. Repeatable.",
    )(fn)  # fmt: skip


def record_option(fn: F) -> F:
    """``--record DIR``: one ROS 2 MCAP per episode."""
    return click.option(
        "--record", "record_dir", default=None, metavar="DIR",
        help="Write one ROS 2 .mcap per episode into DIR (Foxglove, rosbags; extra 'record').",
    )(fn)  # fmt: skip


def recording_options(fn: F) -> F:
    """``--record DIR`` and ``--view rerun[:FILE.rrd]``."""
    fn = click.option(
        "--view", default=None, metavar="rerun[:FILE.rrd]",
        help="Stream the episode to a Rerun viewer, or save it as FILE.rrd (extra 'view').",
    )(fn)  # fmt: skip
    return record_option(fn)


def _part_options(
    flag: str, registry: Any, default: str | None, what: str, example: str
) -> Callable[[F], F]:
    """``--FLAG NAME`` (a registered part) and its repeatable ``--FLAG-arg KEY=VALUE``."""

    def add(fn: F) -> F:
        fn = click.option(
            f"--{flag}-arg", f"{flag}_args", multiple=True, metavar="KEY=VALUE",
            help=f"Option of --{flag} (repeatable), e.g. {example}.",
        )(fn)  # fmt: skip
        return click.option(
            f"--{flag}", type=RegistryChoice(registry), default=default,
            show_default=default is not None, help=what,
        )(fn)  # fmt: skip

    return add


def scorer_options(default: str | None) -> Callable[[F], F]:
    """``--scorer NAME`` (a registered scorer) and its ``--scorer-arg KEY=VALUE`` options."""
    what = "Visual scorer of the full monitor (default: depth geometry)."
    return _part_options(
        "scorer", SCORERS, default, what if default is None else "The scorer.",
        "weights=head.safetensors",
    )  # fmt: skip


def detector_options() -> Callable[[F], F]:
    """``--detector NAME`` (a registered object detector) and its ``--detector-arg`` options."""
    return _part_options(
        "detector", OBJECT_DETECTORS, "sim",
        "Object detector of room searches (sim: the simulator's objects the camera sees).",
        "base_url=http://127.0.0.1:8000/v1",
    )  # fmt: skip


def fail(exc: HaltnavError, code: int = EXIT_USAGE) -> NoReturn:
    """Print ``error: <message>`` on stderr; exit 4 for an :class:`OutputError`, else ``code``."""
    click.echo(f"error: {exc.message}", err=True)
    raise SystemExit(EXIT_OUTPUT if isinstance(exc, OutputError) else code)


def exit_after_writes(output: WriteOutcome, code: int) -> NoReturn:
    """Exit with ``code``, or report each failed write on stderr and exit 4."""
    for exc in output.errors:
        click.echo(f"error: {exc.message}", err=True)
    raise SystemExit(EXIT_OUTPUT if output.errors else code)
