"""``haltnav belief show|clear|expire`` and ``--belief`` on run, chat and mcp."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from haltnav_agent.beliefstore import belief_of, open_store, parse_duration
from haltnav_agent.cli import cli
from haltnav_agent.errors import UserError
from haltnav_agent.planning.belief import Entry, Evidence


def _store(tmp_path: Path) -> str:
    path = tmp_path / "b.db"
    s = open_store(path, writer="robot-a")
    now = time.time()
    s.write([
        Entry("passage_closed", "P1", Evidence("depth: blocked", now - 3 * 3600, "halt")),
        Entry("pair_blocked", "A|p|q", Evidence("trolley", now - 120, "collision")),
        Entry("area_blocked", "K", Evidence("wet floor", now - 30, "operator")),
        Entry("object_seen", "K|mug", Evidence("", now - 30, "detector", where=(1.0, 2.0, 1))),
    ])  # fmt: skip
    s.close()
    return str(path)


def test_show_lists_every_entry_with_age_and_source(tmp_path: Path) -> None:
    path = _store(tmp_path)
    out = CliRunner().invoke(cli, ["belief", "show", f"sqlite:{path}"])
    assert out.exit_code == 0, out.output
    lines = out.output.splitlines()
    assert "passage P1 closed 3.0 h ago, another robot: robot-a (halt): depth: blocked" in lines
    assert "pair p~q in A blocked 2 min ago, another robot: robot-a (collision): trolley" in lines
    assert "area K blocked just now, operator: wet floor" in lines
    assert (
        "object mug in K at (1.0, 2.0) L1 seen just now, another robot: robot-a (detector)" in lines
    )
    data = json.loads(CliRunner().invoke(cli, ["belief", "show", path, "--json"]).output)
    assert set(data["closed"]) == {"P1"} and data["objects"]["K|mug"]["where"] == [1.0, 2.0, 1]


def test_expire_marks_old_entries_uncertain_for_every_reader(tmp_path: Path) -> None:
    path = _store(tmp_path)
    out = CliRunner().invoke(cli, ["belief", "expire", path, "--older-than", "1h"])
    assert out.exit_code == 0 and out.output.strip() == "expired 1 entry"
    state = belief_of(open_store(path))
    now = time.time()
    assert state.closed["P1"].uncertain(now) and not state.blocked_areas["K"].uncertain(now)
    assert (
        "closed 3.0 h ago, another robot, uncertain"
        in CliRunner().invoke(cli, ["belief", "show", path]).output
    )
    out = CliRunner().invoke(cli, ["belief", "expire", path, "--older-than", "0s"])
    assert out.output.strip() == "expired 3 entries"  # the uncertain one is not marked again
    bad = CliRunner().invoke(cli, ["belief", "expire", path, "--older-than", "soon"])
    assert bad.exit_code == 2 and "duration 'soon'" in bad.output


def test_clear_lifts_every_block_and_keeps_objects(tmp_path: Path) -> None:
    path = _store(tmp_path)
    out = CliRunner().invoke(cli, ["belief", "clear", path, "--reason", "building reopened"])
    assert out.exit_code == 0 and out.output.strip() == "cleared 3 block(s)"
    state = belief_of(open_store(path))
    assert not state.closed and not state.blocked_pairs and not state.blocked_areas
    assert state.seen_open["P1"].reason == "building reopened" and "K|mug" in state.objects
    assert len(open_store(path).read(0).entries) == 7  # the log keeps what was cleared


def test_a_bad_store_is_a_usage_error_naming_it(tmp_path: Path) -> None:
    junk = tmp_path / "junk.db"
    junk.write_text("not sqlite" * 200)
    out = CliRunner().invoke(cli, ["belief", "show", f"sqlite:{junk}"])
    assert out.exit_code == 2 and f"sqlite:{junk}" in out.output
    assert "--belief STORE" in CliRunner().invoke(cli, ["mcp", "--help"]).output
    assert "--belief STORE" in CliRunner().invoke(cli, ["chat", "--help"]).output


def test_durations() -> None:
    assert [parse_duration(t) for t in ("0s", "90", "15m", "15min", "2h", "1.5d")] == [
        0.0, 90.0, 900.0, 900.0, 7200.0, 129600.0,
    ]  # fmt: skip
    with pytest.raises(UserError):
        parse_duration("-1s")
