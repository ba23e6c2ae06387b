"""Prompt kit units: cassettes (record, replay, divergence, live model) and snapshot folders."""

from __future__ import annotations

from pathlib import Path

import pytest

from haltnav_agent.errors import UserError
from haltnav_agent.messages import (
    AssistantMessage,
    LLMSettings,
    SystemMessage,
    ToolCall,
    ToolResultMessage,
    ToolSpec,
    UserMessage,
)
from haltnav_agent.promptkit import (
    Cassette,
    CassetteLLM,
    CassetteMismatch,
    RecordingLLM,
    compare_snapshots,
    word_changes,
    write_snapshots,
)
from haltnav_agent.testing import ScriptedLLM

TOOLS = (ToolSpec(name="get_route", description="Route.", parameters={"type": "object"}),)
SETTINGS = LLMSettings()
SYSTEM = SystemMessage(content="You drive a robot.")
TASK = UserMessage(content="GOAL: kitchen")


def _turn2(first: AssistantMessage, text: str = "route to kitchen") -> list:  # type: ignore[type-arg]
    call = first.tool_calls[0]
    result = ToolResultMessage(
        tool_call_id=call.id, name=call.name, content=text, data={"cost_m": 3.0}
    )
    return [SYSTEM, TASK, first, result]


def _record(tmp_path: Path) -> Path:
    rec = RecordingLLM(
        ScriptedLLM([("get_route", {"goal": "kitchen"}), ("finish", {"success": True})]),
        meta={"goal": "kitchen"},
    )
    first = rec.complete([SYSTEM, TASK], TOOLS, SETTINGS).message
    rec.complete(_turn2(first), TOOLS, SETTINGS)
    return rec.save(tmp_path / "c.json")


def test_record_then_replay_round_trip(tmp_path: Path) -> None:
    path = _record(tmp_path)
    loaded = Cassette.load(path)
    assert loaded.meta == {"goal": "kitchen"} and len(loaded.interactions) == 2
    assert loaded.interactions[1].messages[0] == SYSTEM  # shared rows rebuilt
    replay = CassetteLLM(path)
    first = replay.complete([SYSTEM, TASK], TOOLS, SETTINGS)
    assert first.message.tool_calls[0].name == "get_route"
    second = replay.complete(_turn2(first.message), TOOLS, SETTINGS)
    assert second.message.tool_calls[0].arguments == {"success": True}
    replay.assert_complete()
    assert path.read_text().count("You drive a robot.") == 1  # stored once


def test_a_changed_prompt_fails_with_a_word_diff(tmp_path: Path) -> None:
    replay = CassetteLLM(_record(tmp_path))
    with pytest.raises(CassetteMismatch) as info:
        replay.complete([SystemMessage(content="You steer a robot."), TASK], TOOLS, SETTINGS)
    text = str(info.value)
    assert "model call 1 of 2: the request differs" in text
    assert "-You drive a robot." in text and "+You steer a robot." in text
    assert "'drive' -> 'steer'" in text and "--update-prompts" in text


def test_a_changed_tool_schema_or_result_fails(tmp_path: Path) -> None:
    path = _record(tmp_path)
    changed = (TOOLS[0].model_copy(update={"description": "The route."}),)
    with pytest.raises(CassetteMismatch, match="'Route.' -> 'The route.'"):
        CassetteLLM(path).complete([SYSTEM, TASK], changed, SETTINGS)
    replay = CassetteLLM(path)
    first = replay.complete([SYSTEM, TASK], TOOLS, SETTINGS).message
    with pytest.raises(CassetteMismatch, match="'kitchen' -> 'pantry'"):
        replay.complete(_turn2(first, "route to pantry"), TOOLS, SETTINGS)


def test_structured_data_is_compared_only_when_asked(tmp_path: Path) -> None:
    path = _record(tmp_path)
    for compare, fails in ((False, False), (True, True)):
        replay = CassetteLLM(path, compare_data=compare)
        first = replay.complete([SYSTEM, TASK], TOOLS, SETTINGS).message
        msgs = _turn2(first)
        msgs[-1] = msgs[-1].model_copy(update={"data": {"cost_m": 4.0}})
        if fails:
            with pytest.raises(CassetteMismatch, match="cost_m"):
                replay.complete(msgs, TOOLS, SETTINGS)
        else:
            replay.complete(msgs, TOOLS, SETTINGS)


def test_too_many_or_too_few_calls_fail(tmp_path: Path) -> None:
    replay = CassetteLLM(_record(tmp_path))
    with pytest.raises(CassetteMismatch, match="ended after 0 of 2"):
        replay.assert_complete()
    first = replay.complete([SYSTEM, TASK], TOOLS, SETTINGS).message
    replay.complete(_turn2(first), TOOLS, SETTINGS)
    with pytest.raises(CassetteMismatch, match="only 2 calls"):
        replay.complete([SYSTEM, TASK], TOOLS, SETTINGS)


def test_live_model_tool_calls_are_checked(tmp_path: Path) -> None:
    path = _record(tmp_path)
    same = CassetteLLM(path, live=ScriptedLLM([("get_route", {"goal": "kitchen"})]))
    got = same.complete([SYSTEM, TASK], TOOLS, SETTINGS)
    assert got.model == "scripted"
    other = CassetteLLM(path, live=ScriptedLLM([("get_route", {"goal": "garage"})]))
    with pytest.raises(CassetteMismatch, match="the model's tool calls differ") as info:
        other.complete([SYSTEM, TASK], TOOLS, SETTINGS)
    assert """'"kitchen"}' -> '"garage"}'""" in str(info.value)


def test_call_ids_do_not_count(tmp_path: Path) -> None:
    replay = CassetteLLM(_record(tmp_path))
    first = replay.complete([SYSTEM, TASK], TOOLS, SETTINGS).message
    renamed = AssistantMessage(
        tool_calls=(ToolCall(id="other", name="get_route", arguments={"goal": "kitchen"}),)
    )
    replay.complete(_turn2(renamed), TOOLS, SETTINGS)
    assert first.tool_calls[0].id != "other"


def test_bad_cassette_files(tmp_path: Path) -> None:
    with pytest.raises(UserError, match="cannot read cassette"):
        Cassette.load(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "haltnav-cassette", "version": 1, "messages": [], "tools": []}')
    with pytest.raises(UserError, match="interactions"):
        Cassette.load(bad)


def test_word_changes() -> None:
    assert word_changes("Leave the room", "Exit the room") == ["'Leave' -> 'Exit'"]
    assert word_changes("a b c", "a c") == ["-'b'"]
    assert word_changes("a c", "a b c") == ["+'b'"]
    assert word_changes("same", "same") == []


def test_snapshot_folder_compare_and_update(tmp_path: Path) -> None:
    folder = tmp_path / "snap"
    rendered = {"s/a.txt": "one\ntwo\n", "s/b.txt": "x\n"}
    first = compare_snapshots(rendered, folder)
    assert first.status == "changed" and first.missing == ("s/a.txt", "s/b.txt")
    assert write_snapshots(rendered, folder).status == "updated"
    assert compare_snapshots(rendered, folder).status == "match"
    (folder / "s" / "old.txt").write_text("gone\n")
    changed = compare_snapshots({"s/a.txt": "one\n2\n", "s/b.txt": "x\n"}, folder)
    assert changed.changed == ("s/a.txt",) and changed.stale == ("s/old.txt",)
    assert "-two\n+2\n" in changed.diff and "'two' -> '2'" in changed.diff
    msg = changed.message("make accept")
    assert "no longer rendered: s/old.txt" in msg and "make accept" in msg
    write_snapshots({"s/a.txt": "one\n2\n", "s/b.txt": "x\n"}, folder)
    assert not (folder / "s" / "old.txt").exists()
