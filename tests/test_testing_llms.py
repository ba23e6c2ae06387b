"""ScriptedLLM and FunctionLLM: the fakes users script their own agent tests with."""

from __future__ import annotations

from collections.abc import Sequence

import pytest

from haltnav_agent.agent.llm.tokens import estimate_tokens
from haltnav_agent.errors import LLMError
from haltnav_agent.messages import (
    AssistantMessage,
    LLMResponse,
    LLMSettings,
    Message,
    SystemMessage,
    ToolCall,
    ToolResultMessage,
    ToolSpec,
    Usage,
    UserMessage,
)
from haltnav_agent.protocols import LLMBackend
from haltnav_agent.testing import FunctionLLM, ScriptedLLM

TOOLS = (
    ToolSpec(
        name="get_route",
        description="Route to a goal.",
        parameters={"type": "object", "properties": {"goal": {"type": "string"}}},
    ),
    ToolSpec(name="finish", description="End.", parameters={"type": "object", "properties": {}}),
)
SETTINGS = LLMSettings()
START: list[Message] = [SystemMessage(content="nav"), UserMessage(content="go to the lab")]


def test_fakes_satisfy_the_protocol_and_are_not_collected() -> None:
    assert isinstance(ScriptedLLM(), LLMBackend)
    assert isinstance(FunctionLLM(lambda m, t, s: "x"), LLMBackend)
    assert ScriptedLLM.__test__ is False and FunctionLLM.__test__ is False


def test_scripted_replays_every_shape_in_order_and_records_requests() -> None:
    explicit = ToolCall(id="mine", name="finish", arguments={})
    llm = ScriptedLLM([("get_route", {"goal": "lab"})]).enqueue(
        [("get_route", {"goal": "a"}), ("get_route", {"goal": "b"})],
        explicit,
        AssistantMessage(content="done"),
        "plain text",
    )
    assert llm.remaining == 5
    r1 = llm.complete(START, TOOLS, SETTINGS)
    assert r1.message.tool_calls[0] == ToolCall(
        id="call_1", name="get_route", arguments={"goal": "lab"}, raw_arguments='{"goal":"lab"}'
    )
    assert r1.finish_reason == "tool_calls" and r1.model == "scripted"
    history = [
        *START,
        r1.message,
        ToolResultMessage(tool_call_id="call_1", name="get_route", content="ok"),
    ]
    r2 = llm.complete(history, TOOLS, SETTINGS)
    # ids continue the transcript's numbering so they stay unique.
    assert [c.id for c in r2.message.tool_calls] == ["call_2", "call_3"]
    assert llm.complete(START, TOOLS, SETTINGS).message.tool_calls == (explicit,)
    assert llm.complete(START, TOOLS, SETTINGS).message.content == "done"
    last = llm.complete(START, TOOLS, SETTINGS)
    assert last.message == AssistantMessage(content="plain text") and last.finish_reason == "stop"
    assert len(llm.requests) == 5
    assert llm.requests[1].messages == tuple(history)
    assert llm.last_request.tool_names == ("get_route", "finish")


def test_scripted_malformed_arguments_shorthand() -> None:
    llm = ScriptedLLM([("get_route", '{"goal": "lab"'), ("get_route", "[1, 2]")])
    (bad,) = llm.complete(START, TOOLS, SETTINGS).message.tool_calls
    assert bad.arguments is None and bad.raw_arguments == '{"goal": "lab"'
    assert bad.parse_error and "not valid JSON" in bad.parse_error
    (not_obj,) = llm.complete(START, TOOLS, SETTINGS).message.tool_calls
    assert not_obj.parse_error == "arguments must be a JSON object, got list"


def test_scripted_exhaustion_raises_clearly() -> None:
    llm = ScriptedLLM(["one"])
    llm.complete(START, TOOLS, SETTINGS)
    with pytest.raises(LLMError, match="script ran out after 1 replies"):
        llm.complete(START, TOOLS, SETTINGS)
    assert len(llm.requests) == 2  # the failed request is still recorded


def test_scripted_exhaustion_can_answer_text_forever() -> None:
    llm = ScriptedLLM(when_exhausted="text", exhausted_text="no more ideas")
    for _ in range(3):
        resp = llm.complete(START, TOOLS, SETTINGS)
        assert resp.message == AssistantMessage(content="no more ideas")


def test_last_request_before_any_call() -> None:
    with pytest.raises(LLMError, match="not been called"):
        _ = ScriptedLLM().last_request


def test_bad_script_entry_is_a_type_error() -> None:
    llm = ScriptedLLM([[42]])  # type: ignore[list-item]
    with pytest.raises(TypeError, match="cannot script 42"):
        llm.complete(START, TOOLS, SETTINGS)


def test_usage_is_estimated_and_grows_with_the_transcript() -> None:
    llm = ScriptedLLM(["a", "a"])
    short = llm.complete(START, (), SETTINGS).usage
    longer = llm.complete([*START, UserMessage(content="x" * 400)], TOOLS, SETTINGS).usage
    assert short.prompt_tokens > 0 and short.completion_tokens > 0
    assert longer.prompt_tokens >= short.prompt_tokens + 100
    assert estimate_tokens("") == 0 and estimate_tokens("abcde") == 2


def test_scripted_llm_response_passes_through() -> None:
    canned = LLMResponse(
        message=AssistantMessage(content="hi"), usage=Usage(prompt_tokens=7), finish_reason="length"
    )
    assert ScriptedLLM([canned]).complete(START, TOOLS, SETTINGS) is canned


def test_function_llm_scripts_by_transcript() -> None:
    def fn(
        messages: Sequence[Message], tools: Sequence[ToolSpec], settings: LLMSettings
    ) -> AssistantMessage | tuple[str, dict[str, object]]:
        if isinstance(messages[-1], ToolResultMessage):
            return AssistantMessage(content=f"saw {messages[-1].content}")
        return ("get_route", {"goal": settings.tool_choice})

    llm = FunctionLLM(fn)
    first = llm.complete(START, TOOLS, LLMSettings(tool_choice="required"))
    (call,) = first.message.tool_calls
    assert (call.id, call.arguments) == ("call_1", {"goal": "required"})
    result = ToolResultMessage(tool_call_id="call_1", name="get_route", content="route p1")
    second = llm.complete([*START, first.message, result], TOOLS, SETTINGS)
    assert second.message.content == "saw route p1"
    assert second.usage.prompt_tokens > first.usage.prompt_tokens
    assert len(llm.requests) == 2 and llm.requests[0].settings.tool_choice == "required"


def test_function_llm_rejects_bad_returns() -> None:
    llm = FunctionLLM(lambda m, t, s: 3.5)  # type: ignore[arg-type, return-value]
    with pytest.raises(LLMError, match="FunctionLLM fn returned float"):
        llm.complete(START, TOOLS, SETTINGS)
