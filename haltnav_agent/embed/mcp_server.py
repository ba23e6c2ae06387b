"""The navigation tools as a Model Context Protocol server (official SDK 2.x, ``MCPServer``).

Each tool is registered from the ToolBox (name, description, argument and result models), so the
published ``inputSchema`` is exactly the tool's spec and ``outputSchema`` its result model. A call
returns the compact text as content plus the structured result; a bad call or a tool failure is
an ``is_error`` result the client's model can read and correct. Every call runs through
:meth:`NavSession.execute`, one at a time, with its own cancel event: a cancelled request that
is still queued never runs, a cancelled ``navigate`` ends ``cancelled``, a cancelled snippet stops
the robot, and no other client's request is touched.

Needs the ``mcp`` extra: ``pip install 'haltnav-agent[mcp]'``.
"""

from __future__ import annotations

import functools
import inspect
import itertools
import json
import threading
from typing import TYPE_CHECKING, Annotated, Any

from haltnav_agent.agent.toolkit import Tool
from haltnav_agent.embed.session import NavSession
from haltnav_agent.errors import DependencyMissing
from haltnav_agent.messages import ToolCall, ToolResultMessage

if TYPE_CHECKING:
    from mcp.server import MCPServer
    from mcp.server.mcpserver.tools import Tool as MCPTool
    from mcp.types import CallToolResult

__all__ = ["INSTRUCTIONS", "build_mcp_server", "serve_stdio"]

INSTRUCTIONS = (
    "HaltNav drives one robot over an osmAG map. Call start_episode(goal) with the user's words; "
    "if it says the goal is not set, ground them yourself: find_places(query) lists candidate "
    "places with evidence and route cost, set_goal(place=ref) commits one (or candidates=[refs] "
    "to try in turn), or finish(success=false) with a question for the user. Then get_route "
    "(goal='goal'), look around with query_osmag_subgraph, and dispatch_snippet through one "
    "passage of the robot's current area at a time, in route order, until a result says AT GOAL; "
    "dispatch_snippet(goal='goal') covers the last leg. If a snippet is HALTED, invalidate that "
    "passage and replan. End with finish(success=...). navigate(goal) does it all in one call."
)


def _require_mcp() -> None:
    try:
        import mcp  # noqa: F401
    except ImportError:
        raise DependencyMissing("mcp", "mcp", "The MCP server") from None


def _to_call_result(answer: ToolResultMessage) -> CallToolResult:
    from mcp.types import CallToolResult, TextContent

    return CallToolResult(
        content=[TextContent(type="text", text=answer.content)],
        structured_content=answer.data,
        is_error=answer.is_error,
    )


def _signature(tool: Tool[Any]) -> inspect.Signature:
    """A keyword-only signature mirroring the argument model, so the SDK validates alike."""
    from mcp.types import CallToolResult

    params = [
        inspect.Parameter(
            name,
            inspect.Parameter.KEYWORD_ONLY,
            annotation=Annotated[field.annotation, field],
            default=inspect.Parameter.empty if field.is_required() else field.default,
        )
        for name, field in tool.args_model.model_fields.items()
    ]
    # Annotated[CallToolResult, Model]: the tool builds its own result, validated against Model.
    return inspect.Signature(params, return_annotation=Annotated[CallToolResult, tool.result_model])


def _mcp_tool(session: NavSession, tool: Tool[Any], ids: itertools.count[int]) -> MCPTool:
    import anyio
    import anyio.to_thread
    from mcp.server.mcpserver.tools import Tool as MCPTool

    async def call(**arguments: Any) -> CallToolResult:
        call = ToolCall(
            id=f"mcp_{next(ids)}",
            name=tool.name,
            arguments=arguments,
            raw_arguments=json.dumps(arguments, default=str),
        )
        cancel = threading.Event()  # this request's only: cancelling it stops nothing else
        try:
            # A snippet blocks for many steps: run it in a worker thread, and on cancellation
            # stop the robot (cooperatively) instead of waiting for the snippet to end.
            answer = await anyio.to_thread.run_sync(
                functools.partial(session.execute, call, cancel=cancel), abandon_on_cancel=True
            )
        except anyio.get_cancelled_exc_class():
            cancel.set()
            raise
        return _to_call_result(answer)

    call.__name__ = tool.name
    call.__doc__ = tool.description
    call.__signature__ = _signature(tool)  # type: ignore[attr-defined]
    registered = MCPTool.from_function(
        call, name=tool.name, description=tool.description, structured_output=True
    )
    # Publish the ToolBox's own schema (field descriptions, additionalProperties: false).
    return registered.model_copy(update={"parameters": tool.spec.parameters})


def build_mcp_server(session: NavSession, *, name: str = "haltnav") -> MCPServer:
    """An MCP server exposing the session's tools and its belief.

    Tools: ``start_episode`` and ``navigate`` (session tools), then the navigation tools.
    Resources: ``haltnav://belief`` (the belief as JSON) and ``haltnav://episode`` (the last
    episode's summary).

    Raises:
        DependencyMissing: The ``mcp`` package is not installed.
    """
    _require_mcp()
    from mcp.server import MCPServer

    ids = itertools.count(1)
    tools = [_mcp_tool(session, t, ids) for t in session.tools()]
    server: MCPServer = MCPServer(name, instructions=INSTRUCTIONS, tools=tools)

    @server.resource("haltnav://belief", mime_type="application/json")
    def belief() -> str:
        """The map belief: closed passages, blocked pairs and areas, with their history."""
        return json.dumps(session.belief, sort_keys=True)

    @server.resource("haltnav://episode", mime_type="application/json")
    def episode() -> str:
        """The summary of the last episode that ended (null before the first)."""
        ep = session.last_episode
        return json.dumps(ep.summary() if ep is not None else None, sort_keys=True)

    del belief, episode
    return server


def serve_stdio(session: NavSession, *, name: str = "haltnav") -> None:
    """Serve the session over stdio until the client disconnects (what ``haltnav mcp`` runs)."""
    build_mcp_server(session, name=name).run("stdio")
