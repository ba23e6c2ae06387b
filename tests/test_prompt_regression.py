"""Pins the project's own prompts: rendered-prompt snapshots and a replayed episode cassette.

A changed template, tool schema, renderer or loop fails here with a diff naming the changed
words. Accept an intended change with:

    pytest tests/test_prompt_regression.py --update-prompts
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path
from typing import Any

import pytest

from haltnav_agent.agent.compose import build_sim_session
from haltnav_agent.agent.llm.route_following import RouteFollowingLLM
from haltnav_agent.agent.navigator import NavigatorConfig
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.promptkit import (
    CassetteLLM,
    CassetteMismatch,
    compare_snapshots,
    render_map_prompts,
)
from haltnav_agent.pytest_plugin import PromptCassettes
from haltnav_agent.resources import bundled_map, prompts_dir

PINNED = ("home_apartment", "office_floor")
SNAPSHOTS = Path(__file__).parent / "prompt_snapshots"
CASSETTE = "home_apartment_route_detour"
# A closed bedroom door on the way: the episode halts, invalidates it and detours.
EPISODE: dict[str, Any] = {
    "goal": "master_bedroom",
    "start": "living_room",
    "obstacles": ("-200014",),
}


@pytest.mark.parametrize("name", PINNED)
def test_rendered_prompts_match_snapshots(name: str, prompt_snapshot: Any) -> None:
    prompt_snapshot.assert_match(name, render_map_prompts(load_map(bundled_map(name))))


def _episode(llm: Any, prompts: Path | None = None) -> Any:
    m = load_map(bundled_map("home_apartment"))
    config = NavigatorConfig(prompts_dir=prompts) if prompts else None
    session = build_sim_session(
        m, llm=llm(m) if callable(llm) else llm, obstacles=EPISODE["obstacles"], config=config
    )
    return session.navigator.run(EPISODE["goal"], start=EPISODE["start"])


def test_route_following_episode_replays_from_cassette(prompt_cassette: PromptCassettes) -> None:
    m = load_map(bundled_map("home_apartment"))
    llm = prompt_cassette.llm(CASSETTE, RouteFollowingLLM(m), meta=dict(EPISODE))
    ep = _episode(llm)
    assert ep.success, ep.message
    assert ep.halts >= 1 and "-200014" in ep.invalidated
    if isinstance(llm, CassetteLLM):
        llm.assert_complete()
        assert llm.calls == ep.llm_calls


def _edited_prompts(tmp_path: Path, name: str, old: str, new: str) -> Path:
    folder = tmp_path / "prompts"
    shutil.copytree(prompts_dir(), folder)
    path = folder / name
    text = path.read_text(encoding="utf-8")
    assert text.count(old) == 1
    path.write_text(text.replace(old, new), encoding="utf-8")
    return folder


def test_one_changed_word_fails_the_snapshot_with_a_diff_naming_it(tmp_path: Path) -> None:
    edited = _edited_prompts(tmp_path, "system.md", "Write a short", "Write a brief")
    m = load_map(bundled_map("home_apartment"))
    report = compare_snapshots(
        render_map_prompts(m, prompts_dir=edited), SNAPSHOTS / "home_apartment"
    )
    assert not report.ok
    assert report.changed == ("start/system.md", "after_halt/system.md")
    assert (
        '-  the goal once the robot is in the goal area (goal="goal"). Write a short instruction'
        in report.diff
    )
    assert "'short' -> 'brief'" in report.diff
    assert "--update-prompts" in report.message()


def test_one_changed_word_fails_the_cassette_with_a_diff_naming_it(tmp_path: Path) -> None:
    edited = _edited_prompts(tmp_path, "system.md", "Write a short", "Write a brief")
    llm = CassetteLLM(SNAPSHOTS / "cassettes" / f"{CASSETTE}.json")
    with pytest.raises(CassetteMismatch) as info:
        _episode(llm, prompts=edited)
    text = str(info.value)
    assert "model call 1 of" in text and "the request differs" in text
    assert "--update-prompts" in text
    assert "'short' -> 'brief'" in text


_DECIMAL = re.compile(r"(?<![\w.])-?[0-9]+\.([0-9]+)")


def _moved_one_percent(cassette: Any) -> Any:
    """The cassette with every decimal number in every recorded message moved up by 1 %."""
    from haltnav_agent.promptkit import Cassette, Interaction

    def move(text: str | None) -> str | None:
        if text is None:
            return None
        return _DECIMAL.sub(lambda m: f"{float(m.group()) * 1.01:.{len(m.group(1))}f}", text)

    def edit(msg: Any) -> Any:
        return msg.model_copy(update={"content": move(msg.content)}) if msg.content else msg

    items = [
        Interaction(tuple(edit(m) for m in i.messages), i.tools, i.response)
        for i in cassette.interactions
    ]
    return Cassette(items, cassette.meta)


def test_the_cassette_replays_with_every_recorded_number_moved_by_one_percent() -> None:
    from haltnav_agent.promptkit import Cassette

    full = Cassette.load(SNAPSHOTS / "cassettes" / f"{CASSETTE}.json")
    moved = _moved_one_percent(full)
    assert moved.interactions[2].messages != full.interactions[2].messages  # 10.9 m -> 11.0 m
    llm = CassetteLLM(moved)
    ep = _episode(llm)
    assert ep.success and "-200014" in ep.invalidated
    llm.assert_complete()


def test_a_changed_word_still_fails_the_moved_cassette_naming_only_the_word(
    tmp_path: Path,
) -> None:
    from haltnav_agent.promptkit import Cassette

    edited = _edited_prompts(tmp_path, "task.md", "Choose the next", "Pick the next")
    moved = _moved_one_percent(Cassette.load(SNAPSHOTS / "cassettes" / f"{CASSETTE}.json"))
    with pytest.raises(CassetteMismatch) as info:
        _episode(CassetteLLM(moved), prompts=edited)
    text = str(info.value)
    assert "model call 1 of" in text and "changed words: 'Choose' -> 'Pick'\n" in text


def test_a_shorter_episode_fails_the_cassette(tmp_path: Path) -> None:
    from haltnav_agent.promptkit import Cassette

    path = SNAPSHOTS / "cassettes" / f"{CASSETTE}.json"
    full = Cassette.load(path)
    cut = Cassette(full.interactions[:3], full.meta)
    with pytest.raises(CassetteMismatch, match="only 3 calls"):
        _episode(CassetteLLM(cut))
    with pytest.raises(CassetteMismatch, match=f"ended after 0 of {len(full.interactions)}"):
        CassetteLLM(full).assert_complete()


UPDATE_TEST = """
import os
from pathlib import Path

from haltnav_agent.osmag.parse import load_map
from haltnav_agent.promptkit import render_map_prompts
from haltnav_agent.resources import bundled_map


def test_pinned(prompt_snapshot):
    m = load_map(bundled_map("home_apartment"))
    folder = Path(os.environ["HALTNAV_TEST_PROMPTS"])
    prompt_snapshot.assert_match("home_apartment", render_map_prompts(m, prompts_dir=folder))
"""


MATCHER_TEST = """
import os


def test_pinned(prompt_snapshot):
    cost = os.environ["HALTNAV_TEST_COST"]
    prompt_snapshot.assert_match("g", {"route.txt": f"route to the kitchen: {cost} m\\n"})
"""


def test_the_prompt_matcher_fixture_configures_the_comparison(
    pytester: pytest.Pytester, monkeypatch: pytest.MonkeyPatch
) -> None:
    pytester.makeconftest('pytest_plugins = ["haltnav_agent.pytest_plugin"]')
    pytester.makepyfile(test_pinned=MATCHER_TEST)
    monkeypatch.setenv("HALTNAV_TEST_COST", "10.9")
    pytester.runpytest("--update-prompts").assert_outcomes(passed=1)
    monkeypatch.setenv("HALTNAV_TEST_COST", "10.8")  # another install: one rounding flipped
    pytester.runpytest().assert_outcomes(passed=1)  # the default matcher: numbers as numbers
    pytester.makeconftest(
        'pytest_plugins = ["haltnav_agent.pytest_plugin"]\n'
        "import pytest\n"
        "from haltnav_agent.promptkit import Matcher\n"
        "@pytest.fixture\n"
        "def prompt_matcher():\n"
        "    return Matcher.exact()\n"
    )
    exact = pytester.runpytest()
    exact.assert_outcomes(failed=1)
    assert "'10.9' -> '10.8'" in exact.stdout.str()


def test_update_option_accepts_a_changed_word(
    pytester: pytest.Pytester, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    pytester.makeconftest('pytest_plugins = ["haltnav_agent.pytest_plugin"]')
    pytester.makepyfile(test_pinned=UPDATE_TEST)
    original = tmp_path / "original"
    shutil.copytree(prompts_dir(), original)
    monkeypatch.setenv("HALTNAV_TEST_PROMPTS", str(original))
    pytester.runpytest("--update-prompts").assert_outcomes(passed=1)

    # A fresh folder per version: templates are cached by path within a process.
    edited = _edited_prompts(tmp_path, "snippet.txt", "Leave the $from", "Exit the $from")
    monkeypatch.setenv("HALTNAV_TEST_PROMPTS", str(edited))
    failed = pytester.runpytest()
    failed.assert_outcomes(failed=1)
    out = failed.stdout.str()
    assert "'Leave' -> 'Exit'" in out
    assert "test_pinned.py::test_pinned --update-prompts" in out

    pytester.runpytest("--update-prompts").assert_outcomes(passed=1)
    pytester.runpytest().assert_outcomes(passed=1)
    snap = pytester.path / "prompt_snapshots" / "home_apartment" / "start" / "snippets.txt"
    assert "Exit the living room" in snap.read_text(encoding="utf-8")
