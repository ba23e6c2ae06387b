"""Finds the bottleneck passages that expert routes cross, and the poses that approach them.

An *approach* is one passage crossed out of one area on a planned route between two rooms,
with the route's context and the path the robot walks towards the passage. A passage is a
bottleneck when it is narrow (a door) or joins areas of different kinds (a room and a
corridor, a corridor and a stairwell): the places where one obstacle closes the way.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from haltnav_agent.errors import NoRoute, PlanningError, UserError
from haltnav_agent.osmag.classify import is_corridor
from haltnav_agent.osmag.model import Area, OsmAGMap, Passage
from haltnav_agent.planning.route import Route
from haltnav_agent.types import Pose, Snippet

if TYPE_CHECKING:
    from haltnav_agent.planning.planner import Planner

__all__ = ["Approach", "approach_poses", "bottleneck_reason", "find_approaches", "inward_normal"]

Point = tuple[float, float]


@dataclass(frozen=True)
class Approach:
    """One bottleneck passage crossed out of one area on an expert route.

    Attributes:
        map_name: The map's file stem.
        passage: The passage.
        from_area: The area the robot approaches from.
        to_area: The area beyond.
        route_areas: Area names of the whole route.
        snippet: The snippet whose target is this passage.
        path: The route's points before the passage, ending at the crossing point.
        level: The level of the approach.
        reason: Why the passage is a bottleneck (``narrow`` or ``area_change``).
    """

    map_name: str
    passage: Passage
    from_area: Area
    to_area: Area
    route_areas: tuple[str, ...]
    snippet: Snippet
    path: tuple[Point, ...]
    level: str | None
    reason: str

    @property
    def scene(self) -> str:
        """The split unit: the map plus the (unordered) area pair the passage joins."""
        return f"{self.map_name}:{'|'.join(sorted(self.passage.areas))}"


def _kind(a: Area) -> str:
    return "corridor" if is_corridor(a) else a.area_type


def bottleneck_reason(m: OsmAGMap, p: Passage, narrow_m: float = 1.5) -> str | None:
    """``narrow`` or ``area_change`` for a bottleneck passage, else None."""
    if p.width < narrow_m:
        return "narrow"
    a, b = (m.areas[i] for i in p.areas)
    return "area_change" if _kind(a) != _kind(b) else None


def inward_normal(p: Passage, area: Area) -> Point:
    """Unit normal of the passage segment pointing into ``area``."""
    (x0, y0), (x1, y1) = p.segment
    w = max(p.width, 1e-9)
    nx, ny = -(y1 - y0) / w, (x1 - x0) / w
    mx, my = p.midpoint
    if area.contains(mx + 0.3 * nx, my + 0.3 * ny):
        return (nx, ny)
    if area.contains(mx - 0.3 * nx, my - 0.3 * ny):
        return (-nx, -ny)
    cx, cy = area.centroid
    return (nx, ny) if (cx - mx) * nx + (cy - my) * ny >= 0 else (-nx, -ny)


def _route_snippets(m: OsmAGMap, route: Route) -> list[Snippet]:
    from haltnav_agent.planning import snippets_from_route

    return list(snippets_from_route(m, route))


def _approaches_of(m: OsmAGMap, name: str, route: Route, narrow_m: float) -> Iterator[Approach]:
    labels = tuple(m.areas[a].label for a in route.areas)
    snippets = {s.target_passage: s for s in _route_snippets(m, route) if s.target_passage}
    walked: list[tuple[float, float, str | None]] = []
    for leg in route.legs:
        walked.extend(leg.polyline)
        pid = leg.exit_passage
        if pid is None or pid not in snippets or pid not in m.passages:
            continue
        p = m.passages[pid]
        reason = bottleneck_reason(m, p, narrow_m)
        if reason is None or leg.area not in p.areas:
            continue
        to_id = p.other(leg.area)
        level = m.areas[leg.area].level
        path = [(x, y) for x, y, lv in walked if lv == level or level is None or lv is None]
        if len(path) < 2:
            continue
        yield Approach(
            map_name=name,
            passage=p,
            from_area=m.areas[leg.area],
            to_area=m.areas[to_id],
            route_areas=labels,
            snippet=snippets[pid],
            path=tuple(path),
            level=level,
            reason=reason,
        )


def find_approaches(
    m: OsmAGMap,
    planner: Planner,
    name: str,
    rng: np.random.Generator,
    *,
    max_routes: int = 120,
    narrow_m: float = 1.5,
) -> list[Approach]:
    """Plan routes between rooms (in a seeded order) and keep each new bottleneck approach.

    Args:
        m: The map.
        planner: A :class:`~haltnav_agent.planning.Planner` over ``m``.
        name: The map's name, for scenes.
        rng: Picks the order of room pairs.
        max_routes: Route queries at most.
        narrow_m: Passages narrower than this are bottlenecks.

    Raises:
        UserError: The map has fewer than two rooms.
    """
    rooms = [a.id for a in m.leaf_areas() if a.area_type == "room"]
    if len(rooms) < 2:
        raise UserError(f"map {name!r} has {len(rooms)} room(s); routes need at least two")
    pairs = [(a, b) for a in rooms for b in rooms if a != b]
    order = rng.permutation(len(pairs))
    found: dict[tuple[str, str], Approach] = {}
    for k in order[:max_routes]:
        start, goal = pairs[int(k)]
        try:
            route = planner.route(start, goal)
        except (NoRoute, PlanningError):
            continue
        for ap in _approaches_of(m, name, route, narrow_m):
            found.setdefault((ap.passage.id, ap.from_area.id), ap)
    return sorted(found.values(), key=lambda a: (a.passage.id, a.from_area.id))


def _point_back(path: Sequence[Point], dist: float) -> tuple[Point, Point] | None:
    """The point ``dist`` metres back along ``path`` from its end, and the heading there."""
    left = dist
    for i in range(len(path) - 1, 0, -1):
        (ax, ay), (bx, by) = path[i - 1], path[i]
        seg = math.hypot(bx - ax, by - ay)
        if seg >= left and seg > 1e-9:
            t = left / seg
            return ((bx - t * (bx - ax), by - t * (by - ay)), ((bx - ax) / seg, (by - ay) / seg))
        left -= seg
    return None


def approach_poses(
    ap: Approach,
    distances: Sequence[float],
    rng: np.random.Generator,
    free: Callable[[float, float], bool],
    *,
    yaw_jitter_deg: float = 8.0,
    wide_yaw_deg: float = 25.0,
    wide_fraction: float = 0.25,
    distance_jitter_m: float = 0.1,
    max_incidence_deg: float = 65.0,
    route_poses: bool = True,
) -> list[tuple[float, Pose]]:
    """Poses at about each distance before the passage, facing it (with jitter).

    A pose stands on the passage's inward normal where the robot fits there (``free``), as a
    robot lines up with a door before going through; otherwise on the route's path (a door in
    a corridor's side wall is seen obliquely). Poses that see the opening at more than
    ``max_incidence_deg`` off its normal, or where the robot does not fit, are left out.
    A ``wide_fraction`` of the poses turn up to ``wide_yaw_deg`` away instead of
    ``yaw_jitter_deg``, so the passage is also seen off-centre, as while a policy turns.
    With ``route_poses``, each distance also gets the pose of a robot following the route:
    on the path, heading along it (``yaw_jitter_deg`` jitter), wherever the passage is then.
    Returns ``(nominal distance, pose)`` pairs.
    """
    mx, my = ap.passage.midpoint
    nx, ny = inward_normal(ap.passage, ap.from_area)
    limit = math.cos(math.radians(max_incidence_deg))
    out = []
    for d in distances:
        dd = max(0.3, d + float(rng.uniform(-distance_jitter_m, distance_jitter_m)))
        spread = wide_yaw_deg if rng.random() < wide_fraction else yaw_jitter_deg
        jitter = math.radians(float(rng.uniform(-spread, spread)))
        cands = [(mx + nx * dd, my + ny * dd)]
        found = _point_back(ap.path, dd)
        if found is not None:
            cands.append(found[0])
        for x, y in cands:
            rx, ry = mx - x, my - y
            r = math.hypot(rx, ry)
            if r < 1e-6 or -(rx * nx + ry * ny) / r < limit or not free(x, y):
                continue
            yaw = math.remainder(math.atan2(ry, rx) + jitter, 2 * math.pi)
            out.append((d, Pose(x, y, ap.level, yaw)))
            break
        if route_poses and found is not None and free(*found[0]):
            (x, y), (hx, hy) = found
            small = math.radians(float(rng.uniform(-yaw_jitter_deg, yaw_jitter_deg)))
            heading = math.atan2(hy, hx)
            # Only where following the path differs from facing the passage: else a repeat.
            facing = math.atan2(my - y, mx - x)
            if abs(math.remainder(heading - facing, 2 * math.pi)) > math.radians(10):
                out.append((d, Pose(x, y, ap.level, math.remainder(heading + small, 2 * math.pi))))
    return out
