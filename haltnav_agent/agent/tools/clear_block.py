"""Tool ``clear_block``: lift a blocked area or a blocked passage pair."""

from __future__ import annotations

from pydantic import Field

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.toolkit import Tool, ToolArgs
from haltnav_agent.agent.tools.belief import area_of, belief_output, never_offered
from haltnav_agent.agent.tools.ids import AreaRef, PassageId
from haltnav_agent.agent.tools.results import BeliefOutput
from haltnav_agent.errors import ToolRetry

__all__ = ["TOOL", "ClearBlockArgs", "clear_block"]


class ClearBlockArgs(ToolArgs):
    """Arguments of clear_block."""

    area_id: AreaRef = Field(description="The blocked area, or the area of a blocked pair.")
    from_passage: PassageId | None = Field(
        None, description="With to_passage: clear the pair's block, not the area's."
    )
    to_passage: PassageId | None = Field(None, description="The pair's other passage.")
    reason: str = Field(min_length=1, max_length=200, description="Why it is passable again.")


def clear_block(ctx: NavContext, args: ClearBlockArgs) -> BeliefOutput:
    """Lift a block: a whole area, or (with both passages) the way between two of its doors."""
    aid = area_of(ctx, args.area_id)
    b = ctx.planner.belief
    if (args.from_passage is None) != (args.to_passage is None):
        raise ToolRetry("give both from_passage and to_passage for a pair, or neither for the area")
    if args.from_passage is not None and args.to_passage is not None:
        p1, p2 = ctx.map.passage(args.from_passage).id, ctx.map.passage(args.to_passage).id
        if not any(k[0] == aid and {k[1], k[2]} == {p1, p2} for k in b.blocked_pairs):
            pairs = ", ".join(f"{a}:{p}~{q}" for a, p, q in sorted(b.blocked_pairs)) or "none"
            raise ToolRetry(f"the pair {p1}~{p2} in {aid} is not blocked; blocked pairs: {pairs}")
        ctx.planner.restore_pair(aid, p1, p2, args.reason)
        target = f"{aid}:{p1}~{p2}"
        return belief_output(ctx, "cleared passage pair", target, args.reason)
    if aid not in b.blocked_areas:
        areas = ", ".join(sorted(b.blocked_areas)) or "none"
        raise ToolRetry(f"area {aid} is not blocked; blocked areas: {areas}")
    ctx.planner.restore_area(aid, args.reason)
    return belief_output(ctx, "cleared area", aid, args.reason)


TOOL: Tool[NavContext] = Tool.from_function(clear_block, prepare=never_offered)
