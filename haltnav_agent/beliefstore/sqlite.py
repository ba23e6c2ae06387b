"""The embedded belief store: one SQLite file in WAL mode, shared by processes on one machine.

Every write is one ``BEGIN IMMEDIATE`` transaction: it takes the write lock up front, so a
writer that must wait for another waits (busy timeout) instead of failing on a stale snapshot,
and concurrent writers lose nothing. SQLite cannot tell other processes about a commit, so
:meth:`SqliteBeliefStore.wait` polls the log's last sequence number.
"""

from __future__ import annotations

import sqlite3
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from haltnav_agent.beliefstore.common import COLUMNS, LogStore, row_of_entry
from haltnav_agent.planning.belief import Entry

__all__ = ["SqliteBeliefStore"]

_HINT = "give a writable SQLite file made by haltnav (or a new path)"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS belief_log (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    kind TEXT NOT NULL,
    target TEXT NOT NULL,
    source TEXT NOT NULL,
    at REAL NOT NULL,
    confidence REAL NOT NULL,
    expires REAL,
    reason TEXT NOT NULL,
    x REAL,
    y REAL,
    level INTEGER,
    writer TEXT NOT NULL
)
"""
_INSERT = (
    f"INSERT INTO belief_log ({', '.join(COLUMNS)}, writer) "
    f"VALUES ({', '.join('?' * (len(COLUMNS) + 1))})"
)
_SELECT = f"SELECT seq, {', '.join(COLUMNS)}, writer FROM belief_log WHERE seq > ? ORDER BY seq"


class SqliteBeliefStore(LogStore):
    """A belief log in one SQLite file.

    Args:
        path: The file (made, with its folder, if missing).
        writer: Who writes (stored with each entry).
        busy_timeout_s: How long a writer waits for another's lock.
        poll_s: How often :meth:`wait` looks for new entries.

    Raises:
        BeliefStoreError: The file cannot be opened or is not a belief store.
    """

    _hint = _HINT

    def __init__(
        self,
        path: str | Path,
        *,
        writer: str,
        busy_timeout_s: float = 30.0,
        poll_s: float = 0.05,
    ) -> None:
        self.path = Path(path)
        self.writer = writer
        self.poll_s = poll_s
        self._label = f"sqlite:{self.path}"
        self._db_errors = sqlite3.Error
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            # isolation_level=None: no implicit deferred BEGIN; each write says BEGIN IMMEDIATE.
            self._db = sqlite3.connect(self.path, timeout=busy_timeout_s, isolation_level=None)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._db.execute(_SCHEMA)
            self._db.execute("SELECT seq FROM belief_log LIMIT 1").fetchall()
        except (OSError, sqlite3.Error) as exc:
            raise self._error("cannot open", exc) from None

    def write(self, entries: Sequence[Entry]) -> int:
        """Append ``entries`` in one transaction; the sequence number of the last one.

        Raises:
            BeliefStoreError: The write failed (nothing of it is kept).
        """
        rows = [row_of_entry(e, self.writer) for e in entries]
        try:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                self._db.executemany(_INSERT, rows)
                (last,) = self._db.execute(
                    "SELECT COALESCE(MAX(seq), 0) FROM belief_log"
                ).fetchone()
                self._db.execute("COMMIT")
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
        except sqlite3.Error as exc:
            raise self._error("cannot write to", exc) from None
        return int(last)

    def _rows(self, after: int) -> list[Sequence[Any]]:
        return list(self._db.execute(_SELECT, (after,)).fetchall())

    def last_seq(self) -> int:
        """The sequence number of the newest entry (0 for an empty store)."""
        (last,) = self._db.execute("SELECT COALESCE(MAX(seq), 0) FROM belief_log").fetchone()
        return int(last)

    def wait(self, after: int, timeout_s: float) -> bool:
        """Poll until an entry past ``after`` exists (True) or ``timeout_s`` passes (False)."""
        deadline = time.monotonic() + timeout_s
        while True:
            if self.last_seq() > after:
                return True
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            time.sleep(min(self.poll_s, left))

    def close(self) -> None:
        """Close the connection."""
        self._db.close()
