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
    Matcher,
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


def _record(tmp_path: Path, result: str = "route to kitchen") -> Path:
    rec = RecordingLLM(
        ScriptedLLM([("get_route", {"goal": "kitchen"}), ("finish", {"success": True})]),
        meta={"goal": "kitchen"},
    )
    first = rec.complete([SYSTEM, TASK], TOOLS, SETTINGS).message
    rec.complete(_turn2(first, result), TOOLS, SETTINGS)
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


def test_a_number_moved_by_one_percent_still_replays(tmp_path: Path) -> None:
    path = _record(tmp_path, "route to kitchen: 10.9 m, 3 hops")
    for moved in ("10.8", "11.0", "10.79", "11.009"):  # rounding flipped, or within 2 %
        replay = CassetteLLM(path)
        first = replay.complete([SYSTEM, TASK], TOOLS, SETTINGS).message
        replay.complete(_turn2(first, f"route to kitchen: {moved} m, 3 hops"), TOOLS, SETTINGS)
        replay.assert_complete()
    for far, words in (("11.5 m, 3", "'10.9' -> '11.5'"), ("10.9 m, 4", "'3' -> '4'")):
        replay = CassetteLLM(path)
        first = replay.complete([SYSTEM, TASK], TOOLS, SETTINGS).message
        with pytest.raises(CassetteMismatch, match=words):  # 5.5 % off; integers exactly
            replay.complete(_turn2(first, f"route to kitchen: {far} hops"), TOOLS, SETTINGS)
    exact = CassetteLLM(path, matcher=Matcher.exact())
    first = exact.complete([SYSTEM, TASK], TOOLS, SETTINGS).message
    with pytest.raises(CassetteMismatch, match="'10.9' -> '10.8'"):
        exact.complete(_turn2(first, "route to kitchen: 10.8 m, 3 hops"), TOOLS, SETTINGS)


def test_a_changed_word_fails_beside_moved_numbers_with_only_the_word_in_the_diff(
    tmp_path: Path,
) -> None:
    path = _record(tmp_path, "route to kitchen: 10.9 m via (2.5, 7.9)")
    replay = CassetteLLM(path)
    first = replay.complete([SYSTEM, TASK], TOOLS, SETTINGS).message
    with pytest.raises(CassetteMismatch) as info:
        replay.complete(_turn2(first, "route to pantry: 10.8 m via (2.6, 7.9)"), TOOLS, SETTINGS)
    text = str(info.value)
    assert "changed words: 'kitchen:' -> 'pantry:'\n" in text
    assert "+route to pantry: 10.9 m via (2.5, 7.9)" in text  # matched numbers shown as recorded


def test_matcher_numbers() -> None:
    m = Matcher()
    assert m.numbers_match("10.9", "10.8") and m.numbers_match("-0.0", "0.0")
    assert m.numbers_match("1.50e3", "1.52e3") and m.numbers_match("100.00", "101.9")
    assert not m.numbers_match("0.5", "0.7") and not m.numbers_match("10.9", "10.6")
    assert not m.numbers_match("-200014", "-200015")  # ids and counts: exactly
    assert not m.numbers_match("11", "10.9") and not m.numbers_match("1e999999999", "2e999999999")
    assert not Matcher(rel_tol=0.0, last_digit=0).numbers_match("10.9", "10.8")
    assert Matcher(last_digit=3).numbers_match("0.5", "0.7")
    # Words with digits are words; only ASCII digits make numbers.
    assert m.align("L1 call_3 v1.2.3", "L2 call_4 v1.2.4") == "L2 call_4 v1.2.4"
    assert m.align("x² 1.0", "x³ 1.01") == "x³ 1.0"
    assert m.align("cost 10.9 m.", "cost 10.8 m.") == "cost 10.9 m."
    assert m.align("a \x00# 1.0\n", "a 2 1.01\n") == "a 2 1.0\n"  # text that looks like the mask
    huge = "9" * 5000
    assert m.align(f"{huge}.5 x", f"{huge}.4 x") == f"{huge}.5 x"  # no int() digit limit


def test_ignored_paths_and_replaced_text(tmp_path: Path) -> None:
    path = _record(tmp_path)
    m = Matcher(ignore=("data.cost_m", "get_route.arguments.goal"))
    replay = CassetteLLM(path, compare_data=True, matcher=m)
    first = replay.complete([SYSTEM, TASK], TOOLS, SETTINGS).message
    moved = AssistantMessage(
        tool_calls=(ToolCall(id="c", name="get_route", arguments={"goal": "pantry"}),)
    )
    msgs = _turn2(moved)
    msgs[-1] = msgs[-1].model_copy(update={"data": {"cost_m": 40.0}})
    replay.complete(msgs, TOOLS, SETTINGS)
    assert first.tool_calls[0].arguments == {"goal": "kitchen"}
    # A path for another tool leaves get_route's arguments compared.
    other = CassetteLLM(path, matcher=Matcher(ignore=("finish.arguments.goal",)))
    other.complete([SYSTEM, TASK], TOOLS, SETTINGS)
    with pytest.raises(CassetteMismatch, match='"kitchen"}\' -> \'"pantry"}'):
        other.complete(_turn2(moved), TOOLS, SETTINGS)
    stamped = RecordingLLM(ScriptedLLM([("finish", {"success": True})]))
    stamped.complete([SYSTEM, UserMessage(content="at 2026-01-02T03:04:05 go")], TOOLS, SETTINGS)
    stamp = Matcher(replace=((r"\d{4}-\d\d-\d\dT[\d:]+", "<time>"),))
    later = UserMessage(content="at 2027-11-12T13:14:15 go")
    CassetteLLM(stamped.save(tmp_path / "s.json"), matcher=stamp).complete(
        [SYSTEM, later], TOOLS, SETTINGS
    )
    with pytest.raises(CassetteMismatch):
        CassetteLLM(tmp_path / "s.json").complete([SYSTEM, later], TOOLS, SETTINGS)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"ignore": ("pose",)}, "must start with one of arguments, data, parameters"),
        ({"ignore": ("data..x",)}, "empty segment"),
        ({"replace": (("(", "x"),)}, "does not compile"),
        ({"rel_tol": float("nan")}, "rel_tol"),
        ({"last_digit": -1}, "last_digit"),
        ({"last_digit": 0.5}, "last_digit"),
        ({"rel_tol": "2%"}, "rel_tol"),
        ({"ignore": "data.pose"}, "not one string"),
        ({"replace": (("x", 1),)}, "pairs"),
    ],
)
def test_bad_matcher_settings_are_user_errors(kwargs: dict, words: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(UserError, match=words):
        Matcher(**kwargs)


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
