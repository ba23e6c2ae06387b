"""Where robots start: points clear of an area's walls, and poses in them.

The agent (a start in an area), the fixed-route drive (a start at a route's first point), the
benchmark generator and the prompt snapshots all place robots with :func:`clear_point`.
"""

from __future__ import annotations

import math

from shapely.geometry import Point as ShapelyPoint
from shapely.geometry import Polygon

from haltnav_agent.osmag.model import Area, OsmAGMap
from haltnav_agent.types import Pose

__all__ = ["CLEARANCE_M", "clear_point", "free_point", "start_pose"]

# The robot's radius plus a margin: a start this far from the walls can turn on the spot.
CLEARANCE_M = 0.45


def clear_point(
    area: Area, x: float, y: float, clearance: float = CLEARANCE_M
) -> tuple[float, float]:
    """``(x, y)`` if it is ``clearance`` inside ``area``'s walls, else the nearest point that is.

    Narrow areas get the largest clearance they allow (halving it down to none).
    """
    poly = Polygon(area.polygon)
    if not poly.is_valid:
        poly = poly.buffer(0)
    here = ShapelyPoint(x, y)
    c = clearance
    while c > 0.01:
        inner = poly.buffer(-c)
        if not inner.is_empty:
            if inner.contains(here):
                return (x, y)
            # Nearest point of the shrunk area, pulled a hair inside it.
            near = inner.boundary.interpolate(inner.boundary.project(here))
            inside = inner.buffer(-0.02)
            if not inside.is_empty:
                near = inside.boundary.interpolate(inside.boundary.project(here))
            return (near.x, near.y)
        c /= 2.0
    return (x, y)


def free_point(area: Area, clearance: float = CLEARANCE_M) -> tuple[float, float]:
    """The point nearest ``area``'s centroid that is ``clearance`` inside its walls."""
    return clear_point(area, *area.centroid, clearance)


def start_pose(m: OsmAGMap, area_id: str, face: tuple[float, float] | None = None) -> Pose:
    """A start pose at an area's free point, facing ``face`` (or east)."""
    area = m.areas[area_id]
    x, y = free_point(area)
    yaw = math.atan2(face[1] - y, face[0] - x) if face else 0.0
    return Pose(x, y, area.level, yaw)
