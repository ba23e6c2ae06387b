"""Cutting a route into door-to-door snippets for the local policy.

One snippet per passage crossed: its target is the passage midpoint pushed ``through_margin_m``
into the next area along the passage normal, so the robot ends on the far side of the door. A
final snippet goes to the goal point (an explicit point, or the representative point of the goal
area or object). The wording comes from ``phrase``, a function of a :class:`SnippetContext`;
the default one renders the ``route_*`` templates of ``prompts/snippet.txt``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from haltnav_agent.osmag.model import Area, OsmAGMap, Passage, Point
from haltnav_agent.osmag.phrasing import area_phrase, phrase_leg
from haltnav_agent.planning.budget import StepBudget, polyline_length
from haltnav_agent.planning.costs import passage_level_in
from haltnav_agent.planning.place import Place
from haltnav_agent.planning.route import Route
from haltnav_agent.types import (
    PASSAGE_ARRIVE_RADIUS_M,
    THROUGH_MARGIN_M,
    Snippet,
    Target,
)

__all__ = [
    "Phrase",
    "SnippetContext",
    "area_phrase",
    "default_phrase",
    "snippets_from_route",
    "crossing_target",
    "through_point",
]


@dataclass(frozen=True)
class SnippetContext:
    """What a phrase function may use to word one snippet.

    Attributes:
        kind: ``"passage"`` (go through a door) or ``"goal"`` (the final approach).
        index: Position of the snippet in the route.
        from_area: The area the snippet starts in.
        to_area: The area it ends in.
        passage: The door crossed (``"passage"`` snippets).
        goal: The route's goal (``"goal"`` snippets).
        level_change: ``(from_level, to_level)`` when the leg before the door changes floor.
    """

    kind: Literal["passage", "goal"]
    index: int
    from_area: Area
    to_area: Area
    passage: Passage | None = None
    goal: Place | None = None
    level_change: tuple[str | None, str | None] | None = None


Phrase = Callable[[SnippetContext], str]


def default_phrase(ctx: SnippetContext) -> str:
    """English instructions such as "Leave the kitchen through the door to the hallway."."""
    goal = ctx.goal
    return phrase_leg(
        ctx.kind,
        ctx.from_area,
        ctx.to_area,
        passage=ctx.passage,
        level_change=ctx.level_change,
        goal_object=goal.object_name if goal is not None and goal.kind == "object" else None,
        goal_point=goal.point if goal is not None and goal.kind == "point" else None,
    )


def through_point(
    passage: Passage, into: Area, margin_m: float, toward: Point | None = None
) -> Point:
    """The passage midpoint pushed ``margin_m`` along its normal into ``into``.

    The side is the one inside ``into``; where both or neither side is (a door on a bent wall),
    the side facing ``toward`` (the next route point) wins.
    """
    (x0, y0), (x1, y1) = passage.segment
    mx, my = passage.midpoint
    length = math.hypot(x1 - x0, y1 - y0) or 1.0
    nx, ny = -(y1 - y0) / length, (x1 - x0) / length
    a = (mx + nx * margin_m, my + ny * margin_m)
    b = (mx - nx * margin_m, my - ny * margin_m)
    in_a, in_b = into.contains(*a), into.contains(*b)
    if in_a != in_b:
        return a if in_a else b
    ref = toward if toward is not None else into.centroid
    return a if math.dist(a, ref) <= math.dist(b, ref) else b


def crossing_target(
    m: OsmAGMap, passage: Passage, into: Area, margin_m: float, toward: Point | None = None
) -> Target:
    """Where a snippet through ``passage`` into ``into`` ends: past the door, on the right floor.

    Crossing a vertical link (stairs pad to stairs pad) puts the robot on ``into``'s floor.
    """
    x, y = through_point(passage, into, margin_m, toward)
    level = into.level if passage.vertical else passage_level_in(m, passage, into)
    return Target(x, y, level)


def _next_point(route: Route, leg_index: int, after: Point, min_dist: float) -> Point | None:
    """The first point of leg ``leg_index`` at least ``min_dist`` from ``after``."""
    if leg_index >= len(route.legs):
        return None
    pts = route.legs[leg_index].polyline
    for x, y, _ in pts:
        if math.dist((x, y), after) >= min_dist:
            return (x, y)
    return (pts[-1][0], pts[-1][1]) if pts else None


def snippets_from_route(
    m: OsmAGMap,
    route: Route,
    *,
    phrase: Phrase = default_phrase,
    through_margin_m: float = THROUGH_MARGIN_M,
    arrive_radius: float = PASSAGE_ARRIVE_RADIUS_M,
    max_steps: int | None = None,
    budget: StepBudget | None = None,
    forward_m: float = 0.25,
) -> list[Snippet]:
    """One snippet per passage of ``route``, plus one to the goal point.

    Args:
        m: The map the route was planned on.
        route: The route.
        phrase: Words each snippet from its :class:`SnippetContext`.
        through_margin_m: How far past each door the snippet's target lies.
        arrive_radius: Arrival radius written into each snippet, the last one included (the
            dispatcher's own goal leg uses :data:`~haltnav_agent.types.GOAL_ARRIVE_RADIUS_M`).
        max_steps: One step budget for every snippet (overrides ``budget``).
        budget: Scales each snippet's budget with its leg's planned length (default
            :class:`StepBudget`: at least :data:`~haltnav_agent.types.SNIPPET_MAX_STEPS`).
        forward_m: The robot's FORWARD step, which the budget counts legs in.
    """
    rule = StepBudget(fixed=max_steps) if max_steps is not None else budget or StepBudget()
    out: list[Snippet] = []
    legs = route.legs
    for k, leg in enumerate(legs[:-1]):
        pid = leg.exit_passage
        assert pid is not None  # every leg but the last ends at a door
        p = m.passage(pid)
        src, dst = m.area(leg.area), m.area(legs[k + 1].area)
        toward = _next_point(route, k + 1, p.midpoint, through_margin_m)
        first, last = leg.polyline[0][2], leg.polyline[-1][2]
        change = (first, last) if leg.entry_passage is not None and first != last else None
        ctx = SnippetContext("passage", k, src, dst, passage=p, level_change=change)
        out.append(
            Snippet(
                instruction=phrase(ctx),
                target=crossing_target(m, p, dst, through_margin_m, toward),
                target_passage=p.id,
                passage_segment=p.segment,
                from_area=src.id,
                to_area=dst.id,
                arrive_radius=arrive_radius,
                max_steps=rule.steps(polyline_length(leg.polyline) + through_margin_m, forward_m),
                index=k,
            )
        )
    last_leg = legs[-1]
    gx, gy, glevel = route.polyline[-1]
    area = m.area(last_leg.area)
    ctx = SnippetContext("goal", len(out), area, area, goal=route.goal)
    out.append(
        Snippet(
            instruction=phrase(ctx),
            target=Target(gx, gy, glevel),
            from_area=area.id,
            to_area=area.id,
            arrive_radius=arrive_radius,
            max_steps=rule.steps(polyline_length(last_leg.polyline), forward_m),
            index=len(out),
        )
    )
    return out
