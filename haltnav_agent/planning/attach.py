"""Attaching a point to its area's passages with grid costs, computed on the fly.

Grids are rasterised once per area and kept in memory; each attached point gets one distance
field (from the point to the whole area), which gives its cost to every passage of the area and
to any other point in the same area. Recent attachments are kept in a small LRU cache. Points are
snapped to 0.1 mm and costs quantised to 1 mm, as everywhere in the planner (see ``grid.py`` and
``costs.py``): a start drawn on a cell corner lands in the same cell on every install.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from haltnav_agent.osmag.model import OsmAGMap, Point
from haltnav_agent.planning.astar import descend, octile_fields
from haltnav_agent.planning.costs import (
    PairPath,
    cells_to_polyline,
    level_gap_m,
    passage_level_in,
    quantise_cost,
)
from haltnav_agent.planning.grid import AreaGrid, GridParams, rasterise_area, snap_point

__all__ = ["Attacher", "Attachment"]


@dataclass(frozen=True, eq=False)
class Attachment:
    """A point joined to the passages of its area.

    Attributes:
        area_id: The area.
        point: The point.
        level: Its level.
        links: Passage id to the path from the point to that passage's midpoint.
        grid: The area's grid.
        cell: The free cell the point was snapped to (``None`` if the area has no free cell).
        field: Distance in cells from ``cell`` (for paths to other points of the area).
    """

    area_id: str
    point: Point
    level: str | None
    links: Mapping[str, PairPath]
    grid: AreaGrid
    cell: tuple[int, int] | None
    field: npt.NDArray[np.float64] | None

    def path_to(self, other: Point) -> PairPath:
        """The path from this point to another point of the same area."""
        g = self.grid
        other = snap_point(other)
        target = g.nearest_free(*other)
        straight = PairPath(
            quantise_cost(math.dist(self.point, other)), (self.point, other), fallback=True
        )
        if self.cell is None or target is None or self.field is None:
            return straight
        d = float(self.field[target])
        if not math.isfinite(d):
            return straight
        cells = descend(self.field, g.free, target)
        cells.reverse()
        snap = math.dist(self.point, g.centre(self.cell)) + math.dist(other, g.centre(target))
        return PairPath(
            quantise_cost(d * g.resolution + snap), cells_to_polyline(g, cells, self.point, other)
        )


class Attacher:
    """Grids and point attachments for one map and one set of grid parameters."""

    def __init__(self, m: OsmAGMap, params: GridParams, max_cached: int = 32) -> None:
        self.map = m
        self.params = params
        self.grids: dict[str, AreaGrid] = {}
        self._cache: OrderedDict[tuple[str, float, float], Attachment] = OrderedDict()
        self._rep: dict[str, Point] = {}
        self.max_cached = max_cached

    def grid(self, area_id: str) -> AreaGrid:
        """The area's grid (rasterised on first use)."""
        g = self.grids.get(area_id)
        if g is None:
            ps = [p for p in self.map.passages_of(area_id) if p.areas[0] != p.areas[1]]
            g = rasterise_area(self.map.area(area_id), ps, self.params)
            self.grids[area_id] = g
        return g

    def representative_point(self, area_id: str) -> Point:
        """The centroid if the robot fits there, else the nearest free cell centre to it."""
        pt = self._rep.get(area_id)
        if pt is None:
            area = self.map.area(area_id)
            cx, cy = snap_point(area.centroid)
            g = self.grid(area_id)
            cell = g.cell_of(cx, cy)
            if area.contains(cx, cy) and g.in_grid(cell) and g.free[cell]:
                pt = (cx, cy)
            else:
                near = g.nearest_free(cx, cy)
                pt = snap_point(g.centre(near)) if near is not None else (cx, cy)
            self._rep[area_id] = pt
        return pt

    def attach(self, area_id: str, point: Point, level: str | None) -> Attachment:
        """Costs from ``point`` (in ``area_id``) to each of the area's passages."""
        point = snap_point(point)
        key = (area_id, point[0], point[1])
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            return hit
        g = self.grid(area_id)
        area = self.map.area(area_id)
        level = level if level is not None else area.level
        cell = g.nearest_free(*point)
        fieldv = None
        if cell is not None:
            fieldv = octile_fields(g.free, [cell])[0]
        links: dict[str, PairPath] = {}
        for pid, door in g.doors.items():
            if door.cell is None:
                continue  # too far from the polygon to reach from inside (see costs.py)
            p = self.map.passages[pid]
            plevel = passage_level_in(self.map, p, area)
            d = math.inf
            if fieldv is not None and door.cell is not None and plevel == level:
                d = float(fieldv[door.cell])
            if math.isfinite(d) and cell is not None and fieldv is not None:
                cells = descend(fieldv, g.free, door.cell)
                cells.reverse()
                snap = math.dist(point, g.centre(cell)) + math.dist(door.point, g.centre(door.cell))
                links[pid] = PairPath(
                    quantise_cost(d * g.resolution + snap),
                    cells_to_polyline(g, cells, point, door.point),
                )
            else:
                dz = level_gap_m(self.map, level, plevel, area)
                dxy = math.dist(point, door.point)
                links[pid] = PairPath(
                    quantise_cost(math.hypot(dxy, dz)), (point, door.point), fallback=True
                )
        att = Attachment(area_id, point, level, links, g, cell, fieldv)
        self._cache[key] = att
        while len(self._cache) > self.max_cached:
            self._cache.popitem(last=False)
        return att
