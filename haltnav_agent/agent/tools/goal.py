"""The episode goal: grounded by the dispatcher, then carried as a place (never re-grounded).

The dispatcher grounds the user's words itself (``find_places``, then ``set_goal``); these are
the helpers behind those tools and behind ``get_route``, which can still name a goal directly.
"""

from __future__ import annotations

from collections.abc import Sequence

from haltnav_agent.agent.context import EpisodeGoal, NavContext
from haltnav_agent.agent.events import GoalSet
from haltnav_agent.agent.placement import goal_point
from haltnav_agent.errors import ToolRetry
from haltnav_agent.grounding import Grounding, Place, ground

__all__ = [
    "GOAL_KEYWORD",
    "NO_GOAL_YET",
    "commit_goal",
    "commit_places",
    "goal_from",
    "next_alternative",
    "place_point",
    "tool_goal",
]

GOAL_KEYWORD = "goal"
"""What a tool argument says to mean the episode goal."""

NO_GOAL_YET = (
    "no episode goal yet: call find_places with the user's words, then set_goal with the "
    "place you choose"
)


def place_point(ctx: NavContext, place: Place) -> tuple[float, float, str | None]:
    """The point a place is reached at: its own point, or its area's (or object's) free point."""
    if place.point is not None:
        return (place.point[0], place.point[1], place.level)
    return goal_point(ctx.planner, place.area_id, place.object_name)


def _resolved(grounding: Grounding) -> Place:
    if grounding.place is None:
        raise ToolRetry(f"goal {grounding.query!r}: {grounding.message}")
    return grounding.place


def commit_places(
    ctx: NavContext,
    query: str,
    places: Sequence[Place],
    *,
    cost_m: float | None = None,
    search_object: str | None = None,
) -> EpisodeGoal:
    """Make the first of ``places`` the episode goal, the others the ones to try after it.

    With ``search_object`` the places are rooms to search for that object, in turn. Emits
    :class:`GoalSet`, so a host prints the grounding the dispatcher chose.
    """
    first, *rest = places
    goal = EpisodeGoal(
        query=query,
        place=first,
        point=place_point(ctx, first),
        alternatives=tuple(rest),
        search_object=search_object,
    )
    ctx.goal = goal
    ctx.events.emit(
        GoalSet(
            instruction=ctx.instruction or query,
            query=query,
            area=first.area_id,
            name=first.name,
            level=first.level,
            object=first.object_name or search_object,
            cost_m=cost_m,
            alternatives=tuple(p.name for p in rest),
            search=search_object is not None,
        )
    )
    return goal


def goal_from(ctx: NavContext, grounding: Grounding) -> EpisodeGoal:
    """Make a grounding the episode goal.

    Raises:
        ToolRetry: It is unknown or ambiguous (the message says how to fix it).
    """
    cost = grounding.candidates[0].cost_m if grounding.candidates else None
    return commit_places(ctx, grounding.query, (_resolved(grounding),), cost_m=cost)


def commit_goal(ctx: NavContext, query: str) -> EpisodeGoal:
    """Ground ``query`` and make it the episode goal (for hosts and tests that set it directly).

    Raises:
        ToolRetry: The goal is unknown or ambiguous (the message says how to fix it).
    """
    return goal_from(ctx, ground(ctx.map, query))


def next_alternative(ctx: NavContext) -> EpisodeGoal | None:
    """Move the goal on to the next candidate ``set_goal`` listed; ``None`` when none is left."""
    current = ctx.goal
    if current is None or not current.alternatives:
        return None
    nxt = current.alternatives
    return commit_places(
        ctx, nxt[0].name or current.query, nxt, search_object=current.search_object
    )


def tool_goal(ctx: NavContext, text: str) -> EpisodeGoal:
    """The goal ``get_route`` names; a different place than the episode goal replaces it.

    ``goal`` and the episode goal's own words are the episode goal as set; other words are
    grounded and compared by place, so "the kitchen" after "kitchen" keeps the goal as it is.

    Raises:
        ToolRetry: ``goal`` was given before there is an episode goal, or the words do not
            ground to one place.
    """
    current = ctx.goal
    if text.strip().lower() == GOAL_KEYWORD:
        if current is None:
            raise ToolRetry(NO_GOAL_YET)
        return current
    if current is not None and text == current.query:
        return current
    grounding = ground(ctx.map, text)
    if current is not None and grounding.place and grounding.place.same_target(current.place):
        return current
    return goal_from(ctx, grounding)
