"""CLI commands: ``haltnav belief show|clear|expire STORE`` over a shared belief store."""

from __future__ import annotations

import json

import click

from haltnav_agent.commands.common import fail
from haltnav_agent.errors import HaltnavError

__all__ = ["register"]

_STORE = click.argument("store", metavar="STORE")


@click.group("belief")
def belief_group() -> None:
    """Inspect and manage a shared belief store (sqlite:PATH, a path, or postgresql://...)."""


@belief_group.command("show")
@_STORE
@click.option("--json", "as_json", is_flag=True, help="Print the folded belief as JSON.")
def show_cmd(store: str, as_json: bool) -> None:
    """Print what the store's entries add up to, one entry a line, with age and source."""
    from haltnav_agent.beliefstore import belief_of, open_store

    try:
        s = open_store(store)
        state = belief_of(s)
        s.close()
    except HaltnavError as exc:
        fail(exc)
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
    from haltnav_agent.beliefstore import clear_store, open_store

    try:
        s = open_store(store)
        written = clear_store(s, reason)
        s.close()
    except HaltnavError as exc:
        fail(exc)
    click.echo(f"cleared {len(written)} block(s)")


@belief_group.command("expire")
@_STORE
@click.option(
    "--older-than", "older_than", default="0s", show_default=True, metavar="DURATION",
    help="Entries observed at least this long ago (90s, 15m, 2h, 1d) become uncertain.",
)  # fmt: skip
def expire_cmd(store: str, older_than: str) -> None:
    """Make old entries uncertain, so routes re-probe them (they are not deleted)."""
    from haltnav_agent.beliefstore import expire_store, open_store, parse_duration

    try:
        seconds = parse_duration(older_than)
        s = open_store(store)
        marked = expire_store(s, seconds)
        s.close()
    except HaltnavError as exc:
        fail(exc)
    click.echo(f"expired {len(marked)} entr{'y' if len(marked) == 1 else 'ies'}")


def register(cli: click.Group) -> None:
    """Add this module's commands to the ``haltnav`` group."""
    cli.add_command(belief_group)
