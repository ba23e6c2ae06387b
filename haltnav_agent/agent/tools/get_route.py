"""Tool ``get_route``: the best route from the robot to a goal (it also sets the episode goal).

Routes may pass places in order (``via``) and avoid areas or kinds of area (``avoid``). The
constraints stay in force for later routes of the episode (``replan`` included) until a call
gives others; a place passed stops counting once the robot has entered it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Literal

from pydantic import Field

from haltnav_agent.agent.context import EpisodeGoal, NavContext, RouteRequest
from haltnav_agent.agent.events import RoutePlanned
from haltnav_agent.agent.toolkit import Offer, Tool, ToolArgs, ToolOutput
from haltnav_agent.agent.tools.finish import reached_goal
from haltnav_agent.agent.tools.goal import GOAL_KEYWORD, next_alternative, tool_goal
from haltnav_agent.agent.tools.ids import AvoidRef, GoalRef, PlaceRef
from haltnav_agent.agent.tools.results import (
    BeliefOutput,
    DispatchOutput,
    FindPlacesOutput,
    RouteOutput,
    UnmetConstraint,
)
from haltnav_agent.errors import HaltnavError, ToolRetry
from haltnav_agent.grounding import Place, ground
from haltnav_agent.planning.constraints import AREA_KINDS, RouteConstraints, area_kind

__all__ = ["TOOL", "RouteArgs", "get_route", "request_for", "route_to"]


MAX_VIA = 6
MAX_AVOID = 8


class RouteArgs(ToolArgs):
    """Arguments of get_route."""

    goal: GoalRef = Field(description="An area name or id, an object name, or 'x,y[,level]'.")
    via: list[PlaceRef] | None = Field(
        None,
        max_length=MAX_VIA,
        description="Areas or objects to pass, in order; omit to keep the episode's, [] for none.",
    )
    avoid: list[AvoidRef] | None = Field(
        None,
        max_length=MAX_AVOID,
        description=(
            "Areas (names or ids) or kinds (stairs, elevator, corridor) the route must not "
            "enter; omit to keep the episode's, [] for none."
        ),
    )


def request_for(
    ctx: NavContext, via: Sequence[str] | None, avoid: Sequence[str] | None
) -> RouteRequest:
    """The route request after a call that gives ``via`` and ``avoid`` (``None`` keeps them).

    The same places to pass keep their progress; other ones start counting now.

    Raises:
        ToolRetry: A place to pass or an area to avoid is not in the map.
    """
    cur = ctx.route_request
    places = cur.via if via is None else tuple(_via_place(ctx, v) for v in via if v.strip())
    if avoid is not None:
        for word in avoid:
            _check_avoid(ctx, word)
    words = (
        cur.avoid if avoid is None else tuple(dict.fromkeys(a.strip() for a in avoid if a.strip()))
    )
    same = len(places) == len(cur.via) and all(
        a.same_target(b) for a, b in zip(places, cur.via, strict=True)
    )
    return RouteRequest(places, words, cur.since if same else len(ctx.history))


def _via_place(ctx: NavContext, text: str) -> Place:
    grounding = ground(ctx.map, text)
    if grounding.place is None:
        raise ToolRetry(f"via {text!r}: {grounding.message}")
    return grounding.place


def _check_avoid(ctx: NavContext, word: str) -> None:
    if area_kind(word) is not None:
        return
    try:
        ctx.planner.avoided_areas(word)
    except HaltnavError as exc:
        raise ToolRetry(
            f"avoid {word!r}: {exc}; give an area name or id, or one of {', '.join(AREA_KINDS)}"
        ) from None


def route_to(ctx: NavContext, goal: EpisodeGoal) -> RouteOutput:
    """Plan from the robot to the grounded goal under the episode's route request.

    The planner takes the place as it is; places to pass that the robot has entered since
    they were asked for are left out. When no route reaches a goal that set_goal listed with
    candidates to try in turn, the next candidate is planned.
    """
    req = ctx.route_request
    via = req.via_left(ctx.areas_entered(req.since))
    p = ctx.pose
    plan = ctx.planner.plan(
        (p.x, p.y, p.level), goal.place, RouteConstraints(via=via, avoid=req.avoid)
    )
    route = plan.route
    via_names, avoid = [v.name or v.text for v in via], list(req.avoid)
    if route is None and plan.status == "no_route":
        nxt = next_alternative(ctx) if goal is ctx.goal else None
        if nxt is not None:
            out = route_to(ctx, nxt)
            skipped = f"no route to {goal.place.name} ({plan.message}); next candidate"
            return out.model_copy(update={"message": f"{skipped}: {out.message or 'ok'}"})
    if route is None:
        ctx.last_route = None
        ctx.no_route_message = plan.message
        unmet = [UnmetConstraint(**dataclasses.asdict(u)) for u in plan.unmet]
        status: Literal["no_route", "unmet"] = "unmet" if plan.status == "unmet" else "no_route"
        ctx.events.emit(RoutePlanned(status, (), ()))
        return RouteOutput(
            status=status,
            goal=goal.query,
            message=plan.message,
            unmet=unmet,
            via=via_names,
            avoid=avoid,
        )
    ctx.last_route = route
    ctx.no_route_message = ""
    ctx.events.emit(RoutePlanned("ok", tuple(route.passages), tuple(route.polyline)))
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
        search_object=goal.search_object,
        via=via_names,
        avoid=avoid,
    )


def get_route(ctx: NavContext, args: RouteArgs) -> RouteOutput:
    """Get the current best route from the robot to a goal; it also sets the episode goal.

    The route lists the areas and the passage ids between them, with its cost in metres. It
    passes ``via`` in order and never enters what ``avoid`` names; when no route can, the
    result says which constraint and why.
    """
    request = request_for(ctx, args.via, args.avoid)
    goal = tool_goal(ctx, args.goal)
    ctx.route_request = request
    return route_to(ctx, goal)


def prepare(ctx: NavContext, last: ToolOutput | None) -> Offer | None:
    """The guided default once a goal is set: a route to it.

    Offered after set_goal and after a snippet that neither reached the goal nor halted (and so
    after a call that failed for another reason than being rejected).
    """
    if ctx.goal is None or isinstance(last, BeliefOutput | RouteOutput | FindPlacesOutput):
        return None  # no goal yet: find_places and set_goal come first
    if isinstance(last, DispatchOutput) and (reached_goal(ctx, last) or last.halted_at):
        return None  # finish, or the halt rule's answers
    # The goal set_goal committed; omitted via/avoid keep the episode's constraints.
    return Offer({"goal": (GOAL_KEYWORD,)}, drop=("via", "avoid"))


TOOL: Tool[NavContext] = Tool.from_function(get_route, prepare=prepare)
