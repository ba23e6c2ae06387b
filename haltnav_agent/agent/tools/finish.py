"""Tool ``finish``: end the episode, saying whether the goal was reached."""

from __future__ import annotations

from pydantic import Field

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.toolkit import Offer, Tool, ToolArgs, ToolOutput
from haltnav_agent.agent.tools.results import (
    DispatchOutput,
    FindPlacesOutput,
    FinishOutput,
    RouteOutput,
)
from haltnav_agent.errors import ToolRetry

__all__ = ["TOOL", "FinishArgs", "finish", "reached_goal"]


class FinishArgs(ToolArgs):
    """Arguments of finish."""

    success: bool = Field(description="True when the robot reached the goal.")
    message: str = Field(
        "", max_length=400, description="A short report for the user, or a question to them."
    )


def finish(ctx: NavContext, args: FinishArgs) -> FinishOutput:
    """End the episode, saying whether the goal was reached."""
    g = ctx.goal
    if args.success and g is not None and g.search_object and ctx.object_position is None:
        raise ToolRetry(
            f"the {g.search_object} has not been found yet: search {g.place.name} "
            "(dispatch_snippet with mode='search'), or finish with success=false"
        )
    if args.success and not ctx.at_goal():
        raise ToolRetry(
            f"the robot is not at the goal yet ({ctx.distance_to_goal():.1f} m away, in "
            f"{ctx.robot_area()}); keep navigating, or finish with success=false"
        )
    ctx.finished = "succeeded" if args.success else "failed"
    ctx.finish_message = args.message
    return FinishOutput(status="ok", success=args.success, message=args.message)


def reached_goal(ctx: NavContext, last: DispatchOutput) -> bool:
    """Whether the last leg (a snippet to the goal, not through a passage) arrived there.

    For a search, only a find is reaching it.
    """
    if last.search is not None:
        return last.search == "found"
    return ctx.at_goal() and last.status == "arrived" and last.passage is None


def prepare(ctx: NavContext, last: ToolOutput | None) -> Offer | None:
    """Offered when the last leg arrived, when no route is left, and when no place fits.

    ``success`` is narrowed to what the state says.
    """
    if isinstance(last, RouteOutput) and last.status != "ok":
        return Offer({"success": ("false",)})
    if isinstance(last, FindPlacesOutput) and not last.candidates:
        # Nothing on the map fits the words: the message asks the user what they mean.
        return Offer({"success": ("false",)})
    if isinstance(last, DispatchOutput) and reached_goal(ctx, last):
        return Offer({"success": ("true",)})
    if (
        isinstance(last, DispatchOutput)
        and last.search == "not_found"
        and not (last.next_candidate or last.rooms_left)
    ):
        return Offer({"success": ("false",)})  # every room searched
    return None


TOOL: Tool[NavContext] = Tool.from_function(finish, prepare=prepare)
