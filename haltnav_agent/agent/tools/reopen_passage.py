"""Tool ``reopen_passage``: record that a passage believed closed is open again."""

from __future__ import annotations

from pydantic import Field

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.toolkit import Tool, ToolArgs
from haltnav_agent.agent.tools.belief import belief_output, never_offered
from haltnav_agent.agent.tools.ids import PassageId
from haltnav_agent.agent.tools.results import BeliefOutput
from haltnav_agent.errors import ToolRetry

__all__ = ["TOOL", "ReopenArgs", "reopen_passage"]


class ReopenArgs(ToolArgs):
    """Arguments of reopen_passage."""

    passage_id: PassageId = Field(description="The closed passage that is open again.")
    reason: str = Field(min_length=1, max_length=200, description="Why it is open again.")


def reopen_passage(ctx: NavContext, args: ReopenArgs) -> BeliefOutput:
    """Mark a passage believed closed as open again (e.g. someone reports the door reopened)."""
    p = ctx.map.passage(args.passage_id)
    if p.id not in ctx.planner.belief.closed:
        closed = ", ".join(sorted(ctx.planner.belief.closed)) or "none"
        raise ToolRetry(f"passage {p.id} is not closed in the belief; closed passages: {closed}")
    ctx.planner.restore_passage(p.id, args.reason)
    return belief_output(ctx, "reopened passage", p.id, args.reason)


TOOL: Tool[NavContext] = Tool.from_function(reopen_passage, prepare=never_offered)
