"""OpenAIChatLLM against a real HTTP server on loopback (FakeOpenAIServer)."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from haltnav_agent.agent.compose import SimSession, build_sim_session
from haltnav_agent.agent.episode import EPISODE_STATUSES, Episode
from haltnav_agent.agent.llm.openai_chat import OpenAIChatLLM
from haltnav_agent.errors import LLMError, UserError
from haltnav_agent.messages import (
    AssistantMessage,
    LLMSettings,
    Message,
    SystemMessage,
    ToolCall,
    ToolResultMessage,
    ToolSpec,
    UserMessage,
)
from haltnav_agent.testing import FakeOpenAIServer

TOOLS = (
    ToolSpec(
        name="get_route",
        description="Route to a goal.",
        parameters={
            "type": "object",
            "properties": {"goal": {"type": "string"}},
            "required": ["goal"],
        },
    ),
    ToolSpec(
        name="invalidate_passage",
        description="Mark a passage blocked.",
        parameters={
            "type": "object",
            "properties": {"passage_id": {"type": "string"}, "reason": {"type": "string"}},
            "required": ["passage_id"],
        },
    ),
)
START: list[Message] = [SystemMessage(content="nav"), UserMessage(content="go to the lab")]


@pytest.fixture
def server() -> Iterator[FakeOpenAIServer]:
    with FakeOpenAIServer(api_key="sk-test-123") as srv:
        yield srv


def llm_for(server: FakeOpenAIServer, **kwargs: object) -> OpenAIChatLLM:
    opts: dict[str, object] = {"api_key": "sk-test-123", "backoff_s": 0.01, "timeout_s": 5.0}
    opts.update(kwargs)
    return OpenAIChatLLM("test-model", base_url=server.base_url, **opts)  # type: ignore[arg-type]


def test_tool_loop_request_shape(server: FakeOpenAIServer) -> None:
    server.reply(("get_route", {"goal": "lab"}))
    server.reply(
        AssistantMessage(
            content="Blocked; invalidating.",
            tool_calls=(
                ToolCall(id="call_x9", name="invalidate_passage", arguments={"passage_id": "p7"}),
            ),
        )
    )
    llm = llm_for(server)
    settings = LLMSettings(
        temperature=0.2, max_tokens=64, allowed_values={"passage_id": ("p1", "p7")}
    )
    first = llm.complete(START, TOOLS, settings)
    (call,) = first.message.tool_calls
    assert (call.id, call.name, call.arguments) == ("call_1", "get_route", {"goal": "lab"})
    assert first.finish_reason == "tool_calls" and first.model == "test-model"
    assert first.usage.prompt_tokens > 0 and first.usage.completion_tokens > 0
    history = [
        *START,
        first.message,
        ToolResultMessage(
            tool_call_id=call.id, name=call.name, content="halted at p7", is_error=True
        ),
    ]
    second = llm.complete(history, TOOLS, settings)
    assert second.message.content == "Blocked; invalidating."
    assert second.message.tool_calls[0].arguments == {"passage_id": "p7"}

    req1, req2 = server.requests
    assert req1.path == "/v1/chat/completions" and req1.method == "POST"
    assert req1.headers["authorization"] == "Bearer sk-test-123"
    body = req2.body
    assert body["model"] == "test-model" and body["temperature"] == 0.2
    assert body["max_tokens"] == 64
    assert body["tool_choice"] == "auto" and body["parallel_tool_calls"] is False
    assert [t["function"]["name"] for t in body["tools"]] == ["get_route", "invalidate_passage"]
    assert body["tools"][0] == {
        "type": "function",
        "function": {
            "name": "get_route",
            "description": "Route to a goal.",
            "parameters": TOOLS[0].parameters,
        },
    }
    # allowed values reach the server as an enum (guided decoding on vLLM).
    assert body["tools"][1]["function"]["parameters"]["properties"]["passage_id"]["enum"] == [
        "p1",
        "p7",
    ]
    assistant, tool = body["messages"][2], body["messages"][3]
    assert assistant["role"] == "assistant" and assistant["content"] is None
    assert assistant["tool_calls"][0]["function"]["arguments"] == '{"goal":"lab"}'
    assert tool == {"role": "tool", "tool_call_id": "call_1", "content": "ERROR: halted at p7"}


def test_no_tools_sends_no_tool_fields(server: FakeOpenAIServer) -> None:
    server.reply("The lab is upstairs.")
    resp = llm_for(server).complete(START, (), LLMSettings())
    assert resp.message == AssistantMessage(content="The lab is upstairs.")
    body = server.requests[0].body
    assert "tools" not in body and "tool_choice" not in body and "parallel_tool_calls" not in body


def test_forced_tool_choice(server: FakeOpenAIServer) -> None:
    server.reply(("get_route", {"goal": "lab"}))
    llm_for(server).complete(START, TOOLS, LLMSettings(tool_choice="get_route"))
    assert server.requests[0].body["tool_choice"] == {
        "type": "function",
        "function": {"name": "get_route"},
    }


def test_unanswered_tool_call_is_caught_before_sending(server: FakeOpenAIServer) -> None:
    history = [
        *START,
        AssistantMessage(
            tool_calls=(ToolCall(id="call_1", name="get_route", arguments={"goal": "lab"}),)
        ),
    ]
    with pytest.raises(LLMError, match=r"missing: \['call_1'\]"):
        llm_for(server).complete(history, TOOLS, LLMSettings())
    assert server.requests == []


def test_server_enforces_answered_tool_calls_like_the_real_api(server: FakeOpenAIServer) -> None:
    # A raw body that skips the check in OpenAIChatLLM: the server rejects it with OpenAI's text.
    llm = llm_for(server)
    body = llm.request_body(START, TOOLS, LLMSettings())
    body["messages"].append(
        {
            "role": "assistant",
            "content": None,
            "tool_calls": [
                {
                    "id": "call_1",
                    "type": "function",
                    "function": {"name": "get_route", "arguments": "{}"},
                }
            ],
        }
    )
    with pytest.raises(LLMError, match="HTTP 400: An assistant message with 'tool_calls' must be"):
        llm._post(json.dumps(body).encode())
    body["messages"].append({"role": "tool", "tool_call_id": "call_2", "content": "x"})
    with pytest.raises(LLMError, match="must be a response to a preceeding message"):
        llm._post(json.dumps(body).encode())


def test_retries_500_then_succeeds(server: FakeOpenAIServer) -> None:
    server.fail(500, times=2).reply("ok")
    resp = llm_for(server, retries=2).complete(START, TOOLS, LLMSettings())
    assert resp.message.content == "ok"
    assert len(server.requests) == 3


def test_retries_429_then_gives_up_with_the_last_error(server: FakeOpenAIServer) -> None:
    server.fail(429, "Rate limit reached for requests", times=3)
    with pytest.raises(LLMError, match="failed after 2 attempts.*HTTP 429: Rate limit reached"):
        llm_for(server, retries=1).complete(START, TOOLS, LLMSettings())
    assert len(server.requests) == 2 and server.pending == 1


def test_timeout_is_a_clear_error_and_not_retried(server: FakeOpenAIServer) -> None:
    server.reply("late", delay_s=1.0)
    start = time.monotonic()
    with pytest.raises(LLMError, match=r"did not answer within 0.2 s"):
        llm_for(server, timeout_s=0.2, retries=3).complete(START, TOOLS, LLMSettings())
    assert time.monotonic() - start < 0.9
    assert len(server.requests) == 1


def test_401_shows_the_server_message(server: FakeOpenAIServer) -> None:
    server.reply("never sent")
    with pytest.raises(LLMError) as info:
        llm_for(server, api_key="sk-wrong-key").complete(START, TOOLS, LLMSettings())
    msg = info.value.message
    assert "HTTP 401: Incorrect API key provided: sk-***ey" in msg
    assert "HALTNAV_API_KEY" in msg
    assert len(server.requests) == 1 and server.pending == 1  # 4xx is not retried


def test_400_tool_choice_error_is_not_retried(server: FakeOpenAIServer) -> None:
    server.fail(400, "Invalid schema for function 'get_route'")
    with pytest.raises(LLMError, match="HTTP 400: Invalid schema for function 'get_route'"):
        llm_for(server).complete(START, TOOLS, LLMSettings())
    assert len(server.requests) == 1


def test_malformed_json_arguments_become_parse_errors(server: FakeOpenAIServer) -> None:
    server.reply([("get_route", '{"goal": "lab'), ("invalidate_passage", '"p7"')])
    resp = llm_for(server).complete(START, TOOLS, LLMSettings())
    broken, scalar = resp.message.tool_calls
    assert broken.arguments is None and broken.raw_arguments == '{"goal": "lab'
    assert broken.parse_error and "not valid JSON" in broken.parse_error
    assert scalar.parse_error == "arguments must be a JSON object, got str"


@pytest.mark.parametrize(
    "body, match",
    [
        ("<html>502 Bad Gateway</html>", "not JSON: '<html>502 Bad Gateway</html>'"),
        ('{"object": "chat.completion"}', "no choices"),
    ],
)
def test_garbage_bodies(server: FakeOpenAIServer, body: str, match: str) -> None:
    server.garbage(body)
    with pytest.raises(LLMError, match=match):
        llm_for(server).complete(START, TOOLS, LLMSettings())


def test_connection_refused_is_retried_then_reported() -> None:
    with FakeOpenAIServer() as srv:
        url = srv.base_url
    llm = OpenAIChatLLM("m", base_url=url, retries=1, backoff_s=0.01, timeout_s=2)
    with pytest.raises(LLMError, match="failed after 2 attempts; last error: cannot connect"):
        llm.complete(START, TOOLS, LLMSettings())


def test_defaults_from_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENAI_BASE_URL", "http://127.0.0.1:9/v1/")
    monkeypatch.setenv("OPENAI_API_KEY", "sk-openai")
    monkeypatch.setenv("HALTNAV_API_KEY", "sk-haltnav")
    llm = OpenAIChatLLM("m")
    assert llm.url == "http://127.0.0.1:9/v1/chat/completions"
    assert llm._api_key == "sk-haltnav" and "sk-haltnav" not in repr(llm)
    monkeypatch.delenv("OPENAI_BASE_URL")
    monkeypatch.delenv("HALTNAV_API_KEY")
    other = OpenAIChatLLM("m")
    assert other.base_url == "https://api.openai.com/v1" and other._api_key == "sk-openai"


def test_missing_usage_is_estimated(server: FakeOpenAIServer) -> None:
    body = {
        "id": "x",
        "object": "chat.completion",
        "model": "m",
        "choices": [
            {"index": 0, "finish_reason": "stop", "message": {"role": "assistant", "content": "hi"}}
        ],
    }
    server.garbage(json.dumps(body))
    resp = llm_for(server).complete(START, TOOLS, LLMSettings())
    assert resp.message.content == "hi" and resp.usage.prompt_tokens > 0


def test_extra_headers_and_no_key(
    server: FakeOpenAIServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("HALTNAV_API_KEY", raising=False)
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    with FakeOpenAIServer() as open_srv:
        open_srv.reply("hi")
        llm = OpenAIChatLLM("m", base_url=open_srv.base_url, extra_headers={"X-Org": "lab"})
        llm.complete(START, (), LLMSettings())
        headers = open_srv.requests[0].headers
    assert "authorization" not in headers and headers["x-org"] == "lab"


# ---- hostile replies: every body ends in a response or an LLMError ---------------------------

# What transformers serve answers when its parser cannot read the model's <tool_call> (HTTP 400).
UNPARSABLE = (
    "json parser could not parse region as JSON.\n"
    'Content: \'\\n{"name": "get_route", "arguments": {"goal": 1.0, "type": "function"}}'
    ', "description": "A function"}\'\n'
    "Error: Extra data: line 2 column 64 (char 64)"
)


@pytest.mark.parametrize(
    "usage",
    [
        [1, 2],
        {"prompt_tokens": [12], "completion_tokens": 3},
        {"prompt_tokens": float("nan"), "completion_tokens": 3},
        {"prompt_tokens": float("inf"), "completion_tokens": 3},
        {"prompt_tokens": "12", "completion_tokens": 3},
        {"prompt_tokens": -5, "completion_tokens": 3},
        {"prompt_tokens": 10**30, "completion_tokens": 3},
        {"prompt_tokens": 1.5, "completion_tokens": 3},
        {"prompt_tokens": True, "completion_tokens": 3},
        "lots",
    ],
)
def test_usage_of_any_shape_is_estimated(server: FakeOpenAIServer, usage: object) -> None:
    server.reply(("get_route", {"goal": "lab"}), usage=usage)
    resp = llm_for(server).complete(START, TOOLS, LLMSettings())
    assert resp.message.tool_calls[0].arguments == {"goal": "lab"}
    assert 0 < resp.usage.prompt_tokens < 10**6 and resp.usage.completion_tokens > 0


def test_whole_float_usage_counts(server: FakeOpenAIServer) -> None:
    server.reply("hi", usage={"prompt_tokens": 120.0, "completion_tokens": 7})
    resp = llm_for(server).complete(START, TOOLS, LLMSettings())
    assert (resp.usage.prompt_tokens, resp.usage.completion_tokens) == (120, 7)


@pytest.mark.parametrize(
    "body, match",
    [
        ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
        ('{"choices": ' + "[" * 200 + "]" * 200 + "}", "nested more than 64 levels"),
        ('{"usage": {"prompt_tokens": ' + "9" * 5000 + "}}", "malformed reply"),
        (b"\xff\xfe\x00garbage", "not JSON"),
        ('{"choices": [{"message": null}]}', "message is NoneType"),
        ('{"choices": [{"message": {"tool_calls": {"a": 1}}}]}', "tool_calls is not a list"),
        ('{"choices": [{"message": {"content": 5}}]}', "content is int"),
        ('{"choices": [{"message": {"tool_calls": [{"function": {"name": 3}}]}}]}', "no function"),
        ("[]", "expected a JSON object"),
    ],
)
def test_hostile_bodies_are_llm_errors(server: FakeOpenAIServer, body: str, match: str) -> None:
    server.garbage(body)
    with pytest.raises(LLMError, match=match):
        llm_for(server).complete(START, TOOLS, LLMSettings())


def test_deeply_nested_error_body_is_an_llm_error(server: FakeOpenAIServer) -> None:
    server.garbage('{"error": ' + "[" * 100_000 + "]" * 100_000 + "}", status=400)
    with pytest.raises(LLMError, match="HTTP 400"):
        llm_for(server).complete(START, TOOLS, LLMSettings())


def test_odd_call_fields_become_parse_errors(server: FakeOpenAIServer) -> None:
    calls = [
        {"id": {"x": 1}, "type": "function", "function": {"name": "get_route", "arguments": [1]}},
        {"id": 7, "type": "function", "function": {"name": "get_route", "arguments": 3.5}},
    ]
    body = {"choices": [{"message": {"role": "assistant", "tool_calls": calls}}], "model": 5}
    server.garbage(json.dumps(body))
    resp = llm_for(server).complete(START, TOOLS, LLMSettings())
    first, second = resp.message.tool_calls
    assert first.id == "call_1" and second.id == "call_2"  # ids that are no strings are replaced
    assert first.parse_error == "arguments must be a JSON object, got list"
    assert second.parse_error == "arguments must be a JSON object, got float"
    assert resp.model == "" and resp.finish_reason == "stop"


def test_reply_over_the_size_cap_is_refused(server: FakeOpenAIServer) -> None:
    server.garbage('{"pad": "' + "x" * 5000 + '"}')
    with pytest.raises(LLMError, match="larger than 1000 bytes"):
        llm_for(server, max_reply_bytes=1000).complete(START, TOOLS, LLMSettings())


def test_a_dripping_server_meets_the_whole_reply_deadline(server: FakeOpenAIServer) -> None:
    # 400 bytes at one per 50 ms would take 20 s; each byte keeps the socket timeout alive.
    server.garbage('{"pad": "' + "x" * 390 + '"}', drip_s=0.05)
    with pytest.raises(LLMError, match="did not answer within 0.3 s"):
        llm_for(server, timeout_s=0.3, retries=0).complete(START, TOOLS, LLMSettings())


@pytest.mark.parametrize("value", ["nan", "inf", "-5", "soon"])
def test_bogus_retry_after_is_ignored(server: FakeOpenAIServer, value: str) -> None:
    server.fail(429, "slow down", headers={"Retry-After": value}).reply("ok")
    resp = llm_for(server, retries=1).complete(START, TOOLS, LLMSettings())
    assert resp.message.content == "ok"


def test_bad_base_url_is_a_user_error() -> None:
    with pytest.raises(UserError, match="not an http"):
        OpenAIChatLLM("m", base_url="127.0.0.1:8000/v1")
    with pytest.raises(UserError, match="timeout_s must be a positive"):
        OpenAIChatLLM("m", base_url="http://127.0.0.1:9/v1", timeout_s=float("nan"))


def test_a_local_server_gets_minutes_by_default() -> None:
    # A CPU server on this machine needs minutes for a turn; a hosted API gets 60 s.
    assert OpenAIChatLLM("m", base_url="http://127.0.0.1:8000/v1").timeout_s == 600.0
    assert OpenAIChatLLM("m", base_url="http://localhost:8000/v1").timeout_s == 600.0
    assert OpenAIChatLLM("m", base_url="https://api.example.com/v1").timeout_s == 60.0
    assert OpenAIChatLLM("m", base_url="http://127.0.0.1:8000/v1", timeout_s=5).timeout_s == 5.0


# ---- a tool call the server could not parse (transformers serve: HTTP 400) -------------------


def test_unparsable_call_400_is_a_malformed_call(server: FakeOpenAIServer) -> None:
    server.garbage(json.dumps({"detail": UNPARSABLE}), status=400)
    server.reply(("get_route", {"goal": "lab"}))
    llm = llm_for(server)
    first = llm.complete(START, TOOLS, LLMSettings())
    (call,) = first.message.tool_calls
    assert call.name == "get_route" and call.arguments is None and call.id == "call_1"
    assert call.raw_arguments.startswith('{"goal": 1.0')
    assert call.parse_error is not None
    assert "could not parse region as JSON" in call.parse_error and "Extra data" in call.parse_error
    assert "Content:" not in call.parse_error and first.usage.prompt_tokens > 0
    history = [
        *START,
        first.message,
        ToolResultMessage(tool_call_id="call_1", name="get_route", content="bad", is_error=True),
    ]
    llm.complete(history, TOOLS, LLMSettings())
    sent = server.requests[1].body["messages"][2]["tool_calls"][0]["function"]["arguments"]
    # Servers json.loads history arguments: what the model wrote goes back as a JSON string.
    assert json.loads(sent) == call.raw_arguments


def test_unparsable_call_names_the_only_offered_tool(server: FakeOpenAIServer) -> None:
    detail = "json parser could not parse region as JSON.\nContent: 'goals_goals'\nError: x"
    server.garbage(json.dumps({"detail": detail}), status=400)
    resp = llm_for(server).complete(START, TOOLS[1:], LLMSettings())
    (call,) = resp.message.tool_calls
    assert (call.name, call.raw_arguments) == ("invalidate_passage", "goals_goals")


# What SmolLM2-135M wrote through transformers serve from the loft's kitchen (guided, with the
# call prefilled up to "instruction": "): the call, then a copy of the tool schema after it.
SCHEMA_COPY_CALL = (
    '{"name": "dispatch_snippet", "arguments": {"target_passage": "-200006", "instruction": '
    '"leave the kitchen through the door into the hallway.", "description": "What the robot '
    'should do.", "parameters": {"additionalProperties": false, "description": "Arguments of '
    'dispatch_snippet.", "maxLength": 400, "minLength": 1, "title": "Instruction", "type": '
    '"string", "enum": ["-200006"]}}, "type": "function"}}'
)
SCHEMA_COPY_400 = json.dumps(
    {
        "detail": "json parser could not parse region as JSON.\nContent: "
        + repr("\n" + SCHEMA_COPY_CALL + "\n")
        + "\nError: Extra data: line 2 column 401 (char 401)"
    }
)
DISPATCH = ToolSpec(
    name="dispatch_snippet",
    description="Hand one snippet to the executor.",
    parameters={
        "type": "object",
        "additionalProperties": False,
        "properties": {
            "instruction": {"type": "string"},
            "target_passage": {"type": "string", "enum": ["-200006"]},
        },
        "required": ["instruction", "target_passage"],
    },
)
READ = {
    "target_passage": "-200006",
    "instruction": "leave the kitchen through the door into the hallway.",
}


def test_schema_copied_after_a_call_400_is_read_as_the_call(server: FakeOpenAIServer) -> None:
    server.garbage(SCHEMA_COPY_400, status=400)
    server.reply("ok")
    llm = llm_for(server)
    first = llm.complete(START, (DISPATCH,), LLMSettings(tool_choice="required"))
    (call,) = first.message.tool_calls
    assert call.name == "dispatch_snippet" and call.arguments == READ
    assert call.parse_error is None and call.repair_note is not None
    assert '"description": "What the robot' in call.repair_note
    history = [
        *START,
        first.message,
        ToolResultMessage(tool_call_id=call.id, name=call.name, content="arrived"),
    ]
    llm.complete(history, (DISPATCH,), LLMSettings())
    sent = server.requests[1].body["messages"][2]["tool_calls"][0]["function"]["arguments"]
    # The history shows the call that ran, not the junk: a small model copies its own turns.
    assert json.loads(sent) == READ


def test_junk_after_the_arguments_of_a_200_reply_is_dropped(server: FakeOpenAIServer) -> None:
    written = '{"goal": "lab", "description": "Route to a goal.", "parameters": {"type": '
    server.reply(("get_route", written), finish_reason="length")
    resp = llm_for(server).complete(START, TOOLS, LLMSettings(max_tokens=24))
    (call,) = resp.message.tool_calls
    assert call.arguments == {"goal": "lab"} and call.raw_arguments == written
    assert call.repair_note is not None and "ignored what followed" in call.repair_note
    # The call was read, so the cut-off reply is not asked for again.
    assert len(server.requests) == 1


def test_a_well_formed_call_is_not_repaired(server: FakeOpenAIServer) -> None:
    server.reply(("get_route", '{"goal": "lab"}'))
    (call,) = llm_for(server).complete(START, TOOLS, LLMSettings()).message.tool_calls
    assert call.arguments == {"goal": "lab"} and call.repair_note is None


def test_a_schema_copied_inside_a_parsed_call_is_ignored_with_a_note(
    server: FakeOpenAIServer,
) -> None:
    # SmolLM2 behind transformers serve writes this for a guided dispatch: valid JSON, but the
    # tool's schema copied after the arguments inside the object.
    server.reply(("get_route", '{"goal": "lab", "description": "x", "type": "string"}'))
    (call,) = llm_for(server).complete(START, TOOLS, LLMSettings()).message.tool_calls
    assert call.arguments == {"goal": "lab"}
    assert call.repair_note is not None and "description" in call.repair_note
    # An unknown key before the required one is no call to read: the tool rejects it.
    server.reply(("get_route", '{"speed": "fast", "goal": "lab"}'))
    (call,) = llm_for(server).complete(START, TOOLS, LLMSettings()).message.tool_calls
    assert call.arguments == {"speed": "fast", "goal": "lab"} and call.repair_note is None


def test_other_400s_stay_errors(server: FakeOpenAIServer) -> None:
    pinned = "Server is pinned to /models/smol, but the request asked for gpt-4o-mini."
    server.garbage(json.dumps({"detail": pinned}), status=400)
    with pytest.raises(LLMError, match="HTTP 400: Server is pinned to /models/smol"):
        llm_for(server).complete(START, TOOLS, LLMSettings())


# ---- finish_reason "length" ------------------------------------------------------------------


def test_cut_off_reply_is_asked_again_with_twice_the_tokens(server: FakeOpenAIServer) -> None:
    server.reply("I will call get_route with the go", finish_reason="length")
    server.reply(("get_route", {"goal": "lab"}))
    resp = llm_for(server).complete(START, TOOLS, LLMSettings(max_tokens=40))
    assert resp.message.tool_calls[0].arguments == {"goal": "lab"}
    assert [r.body["max_tokens"] for r in server.requests] == [40, 80]


def test_cut_off_call_arguments_count_as_cut_off(server: FakeOpenAIServer) -> None:
    server.reply(("get_route", '{"goal": "la'), finish_reason="length")
    server.reply(("get_route", '{"goal": "la'), finish_reason="length")
    with pytest.raises(LLMError, match=r"cut off at max_tokens=80 .*--max-tokens"):
        llm_for(server).complete(START, TOOLS, LLMSettings(max_tokens=40))
    assert len(server.requests) == 2


def test_complete_call_at_the_limit_is_kept(server: FakeOpenAIServer) -> None:
    server.reply(("get_route", {"goal": "lab"}), finish_reason="length")
    resp = llm_for(server).complete(START, TOOLS, LLMSettings(max_tokens=40))
    assert resp.message.tool_calls[0].arguments == {"goal": "lab"} and len(server.requests) == 1


def test_length_retry_can_be_turned_off(server: FakeOpenAIServer) -> None:
    server.reply("cut", finish_reason="length")
    with pytest.raises(LLMError, match="cut off at max_tokens=40"):
        llm_for(server, length_retry=False).complete(START, TOOLS, LLMSettings(max_tokens=40))
    server.reply("a whole answer", finish_reason="length")
    plain = llm_for(server).complete(START, (), LLMSettings(max_tokens=40))  # no tools: text
    assert plain.finish_reason == "length" and plain.message.content == "a whole answer"


# ---- the model a server serves ---------------------------------------------------------------


def test_no_model_takes_the_only_served_one() -> None:
    with FakeOpenAIServer(models=("/srv/smollm2",)) as srv:
        srv.reply("hi")
        llm = OpenAIChatLLM(base_url=srv.base_url)
        assert llm.list_models() == ("/srv/smollm2",)
        llm.complete(START, (), LLMSettings())
        assert srv.requests[-1].body["model"] == "/srv/smollm2" and llm.model == "/srv/smollm2"


@pytest.mark.parametrize(
    "models, match",
    [
        (("a", "b"), "serves 2: a, b; choose one"),
        ((), "lists none"),
        ('{"data": 5}', "no model list"),
        ("<html>", "not JSON"),
    ],
)
def test_no_model_and_no_single_served_one_is_clear(models: object, match: str) -> None:
    with FakeOpenAIServer(models=models) as srv:  # type: ignore[arg-type]
        with pytest.raises(LLMError, match=match):
            OpenAIChatLLM(base_url=srv.base_url).complete(START, (), LLMSettings())
        assert all(r.method == "GET" for r in srv.requests)


# ---- whole episodes: whatever the server sends, Navigator.run ends with a status -------------


@pytest.fixture(scope="module")
def episode_server() -> Iterator[FakeOpenAIServer]:
    with FakeOpenAIServer() as srv:
        yield srv


@pytest.fixture(scope="module")
def loft(episode_server: FakeOpenAIServer) -> SimSession:
    llm = OpenAIChatLLM("m", base_url=episode_server.base_url, retries=0, timeout_s=5.0)
    return build_sim_session("home_studio_loft", llm=llm, monitor="none")


def run_one(session: SimSession, server: FakeOpenAIServer) -> Episode:
    ep = session.navigator.run("toilet", start="bathroom")
    server.clear()  # entries an early end left unused must not leak into the next run
    return ep


@pytest.mark.parametrize(
    "body, reason",
    [
        ("[" * 50_000 + "]" * 50_000, "nested too deeply"),
        ('{"choices": "no"}', "no choices"),
        ('{"usage": {"prompt_tokens": ' + "7" * 5000 + "}}", "malformed reply"),
    ],
)
def test_hostile_reply_ends_the_episode_llm_error(
    loft: SimSession, episode_server: FakeOpenAIServer, body: str, reason: str
) -> None:
    episode_server.garbage(body)
    ep = run_one(loft, episode_server)
    assert ep.status == "llm_error" and reason in ep.message


def test_odd_usage_does_not_end_the_episode(
    loft: SimSession, episode_server: FakeOpenAIServer
) -> None:
    episode_server.reply(("get_route", {"goal": "toilet"}), usage={"prompt_tokens": [3]})
    episode_server.reply(("finish", {"success": False}), usage=float("nan"))
    ep = run_one(loft, episode_server)
    assert ep.status == "failed" and ep.llm_calls == 2 and ep.prompt_tokens > 0


def test_unparsable_call_is_fed_back_and_the_episode_goes_on(
    loft: SimSession, episode_server: FakeOpenAIServer
) -> None:
    episode_server.garbage(json.dumps({"detail": UNPARSABLE}), status=400)
    episode_server.reply(("finish", {"success": False, "message": "giving up"}))
    ep = run_one(loft, episode_server)
    assert ep.status == "failed" and ep.llm_calls == 2, ep.message
    (error,) = [m for m in ep.transcript if isinstance(m, ToolResultMessage) and m.is_error]
    assert "arguments of get_route are not a JSON object" in error.content
    assert "could not parse region as JSON" in error.content
    feedback = episode_server.requests[-1].body["messages"]
    assert feedback[-1]["role"] == "tool" and "could not parse" in feedback[-1]["content"]


def test_a_schema_copy_after_a_call_is_run_with_a_note(
    loft: SimSession, episode_server: FakeOpenAIServer
) -> None:
    episode_server.reply(("get_route", {"goal": "toilet"}))
    episode_server.garbage(SCHEMA_COPY_400, status=400)
    episode_server.reply(("finish", {"success": False, "message": "stop here"}))
    ep = loft.navigator.run("toilet", start="kitchen")  # the CLI's default start
    episode_server.clear()
    assert ep.status == "failed" and ep.snippets == 1 and ep.llm_calls == 3, ep.message
    answer = episode_server.requests[-1].body["messages"][-1]
    assert (
        answer["role"] == "tool"
        and "(note: your call's arguments did not parse" in (answer["content"])
    )


_leaf = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**20), max_value=10**20),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["get_route", "finish", "stop", "length", "tool_calls", "toilet", "{"]),
)
_json = st.recursive(
    _leaf,
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3)
    ),
    max_leaves=12,
)


def _maybe(value: st.SearchStrategy[object]) -> st.SearchStrategy[object]:
    return st.one_of(value, _json)


_function = st.fixed_dictionaries(
    {"name": _maybe(st.sampled_from(["get_route", "finish", "replan", "nope"]))},
    optional={
        "arguments": _maybe(
            st.sampled_from(['{"goal": "toilet"}', '{"success": false}', "{", "[]"])
        )
    },
)
_call = st.fixed_dictionaries(
    {"function": _maybe(_function)}, optional={"id": _json, "type": _json}
)
_message = st.fixed_dictionaries(
    {},
    optional={"role": _json, "content": _json, "tool_calls": _maybe(st.lists(_call, max_size=2))},
)
_choice = st.fixed_dictionaries(
    {"message": _maybe(_message)}, optional={"finish_reason": _json, "index": _json}
)
_completion = st.fixed_dictionaries(
    {"choices": _maybe(st.lists(_choice, max_size=2))},
    optional={"usage": _json, "model": _json, "id": _json},
)
_bodies = st.one_of(
    _completion.map(json.dumps),
    _json.map(json.dumps),
    st.binary(max_size=40),
    st.sampled_from(["[" * 3000 + "]" * 3000, '{"detail": "' + "x" * 50 + '"}']),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(body=_bodies, status=st.sampled_from([200, 200, 200, 400, 404, 500]))
def test_random_replies_never_escape_navigator_run(
    loft: SimSession, episode_server: FakeOpenAIServer, body: str | bytes, status: int
) -> None:
    episode_server.garbage(body, status=status)
    ep = run_one(loft, episode_server)
    assert ep.status in EPISODE_STATUSES and ep.message
