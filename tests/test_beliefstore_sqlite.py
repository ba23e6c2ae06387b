from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest
from belief_store_support import (
    a_waiting_robot_hears_of_news_within_a_second,
    concurrent_writers_lose_nothing,
    second_robot_routes_around_the_first_ones_halt,
)

from haltnav_agent.beliefstore import open_store
from haltnav_agent.beliefstore.sqlite import SqliteBeliefStore
from haltnav_agent.errors import BeliefStoreError
from haltnav_agent.planning.belief import Entry, Evidence
from haltnav_agent.protocols import BeliefStore


def test_four_processes_writing_a_thousand_entries_each_lose_none(tmp_path: Path) -> None:
    concurrent_writers_lose_nothing(f"sqlite:{tmp_path / 'b.db'}")
    assert sqlite3.connect(tmp_path / "b.db").execute("PRAGMA journal_mode").fetchone() == ("wal",)


def test_robot_b_in_another_process_routes_around_robot_a_halt(tmp_path: Path) -> None:
    second_robot_routes_around_the_first_ones_halt(str(tmp_path / "b.db"), tmp_path / "cache")


def test_a_waiting_robot_wakes_when_another_writes(tmp_path: Path) -> None:
    a_waiting_robot_hears_of_news_within_a_second(f"sqlite:{tmp_path / 'b.db'}")


def test_store_reads_by_sequence_and_relays_other_writers(tmp_path: Path) -> None:
    path = tmp_path / "sub" / "b.db"
    a = open_store(f"sqlite:{path}", writer="a")
    assert isinstance(a, SqliteBeliefStore) and isinstance(a, BeliefStore)
    ev = Evidence("seen", 5.0, "detector", 0.8, 9.0, (1.0, 2.0, 1))
    first = a.write([Entry("object_seen", "A|cup", ev)])
    a.write([Entry("area_blocked", "C", Evidence("wet", 6.0, "operator"))])
    assert [e.evidence for e in a.read(0).entries] == [ev, Evidence("wet", 6.0, "operator")]
    assert [e.target for e in a.read(first).entries] == ["C"]
    b = open_store(path, writer="b")
    relayed = b.read(0).entries
    assert (
        relayed[0].evidence.source == "robot" and relayed[0].evidence.reason == "a (detector): seen"
    )
    assert relayed[1].evidence.source == "operator"  # an operator's decision stays one


def test_bad_stores_are_named_and_a_failed_write_keeps_nothing(tmp_path: Path) -> None:
    junk = tmp_path / "junk.db"
    junk.write_bytes(b"not a database at all" * 100)
    with pytest.raises(BeliefStoreError, match=r"sqlite:.*junk.db.*SQLite file"):
        open_store(f"sqlite:{junk}")
    with pytest.raises(BeliefStoreError, match="give sqlite:PATH"):
        open_store("http://example.org/belief")
    store = open_store(tmp_path / "b.db")
    bad = Entry("passage_closed", "P", Evidence("x", 1.0))
    # A row that cannot be bound fails the whole transaction: the good entry before it is gone too.
    with pytest.raises(BeliefStoreError, match="cannot write"):
        store.write([bad, Entry("passage_closed", "Q", Evidence(object(), 1.0))])  # type: ignore[arg-type]
    assert store.read(0).entries == ()
