"""Where snippets end: points chosen on the map's geometry.

``free_point`` and ``start_pose`` live in :mod:`haltnav_agent.osmag.placement` and are
re-exported here.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from haltnav_agent.osmag.model import Area, MapObject, OsmAGMap, Passage
from haltnav_agent.osmag.objects import class_of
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
    "object_stand_point",
    "snippet_through",
    "snippet_to_point",
    "start_pose",
]


def goal_point(
    planner: Planner, area_id: str, object_name: str | None = None
) -> tuple[float, float, str | None]:
    """The point a goal area is reached at, or the free floor in front of an object in it.

    An object without a node in the area (a tag-only name) is reached at the area's point.
    """
    m = planner.map
    level = m.areas[area_id].level
    key = (object_name or "").casefold()
    node = next((o for o in m.objects if o.area == area_id and o.name.casefold() == key), None)
    if node is not None:
        x, y = object_stand_point(m, node)
        return (x, y, level)
    x, y = planner.representative_point(area_id)
    return (x, y, level)


_STAND_GAP_M = 0.3
"""How far in front of an object's face the robot stands to reach it."""


def object_stand_point(m: OsmAGMap, o: MapObject) -> tuple[float, float]:
    """Free floor in front of a mapped object: off its face, on the side away from the wall."""
    depth = class_of(o.object_class).size[1]
    off = depth / 2.0 + _STAND_GAP_M
    area = m.areas.get(o.area)
    best = (o.x, o.y)
    best_clear = -1.0
    for sign in (1.0, -1.0):
        nx, ny = -math.sin(o.yaw) * sign, math.cos(o.yaw) * sign
        x, y = o.x + nx * off, o.y + ny * off
        if area is not None and not area.contains(x, y):
            continue
        clear = _clearance(area, x, y) if area is not None else 0.0
        if clear > best_clear:
            best, best_clear = (x, y), clear
    return best


def _clearance(area: Area, x: float, y: float) -> float:
    pts = area.polygon
    best = math.inf
    for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1], strict=True):
        dx, dy = x1 - x0, y1 - y0
        t = max(0.0, min(1.0, ((x - x0) * dx + (y - y0) * dy) / (dx * dx + dy * dy or 1.0)))
        best = min(best, math.hypot(x - x0 - t * dx, y - y0 - t * dy))
    return best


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
    point: tuple[float, float, str | None],
    area: str | None,
    instruction: str,
    index: int = 0,
    max_steps: int = SNIPPET_MAX_STEPS,
    *,
    to_area: str,
    arrive_radius: float = GOAL_ARRIVE_RADIUS_M,
) -> Snippet:
    """A snippet that ends at ``point``, grounded in ``to_area`` (the last leg to a goal)."""
    x, y, level = point
    return Snippet(
        instruction=instruction,
        target=Target(x, y, level),
        from_area=area,
        to_area=to_area,
        arrive_radius=arrive_radius,
        max_steps=max_steps,
        index=index,
    )
