"""OpenAI Chat Completions: messages, tools and tool choice out; a completion back in.

The details that cause bugs on this wire: ``arguments`` is a JSON *string*, results go back as
``role=tool`` messages keyed by ``tool_call_id``, and every call must be answered before the next
request.
"""

from __future__ import annotations

import json
import math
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
    "usage_from_openai",
]

_MAX_TOKEN_COUNT = 10**9
"""Token counts above this are not believed (no context window is that long)."""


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


def messages_to_openai(
    messages: Sequence[Message], *, quote_unparsed: bool = False
) -> list[dict[str, Any]]:
    """A whole transcript as Chat Completions messages.

    Args:
        messages: The transcript.
        quote_unparsed: Send arguments that did not parse as a JSON string literal (still what
            the model wrote) instead of as written. Servers that render the history through a
            chat template (vLLM, ``transformers serve``) ``json.loads`` every call's arguments
            and answer HTTP 400 to one that is not JSON.
    """
    out = [message_to_openai(m) for m in messages]
    if quote_unparsed:
        for wire, m in zip(out, messages, strict=True):
            if not isinstance(m, AssistantMessage):
                continue
            for c, call in zip(wire.get("tool_calls") or [], m.tool_calls, strict=True):
                if call.arguments is None:
                    c["function"]["arguments"] = json.dumps(call.raw_arguments)
    return out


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
        raw_id = raw.get("id")
        call_id = raw_id if isinstance(raw_id, str) and raw_id else f"call_{first_index + i}"
        arguments = function.get("arguments")
        if not isinstance(arguments, str | Mapping | None):
            # A number or a list is no arguments object; keep its JSON so the error can show it.
            arguments = json.dumps(arguments)
        calls.append(parse_tool_call(call_id, function["name"], arguments))
    return AssistantMessage(content=content or None, tool_calls=tuple(calls))


def _flatten_content(content: Any) -> str:
    if isinstance(content, list):
        texts = (p.get("text") for p in content if isinstance(p, Mapping))
        return "".join(t for t in texts if isinstance(t, str))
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
    finish = choice.get("finish_reason")
    model = body.get("model")
    return LLMResponse(
        message=message,
        usage=usage_from_openai(body.get("usage")) or Usage(),
        finish_reason=finish if isinstance(finish, str) and finish else "stop",
        model=model if isinstance(model, str) else "",
    )


def usage_from_openai(raw: Any) -> Usage | None:
    """The ``usage`` object as token counts, or None when it is missing or not believable.

    Counts must be whole, finite and between 0 and a billion; servers have sent lists, NaN and
    strings here, and a budget computed from them would be meaningless.
    """
    if not isinstance(raw, Mapping):
        return None
    prompt = _token_count(raw.get("prompt_tokens", 0))
    completion = _token_count(raw.get("completion_tokens", 0))
    if prompt is None or completion is None:
        return None
    return Usage(prompt_tokens=prompt, completion_tokens=completion)


def _token_count(value: Any) -> int | None:
    if value is None:
        return 0
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    if isinstance(value, float) and not (math.isfinite(value) and value.is_integer()):
        return None
    count = int(value)
    return count if 0 <= count <= _MAX_TOKEN_COUNT else None


def _preview(body: Any, limit: int = 200) -> str:
    try:
        text = repr(body)
    except RecursionError:
        return f"a {type(body).__name__} nested too deeply to show"
    return text if len(text) <= limit else text[:limit] + "..."
