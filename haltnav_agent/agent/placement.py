"""Where snippets end and where robots start: points chosen on the map's geometry."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from shapely.geometry import Point as ShapelyPoint
from shapely.geometry import Polygon

from haltnav_agent.osmag.model import Area, OsmAGMap, Passage
from haltnav_agent.types import Pose, Snippet, Target

if TYPE_CHECKING:
    from haltnav_agent.planning.planner import Planner

__all__ = [
    "free_point",
    "goal_point",
    "snippet_through",
    "snippet_to_point",
    "start_pose",
]


def free_point(area: Area, clearance: float = 0.45) -> tuple[float, float]:
    """A point inside ``area`` at least ``clearance`` from its walls where possible.

    The point nearest the centroid among those with the clearance; the polygon's representative
    point when the area is too narrow for it.
    """
    poly = Polygon(area.polygon)
    if not poly.is_valid:
        poly = poly.buffer(0)
    for c in (clearance, clearance / 2, 0.0):
        inner = poly.buffer(-c) if c > 0 else poly
        if inner.is_empty:
            continue
        cx, cy = area.centroid
        cpt = ShapelyPoint(cx, cy)
        if inner.contains(cpt):
            return (cx, cy)
        # The boundary point of the shrunk polygon nearest the centroid, nudged inwards.
        nearest = (
            inner.exterior.interpolate(inner.exterior.project(cpt))
            if hasattr(inner, "exterior")
            else inner.representative_point()
        )
        rp = inner.representative_point()
        x = nearest.x + 0.05 * (rp.x - nearest.x)
        y = nearest.y + 0.05 * (rp.y - nearest.y)
        if inner.contains(ShapelyPoint(x, y)):
            return (x, y)
        return (rp.x, rp.y)
    return area.centroid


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
    max_steps: int = 200,
    *,
    margin: float = 0.6,
    arrive_radius: float = 0.5,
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
    max_steps: int = 200,
    *,
    arrive_radius: float = 0.75,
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


def start_pose(m: OsmAGMap, area_id: str, face: tuple[float, float] | None = None) -> Pose:
    """A start pose in an area's free point, facing ``face`` (or east)."""
    area = m.areas[area_id]
    x, y = free_point(area)
    yaw = math.atan2(face[1] - y, face[0] - x) if face else 0.0
    return Pose(x, y, area.level, yaw)
