"""The fleet belief store: a PostgreSQL table, with LISTEN/NOTIFY so robots hear of news at once.

Each insert statement fires a trigger that sends its newest sequence number on the channel
``haltnav_belief``; :meth:`PostgresBeliefStore.wait` listens on its own autocommit connection.
A robot that missed notifications (it was disconnected) loses nothing: it reads by sequence
number, and ``wait`` checks the table before it listens.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Sequence
from typing import Any

from haltnav_agent.beliefstore.common import COLUMNS, LogStore, row_of_entry, store_label
from haltnav_agent.errors import DependencyMissing
from haltnav_agent.planning.belief import Entry

__all__ = ["CHANNEL", "PostgresBeliefStore"]

CHANNEL = "haltnav_belief"

_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS belief_log (
    seq BIGSERIAL PRIMARY KEY,
    kind TEXT NOT NULL,
    target TEXT NOT NULL,
    source TEXT NOT NULL,
    at DOUBLE PRECISION NOT NULL,
    confidence DOUBLE PRECISION NOT NULL,
    expires DOUBLE PRECISION,
    reason TEXT NOT NULL,
    x DOUBLE PRECISION,
    y DOUBLE PRECISION,
    level INTEGER,
    writer TEXT NOT NULL
);
CREATE OR REPLACE FUNCTION haltnav_belief_notify() RETURNS trigger AS $$
BEGIN
    PERFORM pg_notify('{CHANNEL}', (SELECT MAX(seq) FROM new_rows)::text);
    RETURN NULL;
END $$ LANGUAGE plpgsql;
DROP TRIGGER IF EXISTS haltnav_belief_notify ON belief_log;
-- One notification per statement, with the newest sequence number it wrote.
CREATE TRIGGER haltnav_belief_notify AFTER INSERT ON belief_log
    REFERENCING NEW TABLE AS new_rows
    FOR EACH STATEMENT EXECUTE FUNCTION haltnav_belief_notify();
"""
# Robots starting at once would race on CREATE TABLE; one advisory lock makes it one at a time.
_SCHEMA_LOCK = 0x68616C74

_INSERT = f"INSERT INTO belief_log ({', '.join(COLUMNS)}, writer) VALUES "
_CHUNK = 2000
_ROW = f"({', '.join(['%s'] * (len(COLUMNS) + 1))})"
_SELECT = f"SELECT seq, {', '.join(COLUMNS)}, writer FROM belief_log WHERE seq > %s ORDER BY seq"


def _psycopg() -> Any:
    try:
        import psycopg
    except ImportError:
        raise DependencyMissing("psycopg", "postgres", "A postgresql:// belief store") from None
    return psycopg


class PostgresBeliefStore(LogStore):
    """A belief log in a PostgreSQL database.

    Args:
        url: A ``postgresql://`` connection URL.
        writer: Who writes (stored with each entry).
        connect_timeout_s: How long to wait for the server.

    Raises:
        BeliefStoreError: The server cannot be reached or the table cannot be made.
        DependencyMissing: psycopg is not installed.
    """

    _hint = "check the URL and that the server runs"

    def __init__(self, url: str, *, writer: str, connect_timeout_s: float = 10.0) -> None:
        self._pg = _psycopg()
        self._db_errors = self._pg.Error
        self.url = url
        self.writer = writer
        self._label = store_label(url)
        self._timeout = connect_timeout_s
        self._listen: Any = None
        try:
            self._db = self._pg.connect(
                url, autocommit=True, connect_timeout=int(connect_timeout_s)
            )
            with self._db.transaction():
                self._db.execute("SELECT pg_advisory_xact_lock(%s)", (_SCHEMA_LOCK,))
                if self._db.execute("SELECT to_regclass('belief_log')").fetchone()[0] is None:
                    self._db.execute(_SCHEMA)
        except self._pg.Error as exc:
            raise self._error("cannot open", exc) from None

    def write(self, entries: Sequence[Entry]) -> int:
        """Append ``entries`` in one transaction; the sequence number of the last one.

        Raises:
            BeliefStoreError: The write failed (nothing of it is kept).
        """
        if not entries:
            return self.last_seq()
        rows = [row_of_entry(e, self.writer) for e in entries]
        seqs: list[int] = []
        try:
            # One statement per chunk (a statement takes at most 65535 parameters); a small
            # write is one autocommitted statement, one round trip to the server.
            with self._db.transaction() if len(rows) > _CHUNK else contextlib.nullcontext():
                for i in range(0, len(rows), _CHUNK):
                    part = rows[i : i + _CHUNK]
                    sql = _INSERT + ", ".join([_ROW] * len(part)) + " RETURNING seq"
                    got = self._db.execute(sql, [v for r in part for v in r]).fetchall()
                    seqs += [int(s[0]) for s in got]
        except self._pg.Error as exc:
            raise self._error("cannot write to", exc) from None
        return max(seqs)

    def _rows(self, after: int) -> list[Sequence[Any]]:
        return list(self._db.execute(_SELECT, (after,)).fetchall())

    def last_seq(self) -> int:
        """The sequence number of the newest entry (0 for an empty store)."""
        return int(self._db.execute("SELECT COALESCE(MAX(seq), 0) FROM belief_log").fetchone()[0])

    def wait(self, after: int, timeout_s: float) -> bool:
        """Block until an entry past ``after`` exists (True) or ``timeout_s`` passes (False).

        Raises:
            BeliefStoreError: The listening connection failed.
        """
        deadline = time.monotonic() + timeout_s
        try:
            if self._listen is None:
                self._listen = self._pg.connect(
                    self.url, autocommit=True, connect_timeout=int(self._timeout)
                )
                self._listen.execute(f"LISTEN {CHANNEL}")
            # Listening first, then looking: a row committed in between is seen either way.
            if self.last_seq() > after:
                return True
            while (left := deadline - time.monotonic()) > 0:
                for n in self._listen.notifies(timeout=left, stop_after=1):
                    if int(n.payload) > after:
                        return True
            return False
        except self._pg.Error as exc:
            raise self._error("cannot listen on", exc) from None

    def close(self) -> None:
        """Close the connections."""
        for conn in (self._listen, self._db):
            if conn is not None:
                conn.close()
