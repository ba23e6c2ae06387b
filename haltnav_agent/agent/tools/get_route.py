"""Tool ``get_route``: the best route from the robot to a goal (it also sets the episode goal)."""

from __future__ import annotations

from pydantic import Field

from haltnav_agent.agent.context import EpisodeGoal, NavContext
from haltnav_agent.agent.toolkit import Offer, Tool, ToolArgs, ToolOutput
from haltnav_agent.agent.tools.finish import reached_goal
from haltnav_agent.agent.tools.goal import GOAL_KEYWORD, next_alternative, tool_goal
from haltnav_agent.agent.tools.ids import GoalRef
from haltnav_agent.agent.tools.results import (
    BeliefOutput,
    DispatchOutput,
    FindPlacesOutput,
    RouteOutput,
)
from haltnav_agent.errors import NoRoute

__all__ = ["TOOL", "RouteArgs", "get_route", "route_to"]


class RouteArgs(ToolArgs):
    """Arguments of get_route."""

    goal: GoalRef = Field(description="An area name or id, an object name, or 'x,y[,level]'.")


def route_to(ctx: NavContext, goal: EpisodeGoal) -> RouteOutput:
    """Plan from the robot to the grounded goal (the planner takes the place as it is)."""
    try:
        p = ctx.pose
        route = ctx.planner.route((p.x, p.y, p.level), goal.place)
    except NoRoute as exc:
        nxt = next_alternative(ctx) if goal is ctx.goal else None
        if nxt is not None:  # set_goal listed candidates to try in turn: the next one
            out = route_to(ctx, nxt)
            skipped = f"no route to {goal.place.name} ({exc.message}); next candidate"
            return out.model_copy(update={"message": f"{skipped}: {out.message or 'ok'}"})
        ctx.last_route = None
        ctx.no_route_message = exc.message
        return RouteOutput(status="no_route", goal=goal.query, message=exc.message)
    ctx.last_route = route
    ctx.no_route_message = ""
    names = [ctx.map.areas[a].label for a in route.areas]
    return RouteOutput(
        status="ok",
        goal=goal.query,
        areas=list(route.areas),
        area_names=names,
        passages=list(route.passages),
        cost_m=round(route.cost_m, 2),
        next_passage=route.passages[0] if route.passages else None,
        next_area=names[1] if len(names) > 1 else None,
        goal_object=goal.object_name,
    )


def get_route(ctx: NavContext, args: RouteArgs) -> RouteOutput:
    """Get the current best route from the robot to a goal; it also sets the episode goal.

    The route lists the areas and the passage ids between them, with its cost in metres.
    """
    return route_to(ctx, tool_goal(ctx, args.goal))


def prepare(ctx: NavContext, last: ToolOutput | None) -> Offer | None:
    """The guided default once a goal is set: a route to it.

    Offered after set_goal and after a snippet that neither reached the goal nor halted (and so
    after a call that failed for another reason than being rejected).
    """
    if ctx.goal is None or isinstance(last, BeliefOutput | RouteOutput | FindPlacesOutput):
        return None  # no goal yet: find_places and set_goal come first
    if isinstance(last, DispatchOutput) and (reached_goal(ctx, last) or last.halted_at):
        return None  # finish, or the halt rule's answers
    return Offer({"goal": (GOAL_KEYWORD,)})  # the goal set_goal committed


TOOL: Tool[NavContext] = Tool.from_function(get_route, prepare=prepare)
