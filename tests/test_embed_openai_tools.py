"""OpenAIToolDispatcher: every tool_call_id answered, malformed calls as errors, full episodes."""

from __future__ import annotations

import json
from typing import Any

import pytest

from haltnav_agent.agent.tools import make_toolbox
from haltnav_agent.embed import NavSession
from haltnav_agent.embed.openai_tools import OpenAIToolDispatcher, openai_tool_definitions


def _call(call_id: str, name: Any, arguments: Any) -> dict[str, Any]:
    args = arguments if isinstance(arguments, str) else json.dumps(arguments)
    return {"id": call_id, "type": "function", "function": {"name": name, "arguments": args}}


def _assistant(*calls: dict[str, Any]) -> dict[str, Any]:
    return {"role": "assistant", "content": None, "tool_calls": list(calls)}


@pytest.fixture
def dispatcher() -> OpenAIToolDispatcher:
    return OpenAIToolDispatcher(NavSession.simulated("home_apartment", start="kitchen"))


def test_definitions_are_chat_completions_tools() -> None:
    defs = openai_tool_definitions()
    specs = make_toolbox().specs
    assert [d["function"]["name"] for d in defs] == [s.name for s in specs]
    assert all(d["type"] == "function" for d in defs)
    # A schema without a top-level oneOf (which the wire strips) goes out as it is.
    i = next(i for i, sp in enumerate(specs) if sp.name == "get_route")
    assert defs[i]["function"]["parameters"] == specs[i].parameters
    with_session = openai_tool_definitions(session_tools=True)
    assert [d["function"]["name"] for d in with_session[:2]] == ["start_episode", "navigate"]


def test_every_call_is_answered_in_order(dispatcher: OpenAIToolDispatcher) -> None:
    msg = _assistant(
        _call("call_a", "get_route", {"goal": "study"}),
        _call("call_b", "get_route", '{"goal": "study"'),  # broken JSON
        _call("call_c", "teleport", {}),
        _call("call_d", "query_osmag_subgraph", '["robot"]'),
        {"id": "call_e", "type": "function", "function": {"arguments": "{}"}},  # no name
    )
    out = dispatcher.dispatch(msg)
    assert [m["tool_call_id"] for m in out.messages] == [
        "call_a",
        "call_b",
        "call_c",
        "call_d",
        "call_e",
    ]
    assert all(m["role"] == "tool" for m in out.messages)
    ok, broken, unknown, not_object, nameless = out.messages
    assert ok["content"].startswith("route to study:")
    assert broken["content"].startswith("ERROR: ") and "not valid JSON" in broken["content"]
    assert '"goal"' in broken["content"]  # the schema is echoed for the retry
    assert "unknown tool 'teleport'" in unknown["content"]
    assert "must be a JSON object" in not_object["content"]
    assert "no function name" in nameless["content"]
    assert [r.is_error for r in out.results] == [False, True, True, True, True]
    assert out.results[0].data is not None and out.results[0].data["next_passage"]
    assert not out.finished


def test_calls_after_finish_are_not_executed(dispatcher: OpenAIToolDispatcher) -> None:
    out = dispatcher.dispatch(
        _assistant(
            _call("c1", "get_route", {"goal": "study"}),
            _call("c2", "finish", {"success": False, "message": "changed my mind"}),
            _call("c3", "dispatch_snippet", {"instruction": "go", "goal": "goal"}),
        )
    )
    assert out.finished and out.episode is not None and out.episode.status == "failed"
    assert [m["tool_call_id"] for m in out.messages] == ["c1", "c2", "c3"]
    assert out.messages[2]["content"].startswith("ERROR: not executed")
    assert out.episode.steps == 0  # the dispatch after finish never moved the robot


def test_a_message_without_calls_gets_no_answers(dispatcher: OpenAIToolDispatcher) -> None:
    assert dispatcher({"role": "assistant", "content": "Hello"}) == []
    assert dispatcher.dispatch({"role": "assistant", "tool_calls": "oops"}).messages == ()


def test_a_scripted_model_navigates_through_the_dispatcher(
    dispatcher: OpenAIToolDispatcher,
) -> None:
    n = 0

    def turn(name: str, args: dict[str, Any]) -> list[dict[str, Any]]:
        nonlocal n
        n += 1
        return dispatcher(_assistant(_call(f"call_{n}", name, args)))

    reply = turn("get_route", {"goal": "study"})
    for _ in range(12):
        assert dispatcher.session.episode_open
        text = reply[0]["content"]
        if "next: dispatch through passage" in text:
            passage = text.split("next: dispatch through passage ")[1].split()[0]
            reply = turn("dispatch_snippet", {"instruction": "go", "target_passage": passage})
        else:
            reply = turn("dispatch_snippet", {"instruction": "to the goal", "goal": "goal"})
            if "AT GOAL" in reply[0]["content"]:
                break
        reply = turn("get_route", {"goal": "study"})
    final = turn("finish", {"success": True})
    assert final[0]["content"].startswith("episode finished: success")
    ep = dispatcher.session.last_episode
    assert ep is not None and ep.success and ep.goal == "study"
