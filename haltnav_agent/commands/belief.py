"""CLI commands: ``haltnav belief show|clear|expire STORE`` over a shared belief store."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import TYPE_CHECKING, TypeVar

import click

from haltnav_agent.commands.common import fail
from haltnav_agent.errors import HaltnavError

if TYPE_CHECKING:
    from haltnav_agent.protocols import BeliefStore

__all__ = ["register"]

T = TypeVar("T")

_STORE = click.argument("store", metavar="STORE")


@click.group("belief")
def belief_group() -> None:
    """Inspect and manage a shared belief store (sqlite:PATH, a path, or postgresql://...)."""


def _with_store(store: str, fn: Callable[[BeliefStore], T]) -> T:
    """``fn`` on the opened store, closed after; a bad store is a usage error naming it."""
    from haltnav_agent.beliefstore import open_store

    try:
        s = open_store(store)
        try:
            return fn(s)
        finally:
            s.close()
    except HaltnavError as exc:
        fail(exc)


@belief_group.command("show")
@_STORE
@click.option("--json", "as_json", is_flag=True, help="Print the folded belief as JSON.")
def show_cmd(store: str, as_json: bool) -> None:
    """Print what the store's entries add up to, one entry a line, with age and source."""
    from haltnav_agent.beliefstore import belief_of

    state = _with_store(store, belief_of)
    if as_json:
        click.echo(json.dumps(state.to_dict(), indent=2, sort_keys=True))
        return
    entries = state.entries()
    for e in entries:
        click.echo(e.describe())
    if not entries:
        click.echo("no entries")


@belief_group.command("clear")
@_STORE
@click.option("--reason", default="cleared by operator", show_default=True)
def clear_cmd(store: str, reason: str) -> None:
    """Lift every block for every robot (objects seen stay); the log keeps the history."""
    from haltnav_agent.beliefstore import clear_store

    written = _with_store(store, lambda s: clear_store(s, reason))
    click.echo(f"cleared {len(written)} block(s)")


@belief_group.command("expire")
@_STORE
@click.option(
    "--older-than", "older_than", default="0s", show_default=True, metavar="DURATION",
    help="Entries observed at least this long ago (90s, 15m, 2h, 1d) become uncertain.",
)  # fmt: skip
def expire_cmd(store: str, older_than: str) -> None:
    """Make old entries uncertain, so routes re-probe them (they are not deleted)."""
    from haltnav_agent.beliefstore import expire_store, parse_duration

    try:
        seconds = parse_duration(older_than)
    except HaltnavError as exc:
        fail(exc)
    marked = _with_store(store, lambda s: expire_store(s, seconds))
    click.echo(f"expired {len(marked)} entr{'y' if len(marked) == 1 else 'ies'}")


def register(cli: click.Group) -> None:
    """Add this module's commands to the ``haltnav`` group."""
    cli.add_command(belief_group)
