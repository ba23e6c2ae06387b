"""OpenAIChatLLM against a real HTTP server on loopback (FakeOpenAIServer)."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator

import pytest

from haltnav_agent.agent.llm.openai_chat import OpenAIChatLLM
from haltnav_agent.errors import LLMError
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
        llm._post_with_retries(json.dumps(body).encode())
    body["messages"].append({"role": "tool", "tool_call_id": "call_2", "content": "x"})
    with pytest.raises(LLMError, match="must be a response to a preceeding message"):
        llm._post_with_retries(json.dumps(body).encode())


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
