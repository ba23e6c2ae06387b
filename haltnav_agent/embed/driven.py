"""Episodes driven from outside: an app's own model (MCP client, OpenAI tool calls) calls the tools.

``Navigator.run`` owns the loop when haltnav's dispatcher model decides. Here the caller decides
instead: each tool call is executed against one open :class:`DrivenEpisode`, which records the
calls and results as a transcript and becomes an :class:`Episode` once ``finish`` is called.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

from pydantic import BaseModel, ConfigDict, Field

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.episode import Episode, EpisodeStatus
from haltnav_agent.agent.events import ToolExecuted
from haltnav_agent.agent.loop import LoopResult
from haltnav_agent.agent.navigator import Navigator
from haltnav_agent.agent.toolkit import Tool, ToolBox, ToolOutput
from haltnav_agent.messages import AssistantMessage, Message, ToolCall, ToolResultMessage
from haltnav_agent.types import Pose

__all__ = [
    "SESSION_TOOLS",
    "DrivenEpisode",
    "NavigateArgs",
    "NavigateOutput",
    "SessionControl",
    "StartArgs",
    "StartOutput",
    "error_result",
    "session_toolbox",
]


def error_result(call: ToolCall, message: str, status: str = "error") -> ToolResultMessage:
    """An error answer to ``call`` in the same shape the ToolBox gives."""
    return ToolResultMessage(
        tool_call_id=call.id,
        name=call.name,
        content=f"ERROR: {message}",
        is_error=True,
        data={"status": status, "error": message},
    )


@dataclass
class DrivenEpisode:
    """One episode whose tool calls arrive from outside.

    Attributes:
        ctx: The episode's tool context.
        start: The pose it started at.
        goal: The goal query once known (``get_route`` or ``start_episode`` sets it).
        transcript: Every call (as a one-call assistant turn) and its result, in order.
    """

    ctx: NavContext
    start: Pose
    transcript: list[Message] = field(default_factory=list)

    @property
    def goal(self) -> str:
        """The goal query, or an empty string before one is set."""
        return self.ctx.goal.query if self.ctx.goal is not None else ""

    @property
    def finished(self) -> bool:
        """Whether ``finish`` was called."""
        return self.ctx.finished is not None

    def execute(self, toolbox: ToolBox[NavContext], call: ToolCall) -> ToolResultMessage:
        """Run one navigation tool call, record it and emit ``ToolExecuted``."""
        answer = toolbox.execute(self.ctx, call)
        self.transcript += [AssistantMessage(tool_calls=(call,)), answer]
        self.ctx.events.emit(
            ToolExecuted(call.name, call.arguments, answer.is_error, answer.content[:200])
        )
        return answer

    def close(
        self, navigator: Navigator, status: EpisodeStatus | None = None, message: str = ""
    ) -> Episode:
        """End the episode: ``finish``'s outcome, or ``status`` (e.g. ``cancelled``).

        The outside model's turns are not seen here, so ``llm_calls`` counts the calls received
        (each recorded as a one-call turn) and the token counts stay 0.
        """
        ctx = self.ctx
        if status is None:
            status = ctx.finished or "no_finish"
            message = message or ctx.finish_message
            if status == "failed" and ctx.no_route_message:
                status = "no_route"
        calls = sum(1 for m in self.transcript if isinstance(m, AssistantMessage))
        loop = LoopResult(status, message, calls, 0, 0, tuple(self.transcript))
        return navigator.close_context(ctx, self.start, self.goal, status, message, loop)


# ---- session tools: what a remote client needs besides the navigation tools -----------------


class SessionControl(Protocol):
    """What the session tools need from a session (``NavSession`` implements it)."""

    def start_episode(self, goal: str, start: str | None = None) -> StartOutput:
        """Open a tool-driven episode."""
        ...

    def navigate(
        self,
        goal: str,
        start: str | None = None,
        *,
        via: Sequence[str] = (),
        avoid: Sequence[str] = (),
    ) -> NavigateOutput:
        """Run a whole episode with the session's own dispatcher."""
        ...


class _Args(BaseModel):
    model_config = ConfigDict(extra="forbid")


class StartArgs(_Args):
    """Arguments of start_episode."""

    goal: str = Field(description="An area name or id, an object name, or 'x,y[,level]'.")
    start: str | None = Field(
        None, description="Where to place the robot first (area or 'x,y[,level]'); default: stay."
    )


class NavigateArgs(StartArgs):
    """Arguments of navigate."""

    via: list[str] = Field(
        default_factory=list, max_length=6, description="Areas or objects to pass, in order."
    )
    avoid: list[str] = Field(
        default_factory=list,
        max_length=8,
        description="Areas (names or ids) or kinds (stairs, elevator, corridor) to avoid.",
    )


class StartOutput(ToolOutput):
    """The episode that was opened."""

    status: Literal["ok", "error"]
    goal: str = ""
    goal_area: str | None = None
    robot_area: str | None = None
    pose: list[float | str | None] = Field(default_factory=list)
    message: str = ""

    def to_text(self) -> str:
        """One line for the model."""
        if self.status != "ok":
            return f"ERROR: {self.message}"
        return (
            f"episode started: goal {self.goal} (area {self.goal_area}); robot in "
            f"{self.robot_area}; next: query_osmag_subgraph or get_route"
        )


class NavigateOutput(ToolOutput):
    """A whole episode run by the session's own dispatcher."""

    status: str
    success: bool = False
    goal: str = ""
    message: str = ""
    summary: dict[str, Any] = Field(default_factory=dict)

    def to_text(self) -> str:
        """One line for the model."""
        s = self.summary
        return (
            f"navigation {self.status}: {self.message} ({s.get('steps', 0)} steps, "
            f"{s.get('halts', 0)} halts, {s.get('replans', 0)} replans)"
        )


def start_episode(ctx: SessionControl, args: StartArgs) -> StartOutput:
    """Start a navigation episode toward a goal; then drive it with the navigation tools.

    An episode still open is ended as cancelled. Finish with finish(success=...).
    """
    return ctx.start_episode(args.goal, args.start)


def navigate(ctx: SessionControl, args: NavigateArgs) -> NavigateOutput:
    """Navigate to a goal in one call, letting the robot's own dispatcher choose the snippets."""
    return ctx.navigate(args.goal, args.start, via=args.via, avoid=args.avoid)


SESSION_TOOLS: tuple[Tool[SessionControl], ...] = (
    Tool.from_function(start_episode),
    Tool.from_function(navigate),
)


def session_toolbox() -> ToolBox[SessionControl]:
    """The session tools as one ToolBox."""
    return ToolBox(SESSION_TOOLS)
