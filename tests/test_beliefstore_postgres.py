from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from belief_store_support import (
    a_waiting_robot_hears_of_news_within_a_second,
    concurrent_writers_lose_nothing,
    second_robot_routes_around_the_first_ones_halt,
)
from pg_support import fresh_database, postgres_server

pytest.importorskip("psycopg", reason="the postgres extra (psycopg) is not installed")

from haltnav_agent.beliefstore import open_store  # noqa: E402
from haltnav_agent.beliefstore.postgres import PostgresBeliefStore  # noqa: E402
from haltnav_agent.errors import BeliefStoreError  # noqa: E402
from haltnav_agent.planning.belief import Entry, Evidence  # noqa: E402


@pytest.fixture(scope="module")
def server() -> Iterator[str]:
    with postgres_server() as url:
        yield url


@pytest.fixture
def db(server: str, request: pytest.FixtureRequest) -> str:
    return fresh_database(server, f"t{abs(hash(request.node.name)) % 10**8}")


def test_four_processes_writing_a_thousand_entries_each_lose_none(db: str) -> None:
    concurrent_writers_lose_nothing(db)


def test_robot_b_in_another_process_routes_around_robot_a_halt(db: str, tmp_path: Path) -> None:
    second_robot_routes_around_the_first_ones_halt(db, tmp_path / "cache")


def test_listen_notify_wakes_a_waiting_robot_within_a_second(db: str) -> None:
    a_waiting_robot_hears_of_news_within_a_second(db)


def test_entries_round_trip_exactly_and_two_stores_share_one_table(db: str) -> None:
    a = open_store(db, writer="a")
    assert isinstance(a, PostgresBeliefStore)
    ev = Evidence("seen", 5.25, "operator", 0.8, 9.5, (1.5, -2.0, 3))
    last = a.write(
        [Entry("object_seen", "A|cup", ev), Entry("area_open", "C", Evidence("ok", 6.0))]
    )
    b = open_store(db, writer="b")  # the schema exists: no second CREATE
    assert [e.evidence for e in b.read(0).entries] == [ev, Evidence("ok", 6.0)]
    assert b.read(last).entries == () and b.read(last).last_seq == last


def test_an_unreachable_server_is_named_without_its_password(server: str) -> None:
    port = server.rsplit(":", 1)[1].split("/")[0]
    bad = f"postgresql://postgres:secret@127.0.0.1:{port}/no_such_db"
    with pytest.raises(BeliefStoreError, match=r"postgres:\*\*\*@.*no_such_db") as info:
        open_store(bad)
    assert "secret" not in str(info.value)


def test_a_write_larger_than_one_statement_takes_is_one_transaction(db: str) -> None:
    store = open_store(db, writer="a")
    where = (0.0, 0.0, 1)
    many = [Entry("object_seen", f"A|o{i}", Evidence("", 1.0, where=where)) for i in range(2100)]
    assert store.write(many) == 2100
    # A row PostgreSQL refuses (a NUL in text) in the second chunk takes the first back too.
    bad = Entry("object_seen", "A|x", Evidence("nul \x00", 1.0, where=where))
    with pytest.raises(BeliefStoreError, match="cannot write"):
        store.write([*many, bad])
    assert len(store.read(0).entries) == 2100
