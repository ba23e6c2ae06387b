"""Tool ``invalidate_passage``: mark a passage blocked so that routes avoid it."""

from __future__ import annotations

from pydantic import Field

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.toolkit import Offer, Tool, ToolArgs, ToolOutput
from haltnav_agent.agent.tools.belief import belief_output, halt_evidence
from haltnav_agent.agent.tools.halt_rule import HALT_RULE
from haltnav_agent.agent.tools.ids import PassageId
from haltnav_agent.agent.tools.results import BeliefOutput, DispatchOutput

__all__ = ["TOOL", "InvalidateArgs", "invalidate_passage"]


class InvalidateArgs(ToolArgs):
    """Arguments of invalidate_passage."""

    passage_id: PassageId = Field(description="The passage to mark blocked (cost infinity).")
    reason: str = Field("blocked", max_length=200)


def invalidate_passage(ctx: NavContext, args: InvalidateArgs) -> BeliefOutput:
    """Mark a passage as blocked in the map (its cost becomes infinity) so routes avoid it."""
    p = ctx.map.passage(args.passage_id)
    source, confidence = halt_evidence(ctx, p.id)
    ctx.planner.invalidate_passage(p.id, args.reason, source=source, confidence=confidence)
    if p.id not in ctx.invalidated:
        ctx.invalidated.append(p.id)
    return belief_output(ctx, "invalidated passage", p.id, args.reason)


def prepare(ctx: NavContext, last: ToolOutput | None) -> Offer | None:
    """After a halt at P, narrowed to P: the halt rule's first answer."""
    del ctx
    if isinstance(last, DispatchOutput) and last.halted_at is not None:
        rank = HALT_RULE.rank("invalidate_passage", last)
        if rank is not None:
            return Offer({"passage_id": (last.halted_at,)}, rank=rank)
    return None


TOOL: Tool[NavContext] = Tool.from_function(invalidate_passage, prepare=prepare)
