"""Model Context Protocol: tool declarations, ``tools/call`` params and call results.

Plain dicts in the shape of ``mcp.types`` (``inputSchema``/``outputSchema`` camel case on the wire),
so the core does not depend on the ``mcp`` package.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from haltnav_agent.agent.codecs.common import parse_tool_call, wire_parameters
from haltnav_agent.errors import UserError
from haltnav_agent.messages import ToolCall, ToolResultMessage, ToolSpec

__all__ = [
    "tool_call_from_mcp",
    "tool_from_mcp",
    "tool_result_to_mcp",
    "tool_to_mcp",
    "tools_to_mcp",
]


def tool_to_mcp(spec: ToolSpec) -> dict[str, Any]:
    """One tool as an MCP ``Tool``; ``outputSchema`` only when the result is structured."""
    out: dict[str, Any] = {
        "name": spec.name,
        "description": spec.description,
        "inputSchema": wire_parameters(spec.parameters),
    }
    # MCP requires an object schema for structured output.
    if spec.result_schema is not None and spec.result_schema.get("type") == "object":
        out["outputSchema"] = spec.result_schema
    return out


def tools_to_mcp(specs: Sequence[ToolSpec]) -> list[dict[str, Any]]:
    """Every tool, in order (the ``tools`` list of a ``tools/list`` result)."""
    return [tool_to_mcp(s) for s in specs]


def tool_from_mcp(tool: Mapping[str, Any]) -> ToolSpec:
    """An MCP ``Tool`` dict as a spec (to offer a remote server's tools to a model).

    Raises:
        UserError: The dict has no name or no object ``inputSchema``.
    """
    name = tool.get("name")
    schema = tool.get("inputSchema")
    if not isinstance(name, str) or not isinstance(schema, Mapping):
        raise UserError(f"MCP tool {name!r} needs a name and an object inputSchema")
    output = tool.get("outputSchema")
    return ToolSpec(
        name=name,
        description=str(tool.get("description") or ""),
        parameters=dict(schema),
        result_schema=dict(output) if isinstance(output, Mapping) else None,
    )


def tool_call_from_mcp(call_id: str, params: Mapping[str, Any]) -> ToolCall:
    """The params of a ``tools/call`` request as a call; bad arguments become ``parse_error``."""
    arguments = params.get("arguments")
    if arguments is not None and not isinstance(arguments, Mapping):
        return ToolCall(
            id=call_id,
            name=str(params.get("name", "")),
            raw_arguments=repr(arguments),
            parse_error=f"arguments must be an object, got {type(arguments).__name__}",
        )
    return parse_tool_call(call_id, str(params.get("name", "")), arguments or {})


def tool_result_to_mcp(result: ToolResultMessage) -> dict[str, Any]:
    """A result as an MCP ``CallToolResult`` (text content plus structured content)."""
    out: dict[str, Any] = {
        "content": [{"type": "text", "text": result.content}],
        "isError": result.is_error,
    }
    if result.data is not None:
        out["structuredContent"] = result.data
    return out
