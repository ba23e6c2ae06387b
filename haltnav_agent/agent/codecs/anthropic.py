"""Anthropic Messages: tools, content blocks and ``tool_use`` / ``tool_result`` pairing.

On this wire the system prompt is a top-level field, ``input`` is an object, and results go in
the next *user* turn as ``tool_result`` blocks that must come before any text in that turn.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from haltnav_agent.agent.codecs.common import parse_tool_call, wire_parameters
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
    "AnthropicConversation",
    "assistant_from_anthropic",
    "messages_to_anthropic",
    "parse_message_response",
    "tool_choice_to_anthropic",
    "tool_to_anthropic",
    "tools_to_anthropic",
]


@dataclass(frozen=True)
class AnthropicConversation:
    """A transcript split the way the Messages API wants it.

    Attributes:
        system: The system prompt (all system messages joined), or None.
        messages: Alternating user/assistant turns of content blocks.
    """

    system: str | None
    messages: list[dict[str, Any]] = field(default_factory=list)

    def request_body(
        self, model: str, tools: Sequence[ToolSpec], *, max_tokens: int, tool_choice: str = "auto"
    ) -> dict[str, Any]:
        """A complete ``POST /v1/messages`` body."""
        body: dict[str, Any] = {"model": model, "max_tokens": max_tokens}
        if self.system:
            body["system"] = self.system
        body["messages"] = self.messages
        if tools:
            body["tools"] = tools_to_anthropic(tools)
            body["tool_choice"] = tool_choice_to_anthropic(tool_choice, tools)
        return body


def tool_to_anthropic(spec: ToolSpec) -> dict[str, Any]:
    """One tool declaration: ``{"name", "description", "input_schema"}``."""
    return {
        "name": spec.name,
        "description": spec.description,
        "input_schema": wire_parameters(spec.parameters),
    }


def tools_to_anthropic(specs: Sequence[ToolSpec]) -> list[dict[str, Any]]:
    """Every tool declaration, in order."""
    return [tool_to_anthropic(s) for s in specs]


def tool_choice_to_anthropic(choice: str, specs: Sequence[ToolSpec]) -> dict[str, Any]:
    """``auto``/``required``/``none`` or a tool name as an Anthropic ``tool_choice``.

    Raises:
        LLMError: The choice names no offered tool.
    """
    fixed = {"auto": {"type": "auto"}, "required": {"type": "any"}, "none": {"type": "none"}}
    if choice in fixed:
        return fixed[choice]
    if choice not in {s.name for s in specs}:
        names = ", ".join(s.name for s in specs) or "none"
        raise LLMError(f"tool_choice {choice!r} is not one of the offered tools ({names})")
    return {"type": "tool", "name": choice}


def messages_to_anthropic(messages: Sequence[Message]) -> AnthropicConversation:
    """Split off the system prompt and merge turns so that roles alternate."""
    system: list[str] = []
    turns: list[dict[str, Any]] = []

    def add(role: str, blocks: list[dict[str, Any]]) -> None:
        if turns and turns[-1]["role"] == role:
            turns[-1]["content"].extend(blocks)
        else:
            turns.append({"role": role, "content": blocks})

    for m in messages:
        if m.kind == "system":
            system.append(m.content)
        elif m.kind == "user":
            add("user", [{"type": "text", "text": m.content}])
        elif m.kind == "tool_result":
            block: dict[str, Any] = {
                "type": "tool_result",
                "tool_use_id": m.tool_call_id,
                "content": m.content,
            }
            if m.is_error:
                block["is_error"] = True
            add("user", [block])
        else:
            blocks: list[dict[str, Any]] = []
            if m.content:
                blocks.append({"type": "text", "text": m.content})
            for c in m.tool_calls:
                # ``input`` must be an object; an unparsable call is answered by an error result.
                blocks.append(
                    {"type": "tool_use", "id": c.id, "name": c.name, "input": c.arguments or {}}
                )
            add("assistant", blocks)
    for turn in turns:
        if turn["role"] == "user":
            # tool_result blocks must open the user turn that follows the tool_use.
            turn["content"].sort(key=lambda b: b["type"] != "tool_result")
    return AnthropicConversation(system="\n\n".join(system) or None, messages=turns)


def assistant_from_anthropic(content: Sequence[Mapping[str, Any]]) -> AssistantMessage:
    """Parse the content blocks of a reply.

    Raises:
        LLMError: A block is not an object or a ``tool_use`` block lacks its id or name.
    """
    texts: list[str] = []
    calls = []
    for i, block in enumerate(content):
        if not isinstance(block, Mapping):
            raise LLMError(f"malformed reply: content[{i}] is not an object")
        if block.get("type") == "text":
            texts.append(str(block.get("text", "")))
        elif block.get("type") == "tool_use":
            if not isinstance(block.get("id"), str) or not isinstance(block.get("name"), str):
                raise LLMError(f"malformed reply: tool_use block {i} lacks id or name")
            raw = block.get("input")
            if isinstance(raw, Mapping):
                calls.append(parse_tool_call(block["id"], block["name"], raw))
            else:
                calls.append(
                    ToolCall(
                        id=block["id"],
                        name=block["name"],
                        raw_arguments=repr(raw),
                        parse_error=f"input must be an object, got {type(raw).__name__}",
                    )
                )
    return AssistantMessage(content="".join(texts) or None, tool_calls=tuple(calls))


def parse_message_response(body: Any) -> LLMResponse:
    """Parse a whole Messages API response.

    Raises:
        LLMError: The body is not a message object.
    """
    if not isinstance(body, Mapping) or not isinstance(body.get("content"), list):
        raise LLMError("malformed reply: expected a message object with a content list")
    raw_usage = body.get("usage")
    usage: Mapping[str, Any] = raw_usage if isinstance(raw_usage, Mapping) else {}
    return LLMResponse(
        message=assistant_from_anthropic(body["content"]),
        usage=Usage(
            prompt_tokens=int(usage.get("input_tokens") or 0),
            completion_tokens=int(usage.get("output_tokens") or 0),
        ),
        finish_reason=str(body.get("stop_reason") or "end_turn"),
        model=str(body.get("model") or ""),
    )
