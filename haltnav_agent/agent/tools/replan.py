"""Tool ``replan``: a fresh route to the episode goal over the updated map."""

from __future__ import annotations

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.events import Replanned
from haltnav_agent.agent.toolkit import Offer, Tool, ToolArgs, ToolOutput
from haltnav_agent.agent.tools.get_route import route_to
from haltnav_agent.agent.tools.results import BeliefOutput, RouteOutput
from haltnav_agent.errors import ToolRetry

__all__ = ["TOOL", "NoArgs", "replan"]


class NoArgs(ToolArgs):
    """No arguments."""


def replan(ctx: NavContext, args: NoArgs) -> RouteOutput:
    """Compute a fresh route to the episode goal over the updated map, or say there is none."""
    del args
    if ctx.goal is None:
        raise ToolRetry("no goal yet: call get_route with the goal first")
    ctx.replans += 1
    out = route_to(ctx, ctx.goal)
    ctx.events.emit(Replanned(out.status, tuple(out.areas), tuple(out.passages), out.cost_m))
    return out


def prepare(ctx: NavContext, last: ToolOutput | None) -> Offer | None:
    """After a belief update (the halt rule's "then replan"), and only then."""
    del ctx
    return Offer() if isinstance(last, BeliefOutput) else None


TOOL: Tool[NavContext] = Tool.from_function(replan, prepare=prepare)
