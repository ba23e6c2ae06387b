"""The Hermes / Qwen2.5 text protocol: tools in ``<tools>``, calls in ``<tool_call>`` tags.

Used with models whose chat template knows no tools: the tool list goes into the system prompt,
calls are parsed out of the generated text, and results go back as ``<tool_response>`` blocks in
a user turn. ``prompts/hermes_tools.j2`` renders the same text from :func:`messages_to_template`.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from haltnav_agent.agent.codecs.common import parse_tool_call, result_text
from haltnav_agent.agent.codecs.openai import tools_to_openai
from haltnav_agent.messages import (
    AssistantMessage,
    Message,
    SystemMessage,
    ToolCall,
    ToolResultMessage,
    ToolSpec,
    UserMessage,
)

__all__ = [
    "HermesParse",
    "TOOLS_INTRO",
    "TOOLS_OUTRO",
    "messages_to_template",
    "parse_tool_calls",
    "render_messages",
    "render_tool_call",
    "tools_block",
]

TOOLS_INTRO = (
    "# Tools\n\nYou may call one or more functions to assist with the user query.\n\n"
    "You are provided with function signatures within <tools></tools> XML tags:\n<tools>"
)
TOOLS_OUTRO = (
    "\n</tools>\n\nFor each function call, return a json object with function name and arguments "
    "within <tool_call></tool_call> XML tags:\n<tool_call>\n"
    '{"name": <function-name>, "arguments": <args-json-object>}\n</tool_call>'
)

_CALL = re.compile(r"<tool_call>(.+?)</tool_call>", re.DOTALL)
_NAME = re.compile(r'"name"\s*:\s*"([^"\\]*)"')


@dataclass(frozen=True)
class HermesParse:
    """What a generated text contained.

    Attributes:
        content: The text outside the ``<tool_call>`` blocks, or None when there is none.
        tool_calls: Every call, in order; malformed ones carry ``parse_error``.
    """

    content: str | None
    tool_calls: tuple[ToolCall, ...]

    def to_message(self) -> AssistantMessage:
        """The parse as an assistant turn."""
        return AssistantMessage(content=self.content, tool_calls=self.tool_calls)


def tools_block(specs: Sequence[ToolSpec]) -> str:
    """The ``# Tools`` section of the system prompt, one JSON declaration per line."""
    lines = "".join("\n" + json.dumps(t, ensure_ascii=False) for t in tools_to_openai(specs))
    return TOOLS_INTRO + lines + TOOLS_OUTRO


def render_tool_call(call: ToolCall) -> str:
    """One call as the model should write it; an unparsed call keeps its raw arguments."""
    if call.arguments is None:
        args = call.raw_arguments or "{}"
    else:
        args = json.dumps(call.arguments, ensure_ascii=False)
    name = json.dumps(call.name, ensure_ascii=False)
    return f'<tool_call>\n{{"name": {name}, "arguments": {args}}}\n</tool_call>'


def render_messages(messages: Sequence[Message], specs: Sequence[ToolSpec]) -> list[dict[str, str]]:
    """The transcript as plain ``{"role", "content"}`` turns (system, user, assistant only)."""
    out: list[dict[str, str]] = []
    system = [m.content for m in messages if m.kind == "system"]
    if specs:
        system.append(tools_block(specs))
    if system:
        out.append({"role": "system", "content": "\n\n".join(system)})
    for m in messages:
        if m.kind == "system":
            continue
        if m.kind == "user":
            out.append({"role": "user", "content": m.content})
        elif m.kind == "tool_result":
            block = f"<tool_response>\n{result_text(m)}\n</tool_response>"
            if (
                out
                and out[-1]["role"] == "user"
                and out[-1]["content"].endswith("</tool_response>")
            ):
                out[-1]["content"] += "\n" + block
            else:
                out.append({"role": "user", "content": block})
        else:
            parts = [m.content] if m.content else []
            parts.extend(render_tool_call(c) for c in m.tool_calls)
            out.append({"role": "assistant", "content": "\n".join(parts)})
    return out


def messages_to_template(messages: Sequence[Message]) -> list[dict[str, Any]]:
    """The transcript in the transformers chat format (arguments as a dict, ``role=tool``).

    An unparsed call keeps its raw argument string, which the Hermes template writes verbatim.
    """
    out: list[dict[str, Any]] = []
    for m in messages:
        if isinstance(m, SystemMessage | UserMessage):
            out.append({"role": m.kind, "content": m.content})
        elif isinstance(m, ToolResultMessage):
            out.append({"role": "tool", "name": m.name, "content": result_text(m)})
        else:
            calls = [
                {
                    "id": c.id,
                    "type": "function",
                    "function": {
                        "name": c.name,
                        "arguments": (c.raw_arguments or "{}")
                        if c.arguments is None
                        else c.arguments,
                    },
                }
                for c in m.tool_calls
            ]
            turn: dict[str, Any] = {"role": "assistant", "content": m.content or ""}
            if calls:
                turn["tool_calls"] = calls
            out.append(turn)
    return out


def parse_tool_calls(text: str, *, first_index: int = 1) -> HermesParse:
    """Find every ``<tool_call>`` in generated text; a block that does not parse is malformed.

    Args:
        text: The generated text.
        first_index: Number of the first generated id (``call_<n>``); the protocol has no ids.
    """
    calls: list[ToolCall] = []
    for match in _CALL.finditer(text):
        calls.append(_parse_body(match.group(1), f"call_{first_index + len(calls)}"))
    rest = _CALL.sub("", text)
    # A model cut off by the token limit leaves an open tag; that is a malformed call too.
    open_at = rest.find("<tool_call>")
    if open_at >= 0:
        body = rest[open_at + len("<tool_call>") :]
        call = _parse_body(body, f"call_{first_index + len(calls)}")
        if call.parse_error is None:
            call = call.model_copy(update={"parse_error": "unterminated <tool_call> tag"})
        calls.append(call)
        rest = rest[:open_at]
    content = rest.strip() or None
    return HermesParse(content=content, tool_calls=tuple(calls))


def _parse_body(body: str, call_id: str) -> ToolCall:
    raw = body.strip()
    name_match = _NAME.search(raw)
    guessed = name_match.group(1) if name_match else ""
    try:
        value = json.loads(raw)
    except json.JSONDecodeError as exc:
        return ToolCall(
            id=call_id,
            name=guessed,
            raw_arguments=raw,
            parse_error=f"tool call is not valid JSON: {exc.msg} at column {exc.colno}",
        )
    if not isinstance(value, dict) or not isinstance(value.get("name"), str):
        return ToolCall(
            id=call_id,
            name=guessed,
            raw_arguments=raw,
            parse_error='tool call must be a JSON object with a string "name"',
        )
    args = value.get("arguments", value.get("parameters", {}))
    if isinstance(args, dict | str):
        return parse_tool_call(call_id, value["name"], args)
    return ToolCall(
        id=call_id,
        name=value["name"],
        raw_arguments=json.dumps(args),
        parse_error=f"arguments must be a JSON object, got {type(args).__name__}",
    )
