"""Tool ``query_osmag_subgraph``: the areas and passages around a place."""

from __future__ import annotations

from pydantic import Field

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.toolkit import Offer, Tool, ToolArgs, ToolOutput
from haltnav_agent.agent.tools.ids import CenterRef
from haltnav_agent.agent.tools.results import SubgraphOutput
from haltnav_agent.errors import ToolRetry
from haltnav_agent.grounding import ground
from haltnav_agent.osmag.text import render_subgraph

__all__ = ["TOOL", "SubgraphArgs", "query_osmag_subgraph"]


class SubgraphArgs(ToolArgs):
    """Arguments of query_osmag_subgraph."""

    center: CenterRef = Field("robot", description='An area name or id, or "robot".')
    hops: int = Field(2, ge=0, le=4, description="Passage hops around the center (0-4).")


def query_osmag_subgraph(ctx: NavContext, args: SubgraphArgs) -> SubgraphOutput:
    """Show the areas, passages (ids, state, cost from the robot) and objects around a place.

    Use it first to see where the robot is and which doors lead on.
    """
    robot_area = ctx.robot_area()
    if args.center.strip().lower() == "robot":
        if robot_area is None:
            raise ToolRetry("the robot's area is unknown; give an area name as center")
        center = robot_area
    else:
        center = ground(ctx.map, args.center).require().area_id
    p = ctx.pose
    costs_from = getattr(ctx.planner, "passage_costs_from", None)
    costs = costs_from((p.x, p.y, p.level)) if costs_from is not None else None
    view = render_subgraph(
        ctx.map,
        center,
        args.hops,
        robot_area=robot_area,
        passage_costs=costs,
        goal_area=ctx.goal.area_id if ctx.goal else None,
        belief=ctx.planner.belief.entries(),
        now=ctx.clock(),
    )
    return SubgraphOutput(
        status="ok",
        center=center,
        text=view.text,
        areas=list(view.area_ids),
        passages=list(view.passage_ids),
    )


def prepare(ctx: NavContext, last: ToolOutput | None) -> Offer | None:
    """Never offered in a guided turn.

    The task message already shows the neighbourhood, and a small model asked to choose would
    look around again and again.
    """
    del ctx, last
    return None


TOOL: Tool[NavContext] = Tool.from_function(query_osmag_subgraph, prepare=prepare)
