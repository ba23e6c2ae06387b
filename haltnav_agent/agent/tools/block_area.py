"""Tool ``block_area``: mark a whole area impassable so that routes go around it."""

from __future__ import annotations

from pydantic import Field

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.toolkit import Offer, Tool, ToolArgs, ToolOutput
from haltnav_agent.agent.tools.belief import area_of, belief_output
from haltnav_agent.agent.tools.ids import AreaRef
from haltnav_agent.agent.tools.results import BeliefOutput

__all__ = ["TOOL", "BlockAreaArgs", "block_area"]


class BlockAreaArgs(ToolArgs):
    """Arguments of block_area."""

    area_id: AreaRef = Field(description="The area (name or id) to mark impassable.")
    reason: str = Field("blocked", max_length=200)


def block_area(ctx: NavContext, args: BlockAreaArgs) -> BeliefOutput:
    """Mark a whole area as impassable so routes go around it."""
    aid = area_of(ctx, args.area_id)
    ctx.planner.block_area(aid, args.reason)
    return belief_output(ctx, "blocked area", aid, args.reason)


def prepare(ctx: NavContext, last: ToolOutput | None) -> Offer | None:
    """Guided turns leave it out: they answer halts with the halt rule's passage answers."""
    del ctx, last
    return None


TOOL: Tool[NavContext] = Tool.from_function(block_area, prepare=prepare)
