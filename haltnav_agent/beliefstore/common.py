"""What the store backends share: the row layout and its conversion to entries."""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

from haltnav_agent.errors import BeliefStoreError
from haltnav_agent.planning.belief import Entry, StoreBatch

__all__ = ["COLUMNS", "LogStore", "entry_of_row", "row_of_entry", "store_label"]

COLUMNS = ("kind", "target", "source", "at", "confidence", "expires", "reason", "x", "y", "level")
"""The entry columns, in insert order (``seq`` and ``writer`` come on top)."""

# Observations another robot made reach this one as "another robot"; an operator's or the map's
# entries keep their source, since that is who decided them.
_RELAYED = frozenset({"halt", "collision", "detector"})


def store_label(spec: str) -> str:
    """``spec`` with any password in a URL hidden, for messages."""
    return re.sub(r"(://[^:/@]+:)[^@]*@", r"\1***@", spec)


def row_of_entry(e: Entry, writer: str) -> tuple[Any, ...]:
    """One insert row: the entry's columns, then the writer."""
    ev = e.evidence
    x, y, lv = ev.where if ev.where is not None else (None, None, None)
    return (
        e.kind,
        e.target,
        ev.source,
        ev.at,
        ev.confidence,
        ev.expires,
        ev.reason,
        x,
        y,
        lv,
        writer,
    )


def entry_of_row(row: Sequence[Any], me: str) -> Entry:
    """An entry from ``(seq, *COLUMNS, writer)``; another writer's observations are relayed.

    Raises:
        ValueError, KeyError, TypeError: The row is not an entry (a corrupted store).
    """
    _seq, kind, target, source, at, conf, exp, reason, x, y, lv, writer = row
    if writer != me and source in _RELAYED:
        reason = f"{writer} ({source}): {reason}" if reason else f"{writer} ({source})"
        source = "robot"
    d: dict[str, Any] = {
        "kind": kind,
        "target": target,
        "source": source,
        "at": at,
        "confidence": conf,
        "expires": exp,
        "reason": reason,
    }
    if x is not None:
        d["where"] = [x, y, lv]
    return Entry.from_dict(d)


class LogStore:
    """What both backends do the same way around their own SQL: reading and naming errors.

    A backend sets ``writer`` and ``_label`` and supplies :meth:`_rows`, :meth:`last_seq` and
    ``_db_errors`` (its driver's exception base).
    """

    writer: str
    _label: str
    _db_errors: type[Exception] | tuple[type[Exception], ...] = ()
    _hint = "check the store"

    def _rows(self, after: int) -> list[Sequence[Any]]:
        raise NotImplementedError

    def _error(self, what: str, exc: Exception) -> BeliefStoreError:
        why = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        return BeliefStoreError(
            f"{what} belief store {self._label}: {why}; {self._hint}", store=self._label
        )

    def read(self, after: int = 0) -> StoreBatch:
        """Entries appended after sequence number ``after``, oldest first.

        Raises:
            BeliefStoreError: The store cannot be read or holds a row that is not an entry.
        """
        try:
            rows = self._rows(after)
            entries = tuple(entry_of_row(r, self.writer) for r in rows)
        except self._db_errors as exc:
            raise self._error("cannot read", exc) from None
        except (ValueError, KeyError, TypeError) as exc:
            raise self._error("a corrupted row in", exc) from None
        return StoreBatch("ok", entries, int(rows[-1][0]) if rows else after)
