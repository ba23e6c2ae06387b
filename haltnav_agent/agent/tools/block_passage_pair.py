"""Tool ``block_passage_pair``: mark the way between two doors of one area as blocked."""

from __future__ import annotations

from pydantic import Field

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.toolkit import Offer, Tool, ToolArgs, ToolOutput
from haltnav_agent.agent.tools.belief import area_of, belief_output
from haltnav_agent.agent.tools.ids import AreaRef, PassageId
from haltnav_agent.agent.tools.results import BeliefOutput
from haltnav_agent.errors import ToolRetry

__all__ = ["TOOL", "BlockPairArgs", "block_passage_pair"]


class BlockPairArgs(ToolArgs):
    """Arguments of block_passage_pair."""

    area_id: AreaRef = Field(description="The area (name or id) the two passages belong to.")
    from_passage: PassageId = Field(description="Passage where the blocked stretch starts.")
    to_passage: PassageId = Field(description="Passage where the blocked stretch ends.")
    reason: str = Field("blocked", max_length=200)


def block_passage_pair(ctx: NavContext, args: BlockPairArgs) -> BeliefOutput:
    """Mark the way between two passages inside one area as blocked (e.g. a corridor stretch)."""
    aid = area_of(ctx, args.area_id)
    for pid in (args.from_passage, args.to_passage):
        if aid not in ctx.map.passage(pid).areas:
            raise ToolRetry(f"passage {pid} is not a passage of area {ctx.map.areas[aid].label}")
    ctx.planner.block_pair(aid, args.from_passage, args.to_passage, args.reason)
    target = f"{aid}:{args.from_passage}~{args.to_passage}"
    if target not in ctx.invalidated:
        ctx.invalidated.append(target)
    return belief_output(ctx, "blocked passage pair", target, args.reason)


def prepare(ctx: NavContext, last: ToolOutput | None) -> Offer | None:
    """Never offered in a guided turn: the halt rule's passage answers cover a halt.

    Its second passage needs the route history, which a small model does not track.
    """
    del ctx, last
    return None


TOOL: Tool[NavContext] = Tool.from_function(block_passage_pair, prepare=prepare)
