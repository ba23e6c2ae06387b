"""The episode goal: grounded once, then carried as a place (never re-grounded from its text)."""

from __future__ import annotations

from haltnav_agent.agent.context import EpisodeGoal, NavContext
from haltnav_agent.agent.placement import goal_point
from haltnav_agent.errors import ToolRetry
from haltnav_agent.grounding import Grounding, Place, ground

__all__ = ["goal_from", "place_point", "set_goal", "tool_goal"]

GOAL_KEYWORD = "goal"
"""What a tool argument says to mean the episode goal."""


def place_point(ctx: NavContext, place: Place) -> tuple[float, float, str | None]:
    """The point a place is reached at: its own point, or its area's (or object's) free point."""
    if place.point is not None:
        return (place.point[0], place.point[1], place.level)
    return goal_point(ctx.planner, place.area_id, place.object_name)


def _resolved(grounding: Grounding) -> Place:
    if grounding.place is None:
        raise ToolRetry(f"goal {grounding.query!r}: {grounding.message}")
    return grounding.place


def goal_from(ctx: NavContext, grounding: Grounding) -> EpisodeGoal:
    """Make a grounding the episode goal.

    Raises:
        ToolRetry: It is unknown or ambiguous (the message says how to fix it).
    """
    place = _resolved(grounding)
    goal = EpisodeGoal(query=grounding.query, place=place, point=place_point(ctx, place))
    ctx.goal = goal
    return goal


def set_goal(ctx: NavContext, query: str) -> EpisodeGoal:
    """Ground ``query`` and make it the episode goal.

    Raises:
        ToolRetry: The goal is unknown or ambiguous (the message says how to fix it).
    """
    return goal_from(ctx, ground(ctx.map, query))


def tool_goal(ctx: NavContext, text: str) -> EpisodeGoal:
    """The goal ``get_route`` names; a different place than the episode goal replaces it.

    ``goal`` and the episode goal's own words are the episode goal as grounded; other words are
    grounded and compared by place, so "the kitchen" after "kitchen" keeps the goal as it is.

    Raises:
        ToolRetry: ``goal`` was given before there is an episode goal, or the words do not
            ground to one place.
    """
    current = ctx.goal
    if text.strip().lower() == GOAL_KEYWORD:
        if current is None:
            raise ToolRetry("no episode goal yet: name the goal (an area, an object or x,y)")
        return current
    if current is not None and text == current.query:
        return current
    grounding = ground(ctx.map, text)
    if current is not None and grounding.place and grounding.place.same_target(current.place):
        return current
    return goal_from(ctx, grounding)
