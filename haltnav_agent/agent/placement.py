"""Where snippets end: points chosen on the map's geometry.

``free_point`` and ``start_pose`` live in :mod:`haltnav_agent.osmag.placement` and are
re-exported here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from haltnav_agent.osmag.model import OsmAGMap, Passage
from haltnav_agent.osmag.placement import free_point, start_pose
from haltnav_agent.types import (
    GOAL_ARRIVE_RADIUS_M,
    PASSAGE_ARRIVE_RADIUS_M,
    SNIPPET_MAX_STEPS,
    THROUGH_MARGIN_M,
    Snippet,
    Target,
)

if TYPE_CHECKING:
    from haltnav_agent.planning.planner import Planner

__all__ = [
    "free_point",
    "goal_point",
    "snippet_through",
    "snippet_to_point",
    "start_pose",
]


def goal_point(
    planner: Planner, area_id: str, object_name: str | None = None
) -> tuple[float, float, str | None]:
    """The point a goal area (or an object in it) is reached at."""
    del object_name  # objects carry no position in the map tags; the area's point stands in
    x, y = planner.representative_point(area_id)
    return (x, y, planner.map.areas[area_id].level)


def snippet_through(
    m: OsmAGMap,
    passage: Passage,
    from_area: str,
    instruction: str,
    index: int = 0,
    max_steps: int = SNIPPET_MAX_STEPS,
    *,
    margin: float = THROUGH_MARGIN_M,
    arrive_radius: float = PASSAGE_ARRIVE_RADIUS_M,
) -> Snippet:
    """A snippet that crosses ``passage`` out of ``from_area`` (as the planner's snippets do)."""
    from haltnav_agent.planning.snippets import crossing_target

    into = m.areas[passage.other(from_area)]
    return Snippet(
        instruction=instruction,
        target=crossing_target(m, passage, into, margin),
        target_passage=passage.id,
        passage_segment=passage.segment,
        from_area=from_area,
        to_area=passage.other(from_area),
        arrive_radius=arrive_radius,
        max_steps=max_steps,
        index=index,
    )


def snippet_to_point(
    m: OsmAGMap,
    point: tuple[float, float, str | None],
    area: str | None,
    instruction: str,
    index: int = 0,
    max_steps: int = SNIPPET_MAX_STEPS,
    *,
    arrive_radius: float = GOAL_ARRIVE_RADIUS_M,
) -> Snippet:
    """A snippet that ends at a point in the robot's area (the last leg to a goal)."""
    x, y, level = point
    goal_area = m.area_at(x, y, level)
    return Snippet(
        instruction=instruction,
        target=Target(x, y, level),
        from_area=area,
        to_area=goal_area.id if goal_area else area,
        arrive_radius=arrive_radius,
        max_steps=max_steps,
        index=index,
    )
