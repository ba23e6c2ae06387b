"""Golden-file tests of the wire codecs: the payload shapes each provider really uses.

Outputs are compared with tests/golden/*.json; rewrite them after a deliberate change with
``HALTNAV_UPDATE_GOLDEN=1 pytest tests/test_codecs.py`` and review the diff. The ``*_response``
goldens are inputs: replies in the providers' documented shapes.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from pydantic import BaseModel, Field

from haltnav_agent.agent.codecs import anthropic, common, hermes, mcp, openai
from haltnav_agent.errors import LLMError
from haltnav_agent.messages import (
    AssistantMessage,
    SystemMessage,
    ToolCall,
    ToolResultMessage,
    ToolSpec,
    UserMessage,
)

GOLDEN = Path(__file__).parent / "golden"


def golden(name: str, value: Any) -> None:
    path = GOLDEN / name
    if os.environ.get("HALTNAV_UPDATE_GOLDEN"):
        path.write_text(json.dumps(value, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    assert path.is_file(), f"missing golden {path}; create it with HALTNAV_UPDATE_GOLDEN=1"
    assert value == json.loads(path.read_text(encoding="utf-8")), f"differs from {path}"


def load(name: str) -> Any:
    return json.loads((GOLDEN / name).read_text(encoding="utf-8"))


class RouteArgs(BaseModel):
    goal: str = Field(description="An area name or id, or an object.")


class RouteResult(BaseModel):
    status: str
    passages: list[str] = Field(default_factory=list)


class DispatchArgs(BaseModel):
    instruction: str = Field(min_length=1, max_length=400)
    target_passage: str | None = None


class FinishArgs(BaseModel):
    success: bool
    message: str = ""


def spec(name: str, doc: str, args: type[BaseModel], result: type[BaseModel] | None) -> ToolSpec:
    params = args.model_json_schema()
    params.pop("title", None)
    return ToolSpec(
        name=name,
        description=doc,
        parameters=params,
        result_schema=result.model_json_schema() if result else None,
    )


TOOLS = (
    spec("get_route", "The best route from the robot to a goal.", RouteArgs, RouteResult),
    spec("dispatch_snippet", "Hand one snippet to the executor.", DispatchArgs, None),
    spec("finish", "End the episode.", FinishArgs, None),
)

TRANSCRIPT = (
    SystemMessage(content="You dispatch a robot through an osmAG map."),
    UserMessage(content="Go to the kitchen."),
    AssistantMessage(
        content="Planning first.",
        tool_calls=(ToolCall(id="call_1", name="get_route", arguments={"goal": "kitchen"}),),
    ),
    ToolResultMessage(
        tool_call_id="call_1", name="get_route", content="route: p1 p7", data={"status": "ok"}
    ),
    AssistantMessage(
        tool_calls=(
            ToolCall(
                id="call_2",
                name="dispatch_snippet",
                arguments={"instruction": "Go through the door.", "target_passage": "p1"},
            ),
            ToolCall(
                id="call_3",
                name="dispatch_snippet",
                raw_arguments='{"instruction": "go',
                parse_error="arguments are not valid JSON",
            ),
        )
    ),
    ToolResultMessage(tool_call_id="call_2", name="dispatch_snippet", content="arrived"),
    ToolResultMessage(
        tool_call_id="call_3", name="dispatch_snippet", content="bad JSON", is_error=True
    ),
    UserMessage(content="Carry on."),
)


def test_tool_schemas_are_valid_json_schema() -> None:
    for t in TOOLS:
        jsonschema.Draft202012Validator.check_schema(t.parameters)


# ---- OpenAI ---------------------------------------------------------------------------------


def test_openai_tools_golden() -> None:
    golden("openai_tools.json", openai.tools_to_openai(TOOLS))


def test_openai_messages_golden() -> None:
    wire = openai.messages_to_openai(TRANSCRIPT)
    golden("openai_messages.json", wire)
    calls = wire[4]["tool_calls"]
    assert all(isinstance(c["function"]["arguments"], str) for c in calls)
    assert json.loads(calls[0]["function"]["arguments"])["target_passage"] == "p1"
    assert calls[1]["function"]["arguments"] == '{"instruction": "go'  # kept as written
    assert wire[6] == {"role": "tool", "tool_call_id": "call_3", "content": "ERROR: bad JSON"}
    assert wire[4]["content"] is None


def test_openai_response_parse() -> None:
    resp = openai.parse_chat_completion(load("openai_response.json"))
    assert resp.finish_reason == "tool_calls"
    assert resp.model == "gpt-4o-mini-2024-07-18"
    assert (resp.usage.prompt_tokens, resp.usage.completion_tokens) == (82, 17)
    good, bad, not_object = resp.message.tool_calls
    assert good == ToolCall(
        id="call_abc123",
        name="get_route",
        arguments={"goal": "kitchen"},
        raw_arguments='{\n"goal": "kitchen"\n}',
    )
    assert bad.arguments is None and bad.parse_error and "not valid JSON" in bad.parse_error
    assert bad.raw_arguments == '{"instruction": "Go through'
    assert not_object.arguments is None
    assert not_object.parse_error == "arguments must be a JSON object, got list"


def test_openai_tool_choice() -> None:
    assert openai.tool_choice_to_openai("required", TOOLS) == "required"
    assert openai.tool_choice_to_openai("finish", TOOLS) == {
        "type": "function",
        "function": {"name": "finish"},
    }
    with pytest.raises(LLMError, match="'fly' is not one of the offered tools"):
        openai.tool_choice_to_openai("fly", TOOLS)


@pytest.mark.parametrize(
    "body, match",
    [
        ([], "expected a JSON object"),
        ({"choices": []}, "no choices"),
        ({"choices": [{"index": 0}]}, "has no message"),
        ({"choices": [{"message": {"tool_calls": [{"id": "x"}]}}]}, "no function name"),
    ],
)
def test_openai_malformed_reply(body: Any, match: str) -> None:
    with pytest.raises(LLMError, match=match):
        openai.parse_chat_completion(body)


def test_openai_missing_ids_and_empty_arguments() -> None:
    msg = openai.assistant_from_openai(
        {"role": "assistant", "tool_calls": [{"function": {"name": "replan", "arguments": ""}}]},
        first_index=4,
    )
    assert msg.tool_calls[0].id == "call_4"
    assert msg.tool_calls[0].arguments == {}


# ---- Anthropic ------------------------------------------------------------------------------


def test_anthropic_tools_golden() -> None:
    golden("anthropic_tools.json", anthropic.tools_to_anthropic(TOOLS))


def test_anthropic_request_golden() -> None:
    conv = anthropic.messages_to_anthropic(TRANSCRIPT)
    body = conv.request_body("claude-sonnet-4-5", TOOLS, max_tokens=512, tool_choice="required")
    golden("anthropic_request.json", body)
    assert [t["role"] for t in body["messages"]] == [
        "user",
        "assistant",
        "user",
        "assistant",
        "user",
    ]
    last = body["messages"][-1]["content"]
    assert [b["type"] for b in last] == ["tool_result", "tool_result", "text"]
    assert last[1]["is_error"] is True and "is_error" not in last[0]
    assert body["tool_choice"] == {"type": "any"}


def test_anthropic_response_parse() -> None:
    resp = anthropic.parse_message_response(load("anthropic_response.json"))
    assert resp.finish_reason == "tool_use"
    assert resp.message.content == "I'll look up the route first."
    (call,) = resp.message.tool_calls
    assert call.id == "toolu_01A09q90qw90lq917835lq9"
    assert call.arguments == {"goal": "kitchen"}
    assert (resp.usage.prompt_tokens, resp.usage.completion_tokens) == (472, 91)


def test_anthropic_bad_input_is_a_parse_error() -> None:
    msg = anthropic.assistant_from_anthropic(
        [{"type": "tool_use", "id": "toolu_1", "name": "finish", "input": "yes"}]
    )
    assert msg.tool_calls[0].parse_error == "input must be an object, got str"


# ---- MCP ------------------------------------------------------------------------------------


def test_mcp_tools_golden_and_valid_for_the_sdk() -> None:
    tools = mcp.tools_to_mcp(TOOLS)
    golden("mcp_tools.json", tools)
    assert "outputSchema" in tools[0] and "outputSchema" not in tools[1]
    types = pytest.importorskip("mcp.types")
    for t in tools:
        parsed = types.Tool.model_validate(t)
        assert parsed.name == t["name"]
        assert mcp.tool_from_mcp(t).parameters == t["inputSchema"]


def test_mcp_call_and_result() -> None:
    call = mcp.tool_call_from_mcp("req-7", {"name": "get_route", "arguments": {"goal": "lab"}})
    assert call.arguments == {"goal": "lab"} and call.id == "req-7"
    assert mcp.tool_call_from_mcp("r", {"name": "x", "arguments": [1]}).parse_error
    result = ToolResultMessage(
        tool_call_id="req-7", name="get_route", content="route: p1", data={"status": "ok"}
    )
    wire = mcp.tool_result_to_mcp(result)
    golden("mcp_call_result.json", wire)
    types = pytest.importorskip("mcp.types")
    assert types.CallToolResult.model_validate(wire).structured_content == {"status": "ok"}


# ---- Hermes ---------------------------------------------------------------------------------


def test_hermes_messages_golden() -> None:
    turns = hermes.render_messages(TRANSCRIPT, TOOLS)
    golden("hermes_messages.json", turns)
    assert [t["role"] for t in turns] == ["system", "user", "assistant", "user", "assistant"] + [
        "user",
        "user",
    ]
    assert turns[0]["content"].count('\n{"type": "function"') == len(TOOLS)
    assert turns[5]["content"].count("<tool_response>") == 2


def test_hermes_parse_several_calls_and_malformed() -> None:
    text = (
        "Let me plan.\n<tool_call>\n"
        '{"name": "get_route", "arguments": {"goal": "kitchen"}}\n</tool_call>\n'
        '<tool_call>\n{"name": "finish", "arguments": {"success": tru}\n</tool_call>\n'
        '<tool_call>{"name": "replan"}</tool_call>'
    )
    parsed = hermes.parse_tool_calls(text, first_index=3)
    assert parsed.content == "Let me plan."
    ok, broken, no_args = parsed.tool_calls
    assert (ok.id, ok.name, ok.arguments) == ("call_3", "get_route", {"goal": "kitchen"})
    assert broken.name == "finish" and broken.arguments is None
    assert broken.parse_error and broken.parse_error.startswith("tool call is not valid JSON")
    assert (no_args.id, no_args.arguments) == ("call_5", {})


def test_hermes_unterminated_and_prose() -> None:
    cut = hermes.parse_tool_calls('<tool_call>\n{"name": "get_route", "arguments": {"go')
    (call,) = cut.tool_calls
    assert call.name == "get_route" and call.arguments is None and call.parse_error
    prose = hermes.parse_tool_calls("The kitchen is down the hall.")
    assert prose.tool_calls == () and prose.content == "The kitchen is down the hall."
    not_obj = hermes.parse_tool_calls('<tool_call>["get_route"]</tool_call>').tool_calls[0]
    assert not_obj.parse_error == 'tool call must be a JSON object with a string "name"'


def test_hermes_round_trip_of_rendered_calls() -> None:
    call = ToolCall(id="call_1", name="get_route", arguments={"goal": 'Küche "2"'})
    parsed = hermes.parse_tool_calls(hermes.render_tool_call(call))
    assert parsed.tool_calls[0].arguments == call.arguments


# ---- shared helpers -------------------------------------------------------------------------


def test_unanswered_tool_calls() -> None:
    assert common.unanswered_tool_calls(TRANSCRIPT) == []
    assert common.unanswered_tool_calls(TRANSCRIPT[:6]) == ["call_3"]
    assert common.unanswered_tool_calls(TRANSCRIPT[:3] + TRANSCRIPT[4:5]) == ["call_1"] + [
        "call_2",
        "call_3",
    ]


def test_with_allowed_values_narrows_strings_only() -> None:
    narrowed = common.with_allowed_values(
        TOOLS[1], {"target_passage": ("p1", "p2"), "instruction": ("a",)}
    )
    props = narrowed.parameters["properties"]
    assert props["target_passage"]["enum"] == ["p1", "p2"]
    assert "anyOf" not in props["target_passage"]
    assert TOOLS[1].parameters["properties"]["target_passage"].get("enum") is None
    assert common.with_allowed_values(TOOLS[2], {"success": ("x",)}) is TOOLS[2]


def test_with_allowed_values_fixes_a_boolean_written_as_json_text() -> None:
    fixed = common.with_allowed_values(TOOLS[2], {"success": ("true",)})
    assert fixed.parameters["properties"]["success"] == {
        **TOOLS[2].parameters["properties"]["success"],
        "enum": [True],
    }
    jsonschema.validate({"success": True}, fixed.parameters)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"success": False}, fixed.parameters)


def test_top_level_combinators_never_reach_the_wire() -> None:
    one_of = {"oneOf": [{"required": ["target_passage"]}, {"required": ["goal"]}]}
    params = {**TOOLS[1].parameters, **one_of}
    exclusive = TOOLS[1].model_copy(update={"parameters": params})
    wires = [
        openai.tool_to_openai(exclusive)["function"]["parameters"],
        anthropic.tool_to_anthropic(exclusive)["input_schema"],
        mcp.tool_to_mcp(exclusive)["inputSchema"],
    ]
    for wire in wires:
        assert "oneOf" not in wire and wire["properties"] == TOOLS[1].parameters["properties"]
    assert exclusive.parameters["oneOf"] == one_of["oneOf"]  # kept for the decoder
    assert "oneOf" not in hermes.tools_block([exclusive])


def test_next_call_index_continues_past_a_window() -> None:
    from haltnav_agent.agent.codecs.common import next_call_index
    from haltnav_agent.messages import AssistantMessage, ToolCall

    def turn(*ids: str) -> AssistantMessage:
        return AssistantMessage(
            tool_calls=tuple(ToolCall(id=i, name="x", arguments={}) for i in ids)
        )

    assert next_call_index([]) == 1
    assert next_call_index([turn("call_1", "call_2")]) == 3
    assert next_call_index([turn("call_17"), turn("call_18")]) == 19  # the window's last calls
    assert next_call_index([turn("abc"), turn("call_x"), turn("call_" + "9" * 5000)]) == 4
