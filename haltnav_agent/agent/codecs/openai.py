"""OpenAI Chat Completions: messages, tools and tool choice out; a completion back in.

The details that cause bugs on this wire: ``arguments`` is a JSON *string*, results go back as
``role=tool`` messages keyed by ``tool_call_id``, and every call must be answered before the next
request.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from haltnav_agent.agent.codecs.common import (
    call_arguments_text,
    parse_tool_call,
    result_text,
    wire_parameters,
)
from haltnav_agent.errors import LLMError
from haltnav_agent.messages import (
    AssistantMessage,
    LLMResponse,
    Message,
    ToolCall,
    ToolSpec,
    Usage,
)

__all__ = [
    "assistant_from_openai",
    "message_to_openai",
    "messages_to_openai",
    "parse_chat_completion",
    "tool_choice_to_openai",
    "tool_to_openai",
    "tools_to_openai",
]


def tool_to_openai(spec: ToolSpec, *, strict: bool = False) -> dict[str, Any]:
    """One tool declaration: ``{"type": "function", "function": {...}}``."""
    function: dict[str, Any] = {
        "name": spec.name,
        "description": spec.description,
        "parameters": wire_parameters(spec.parameters),
    }
    if strict:
        function["strict"] = True
    return {"type": "function", "function": function}


def tools_to_openai(specs: Sequence[ToolSpec], *, strict: bool = False) -> list[dict[str, Any]]:
    """Every tool declaration, in order."""
    return [tool_to_openai(s, strict=strict) for s in specs]


def tool_choice_to_openai(choice: str, specs: Sequence[ToolSpec]) -> str | dict[str, Any]:
    """``auto``/``none``/``required`` pass through; a tool name becomes a forced function.

    Raises:
        LLMError: The choice names no offered tool.
    """
    if choice in ("auto", "none", "required"):
        return choice
    if choice not in {s.name for s in specs}:
        names = ", ".join(s.name for s in specs) or "none"
        raise LLMError(f"tool_choice {choice!r} is not one of the offered tools ({names})")
    return {"type": "function", "function": {"name": choice}}


def message_to_openai(message: Message) -> dict[str, Any]:
    """One message as a Chat Completions message dict."""
    if message.kind == "system":
        return {"role": "system", "content": message.content}
    if message.kind == "user":
        return {"role": "user", "content": message.content}
    if message.kind == "tool_result":
        # The wire has no error flag, so the text carries it.
        return {
            "role": "tool",
            "tool_call_id": message.tool_call_id,
            "content": result_text(message),
        }
    out: dict[str, Any] = {"role": "assistant", "content": message.content or None}
    if message.tool_calls:
        out["tool_calls"] = [_call_to_openai(c) for c in message.tool_calls]
    return out


def messages_to_openai(messages: Sequence[Message]) -> list[dict[str, Any]]:
    """A whole transcript as Chat Completions messages."""
    return [message_to_openai(m) for m in messages]


def _call_to_openai(call: ToolCall) -> dict[str, Any]:
    return {
        "id": call.id,
        "type": "function",
        "function": {"name": call.name, "arguments": call_arguments_text(call)},
    }


def assistant_from_openai(message: Mapping[str, Any], *, first_index: int = 1) -> AssistantMessage:
    """Parse ``choices[i].message``; malformed arguments become calls with ``parse_error``.

    Args:
        message: The assistant message dict.
        first_index: Number used for ids the server left out (``call_<n>``).

    Raises:
        LLMError: The message is not shaped like a Chat Completions assistant message.
    """
    if not isinstance(message, Mapping):
        raise LLMError(f"malformed reply: message is {type(message).__name__}, not an object")
    content = message.get("content")
    if content is not None and not isinstance(content, str):
        content = _flatten_content(content)
    raw_calls = message.get("tool_calls") or []
    if not isinstance(raw_calls, list):
        raise LLMError("malformed reply: tool_calls is not a list")
    calls = []
    for i, raw in enumerate(raw_calls):
        function = raw.get("function") if isinstance(raw, Mapping) else None
        if not isinstance(function, Mapping) or not isinstance(function.get("name"), str):
            raise LLMError(f"malformed reply: tool_calls[{i}] has no function name")
        # Some local servers omit ids; answers must still be matched to calls.
        call_id = raw.get("id") or f"call_{first_index + i}"
        calls.append(parse_tool_call(str(call_id), function["name"], function.get("arguments")))
    return AssistantMessage(content=content or None, tool_calls=tuple(calls))


def _flatten_content(content: Any) -> str:
    if isinstance(content, list):
        parts = [p.get("text", "") for p in content if isinstance(p, Mapping)]
        return "".join(str(p) for p in parts)
    raise LLMError(f"malformed reply: content is {type(content).__name__}")


def parse_chat_completion(body: Any, *, first_index: int = 1) -> LLMResponse:
    """Parse a whole ``chat.completion`` object into a response.

    Raises:
        LLMError: The body is not a chat completion (no choices, no message).
    """
    if not isinstance(body, Mapping):
        raise LLMError(f"malformed reply: expected a JSON object, got {type(body).__name__}")
    choices = body.get("choices")
    if not isinstance(choices, list) or not choices or not isinstance(choices[0], Mapping):
        raise LLMError(f"malformed reply: no choices in {_preview(body)}")
    choice = choices[0]
    if "message" not in choice:
        raise LLMError(f"malformed reply: choices[0] has no message in {_preview(body)}")
    message = assistant_from_openai(choice["message"], first_index=first_index)
    raw_usage = body.get("usage")
    usage: Mapping[str, Any] = raw_usage if isinstance(raw_usage, Mapping) else {}
    return LLMResponse(
        message=message,
        usage=Usage(
            prompt_tokens=int(usage.get("prompt_tokens") or 0),
            completion_tokens=int(usage.get("completion_tokens") or 0),
        ),
        finish_reason=str(choice.get("finish_reason") or "stop"),
        model=str(body.get("model") or ""),
    )


def _preview(body: Any, limit: int = 200) -> str:
    text = repr(body)
    return text if len(text) <= limit else text[:limit] + "..."
