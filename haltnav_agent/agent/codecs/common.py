"""What the codecs share: argument parsing, call ids and schema narrowing."""

from __future__ import annotations

import copy
import json
import re
from collections.abc import Mapping, Sequence
from typing import Any

from haltnav_agent.messages import (
    AssistantMessage,
    Message,
    ToolCall,
    ToolResultMessage,
    ToolSpec,
)

__all__ = [
    "call_arguments_text",
    "dump_arguments",
    "next_call_index",
    "parse_tool_call",
    "result_text",
    "unanswered_tool_calls",
    "wire_parameters",
    "with_allowed_values",
]

_COMBINATORS = ("oneOf", "anyOf", "allOf")
# Bounded: a foreign id of thousands of digits must not reach int()'s digit limit.
_MINTED_ID = re.compile(r"call_([0-9]{1,9})")


def parse_tool_call(call_id: str, name: str, raw: str | Mapping[str, Any] | None) -> ToolCall:
    """Build a call from arguments as a model wrote them; never raises on bad arguments.

    Args:
        call_id: The call id.
        name: The tool name as written.
        raw: A JSON string (OpenAI, Hermes), an already parsed object (Anthropic, MCP), or None.

    Returns:
        A call with ``arguments`` set, or with ``arguments=None`` and ``parse_error`` saying why.
    """
    if isinstance(raw, Mapping):
        args = dict(raw)
        return ToolCall(id=call_id, name=name, arguments=args, raw_arguments=dump_arguments(args))
    text = "" if raw is None else str(raw)
    if not text.strip():
        # Tools without parameters are often called with "" instead of "{}" (vLLM #28806).
        return ToolCall(id=call_id, name=name, arguments={}, raw_arguments=text)
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        return ToolCall(
            id=call_id,
            name=name,
            raw_arguments=text,
            parse_error=f"arguments are not valid JSON: {exc.msg} at line {exc.lineno} "
            f"column {exc.colno}",
        )
    if not isinstance(value, dict):
        return ToolCall(
            id=call_id,
            name=name,
            raw_arguments=text,
            parse_error=f"arguments must be a JSON object, got {type(value).__name__}",
        )
    return ToolCall(id=call_id, name=name, arguments=value, raw_arguments=text)


def dump_arguments(arguments: Mapping[str, Any]) -> str:
    """Arguments as the compact JSON string the OpenAI wire carries."""
    return json.dumps(dict(arguments), ensure_ascii=False, separators=(",", ":"))


def call_arguments_text(call: ToolCall) -> str:
    """The argument string to send back for a call: what the model wrote when it did not parse."""
    if call.arguments is None:
        return call.raw_arguments
    return dump_arguments(call.arguments)


ERROR_PREFIX = "ERROR: "


def result_text(result: ToolResultMessage) -> str:
    """A result's text for wires without an error flag: errors start with ``ERROR: ``."""
    if result.is_error and not result.content.startswith(ERROR_PREFIX):
        return ERROR_PREFIX + result.content
    return result.content


def next_call_index(messages: Sequence[Message]) -> int:
    """The number of the next generated id (``call_<n>``), unique in the transcript.

    One more than the calls in ``messages`` or than the highest ``call_<n>`` among them: the
    loop sends only a window of recent messages, where counting alone would repeat an earlier
    id, while ids minted here grow, so the newest ones are in the window.
    """
    count = highest = 0
    for m in messages:
        if isinstance(m, AssistantMessage):
            for c in m.tool_calls:
                count += 1
                if match := _MINTED_ID.fullmatch(c.id):
                    highest = max(highest, int(match.group(1)))
    return 1 + max(count, highest)


def unanswered_tool_calls(messages: Sequence[Message]) -> list[str]:
    """Ids of tool calls that have no result before the next model or user turn.

    Providers reject such histories (OpenAI: "An assistant message with 'tool_calls' must be
    followed by tool messages responding to each 'tool_call_id'"), so callers check first.
    """
    missing: list[str] = []
    pending: list[str] = []
    for m in messages:
        if m.kind == "tool_result":
            if m.tool_call_id in pending:
                pending.remove(m.tool_call_id)
            continue
        missing.extend(pending)
        pending = [c.id for c in m.tool_calls] if isinstance(m, AssistantMessage) else []
    return missing + pending


def wire_parameters(schema: Mapping[str, Any]) -> dict[str, Any]:
    """A parameters schema fit for provider APIs: no ``oneOf``/``anyOf``/``allOf`` at the top.

    OpenAI and Anthropic reject a tool whose schema has them at the root ("input_schema does
    not support oneOf, allOf, or anyOf at the top level") and fail the whole request. They
    stay in the internal spec, where the constrained decoder and the tool's own validation
    still honour them.
    """
    if not any(k in schema for k in _COMBINATORS):
        return dict(schema)
    return {k: v for k, v in schema.items() if k not in _COMBINATORS}


def with_allowed_values(spec: ToolSpec, allowed: Mapping[str, Sequence[str]]) -> ToolSpec:
    """The spec with an ``enum`` on every string property named in ``allowed``.

    A boolean property gets one too when its allowed values are JSON text (``"true"``,
    ``"false"``). Servers with guided decoding enforce the enum; others at least show it to the
    model.
    """
    if not allowed:
        return spec
    params = copy.deepcopy(spec.parameters)
    if not _narrow(params, allowed, params.get("$defs", {})):
        return spec
    return spec.model_copy(update={"parameters": params})


def _narrow(schema: Any, allowed: Mapping[str, Sequence[str]], defs: Mapping[str, Any]) -> bool:
    if not isinstance(schema, dict):
        return False
    changed = False
    for key, prop in (schema.get("properties") or {}).items():
        if not isinstance(prop, dict):
            continue
        if key in allowed and _is_string_schema(prop):
            prop.pop("anyOf", None)
            prop["type"] = "string"
            prop["enum"] = list(allowed[key])
            changed = True
        elif key in allowed and (items := _string_items(prop)) is not None:
            # A list of ids (set_goal's candidates): each item is one of the allowed values.
            items.pop("anyOf", None)
            items["type"] = "string"
            items["enum"] = list(allowed[key])
            changed = True
        elif key in allowed and prop.get("type") == "boolean" and _booleans(allowed[key]):
            prop["enum"] = [v == "true" for v in allowed[key]]
            changed = True
        else:
            changed = _narrow(prop, allowed, defs) or changed
    for name in ("$defs", "items"):
        sub = schema.get(name)
        if isinstance(sub, dict):
            targets = sub.values() if name == "$defs" else [sub]
            for s in targets:
                changed = _narrow(s, allowed, defs) or changed
    return changed


def _booleans(values: Sequence[str]) -> bool:
    """Allowed values of a boolean argument, written as JSON text (``"true"``, ``"false"``)."""
    return bool(values) and all(v in ("true", "false") for v in values)


def _string_items(prop: Mapping[str, Any]) -> dict[str, Any] | None:
    """The item schema of an array of strings (or of an array-or-null), else None."""
    for branch in (prop, *(prop.get("anyOf") or [])):
        if isinstance(branch, dict) and branch.get("type") == "array":
            items = branch.get("items")
            if isinstance(items, dict) and _is_string_schema(items):
                return items
    return None


def _is_string_schema(prop: Mapping[str, Any]) -> bool:
    if prop.get("type") == "string":
        return True
    branches = prop.get("anyOf") or []
    kinds = {b.get("type") for b in branches if isinstance(b, dict)}
    return "string" in kinds and kinds <= {"string", "null"}
