"""Belief stores shared by several robots: one file per backend, all behind ``BeliefStore``.

``sqlite:PATH`` (or a bare path) is the embedded default for robots and processes on one machine;
``postgresql://...`` is for a fleet across machines. Every store is an append-only log of
:class:`~haltnav_agent.planning.belief.Entry` rows with a sequence number; each robot folds the
log into its belief by :func:`~haltnav_agent.planning.belief.supersedes` (later evidence wins,
then the more confident; the map's prior gives way to any evidence), so robots that read the
same log agree whatever order they read it in.
"""

from __future__ import annotations

import itertools
import os
import re
import socket
import time
from pathlib import Path

from haltnav_agent.beliefstore.common import store_label
from haltnav_agent.errors import BeliefStoreError, UserError
from haltnav_agent.planning.belief import BeliefState, Entry
from haltnav_agent.protocols import BeliefStore

__all__ = ["belief_of", "default_writer", "open_store", "parse_duration", "store_label"]


_OPENED = itertools.count(1)


def default_writer() -> str:
    """Who writes, as stored with each entry: ``host:pid``, then ``#n`` for a process's n-th store.

    Two sessions in one process are two robots: each must see the other's entries as news.
    """
    n = next(_OPENED)
    return f"{socket.gethostname()}:{os.getpid()}" + (f"#{n}" if n > 1 else "")


def open_store(spec: str | Path, *, writer: str | None = None) -> BeliefStore:
    """The store ``spec`` names: ``sqlite:PATH``, a bare file path, or a ``postgresql://`` URL.

    Raises:
        BeliefStoreError: It cannot be opened (the message names it and says why).
        DependencyMissing: A postgres URL without psycopg installed.
    """
    text = str(spec)
    who = writer or default_writer()
    if text.startswith(("postgresql://", "postgres://")):
        from haltnav_agent.beliefstore.postgres import PostgresBeliefStore

        return PostgresBeliefStore(text, writer=who)
    path = text[len("sqlite:") :] if text.startswith("sqlite:") else text
    if not path or "://" in path:
        raise BeliefStoreError(
            f"belief store {store_label(text)!r}: give sqlite:PATH, a file path or a "
            "postgresql:// URL",
            store=store_label(text),
        )
    from haltnav_agent.beliefstore.sqlite import SqliteBeliefStore

    return SqliteBeliefStore(path, writer=who)


def belief_of(store: BeliefStore) -> BeliefState:
    """Everything ``store`` holds, folded into one belief (the map's own closures not included)."""
    state = BeliefState()
    for e in store.read(0).entries:
        state.merge(e)
    return state


_UNITS = {"s": 1.0, "m": 60.0, "min": 60.0, "h": 3600.0, "d": 86400.0}


def parse_duration(text: str) -> float:
    """Seconds in ``"90s"``, ``"15m"``/``"15min"``, ``"2h"``, ``"1d"`` or a bare number of seconds.

    Raises:
        UserError: Not such a duration.
    """
    m = re.fullmatch(r"\s*(\d+(?:\.\d*)?)\s*(s|m|min|h|d)?\s*", text)
    if m is None:
        raise UserError(f"duration {text!r}: give a number with s, m, h or d (e.g. 0s, 15m, 2h)")
    return float(m.group(1)) * _UNITS[m.group(2) or "s"]


def expire_store(store: BeliefStore, older_than_s: float, now: float | None = None) -> list[Entry]:
    """Mark every entry in ``store`` observed ``older_than_s`` or more ago uncertain, for all."""
    state = belief_of(store)
    marked = state.expire(older_than_s, time.time() if now is None else now)
    if marked:
        store.write(marked)
    return marked


def clear_store(store: BeliefStore, reason: str, now: float | None = None) -> list[Entry]:
    """Lift every block in ``store`` for all robots (objects seen stay); the entries written."""
    state = belief_of(store)
    t = time.time() if now is None else now
    out: list[Entry] = []
    for e in state.entries():
        if e.kind == "passage_closed":
            state.open_passage(e.target, reason, t)
        elif e.kind == "pair_blocked":
            state.unblock_pair(tuple(e.target.split("|")), reason, t)  # type: ignore[arg-type]
        elif e.kind == "area_blocked":
            state.unblock_area(e.target, reason, t)
        else:
            continue
        out.append(state.current(e.kind, e.target))  # type: ignore[arg-type]
    if out:
        store.write(out)
    return out
