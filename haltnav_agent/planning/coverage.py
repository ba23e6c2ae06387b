"""Where to look from so that a room's whole floor is seen: viewpoints from its polygon.

The floor is cut into square cells; a cell is *seen* from a viewpoint when its centre is within
``sight_m`` and the straight line to it stays inside the room (walls hide the rest of an L-shaped
room). A robot that turns a full circle at a viewpoint sees every cell seen from it (its camera
looks at every bearing once). Viewpoints are candidate cells at least ``clearance_m`` from the
walls (where the robot can stand and turn), picked greedily (the one that sees most of what is
still unseen, ties to the nearest) until every cell is seen, then ordered as a nearest-neighbour
tour from the robot's position. This is a set cover, not a random walk: a room one viewpoint sees
whole gets one viewpoint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import shapely
from shapely.geometry import Polygon

from haltnav_agent.osmag.model import Area, Point

__all__ = ["RoomCoverage", "room_coverage", "seen_cells"]


@dataclass(frozen=True)
class RoomCoverage:
    """A room's viewpoints and how much of its floor they see.

    Attributes:
        area: The room's id.
        viewpoints: Where to stand and turn, in visiting order.
        cells: Centres of the floor cells.
        seen: How many cells the viewpoints see together.
        status: ``complete`` when every cell is seen, else ``partial`` (cells no standing point
            sees: a nook narrower than the robot).
    """

    area: str
    viewpoints: tuple[Point, ...]
    cells: tuple[Point, ...]
    seen: int

    @property
    def fraction(self) -> float:
        """Seen cells over all cells (1.0 for a room without cells)."""
        return self.seen / len(self.cells) if self.cells else 1.0

    @property
    def status(self) -> Literal["complete", "partial"]:
        """``complete`` when the viewpoints see the whole floor."""
        return "complete" if self.seen == len(self.cells) else "partial"


def _poly(area: Area) -> Polygon:
    p = Polygon(area.polygon)
    return p if p.is_valid else p.buffer(0)


def seen_cells(
    area: Area, viewpoints: list[Point] | tuple[Point, ...], cells: np.ndarray, sight_m: float
) -> np.ndarray:
    """``(len(viewpoints), len(cells))`` booleans: which cell each viewpoint sees."""
    poly = _poly(area)
    convex = poly.convex_hull.area - poly.area < 1e-6
    out = np.zeros((len(viewpoints), len(cells)), bool)
    if not len(cells):
        return out
    room = poly.buffer(1e-6)
    shapely.prepare(room)
    for i, (vx, vy) in enumerate(viewpoints):
        near = np.hypot(cells[:, 0] - vx, cells[:, 1] - vy) <= sight_m
        if convex or not near.any():
            out[i] = near
            continue
        idx = np.nonzero(near)[0]
        coords = np.stack([np.tile([vx, vy], (len(idx), 1)), cells[idx]], axis=1)
        out[i, idx] = shapely.contains(room, shapely.linestrings(coords))
    return out


def room_coverage(
    area: Area,
    *,
    sight_m: float = 4.0,
    cell_m: float = 0.5,
    clearance_m: float = 0.45,
    start: Point | None = None,
) -> RoomCoverage:
    """Viewpoints that together see the whole floor of ``area`` (see the module docstring).

    Args:
        area: The room.
        sight_m: How far the robot's detector sees.
        cell_m: Floor cell size.
        clearance_m: How far from the walls a viewpoint must be.
        start: The robot's position, where the tour starts (default: the first viewpoint).
    """
    poly = _poly(area)
    min_x, min_y, max_x, max_y = poly.bounds
    xs = np.arange(min_x + cell_m / 2, max_x, cell_m)
    ys = np.arange(min_y + cell_m / 2, max_y, cell_m)
    grid = np.array([(x, y) for y in ys for x in xs], float).reshape(-1, 2)
    cells = grid[shapely.contains_xy(poly, grid[:, 0], grid[:, 1])] if len(grid) else grid
    if not len(cells):
        return RoomCoverage(area.id, (area.centroid,), (), 0)
    c = clearance_m
    inner = poly.buffer(-c)
    while inner.is_empty and c > 0.05:
        c /= 2.0
        inner = poly.buffer(-c)
    cand_mask = shapely.contains_xy(inner, cells[:, 0], cells[:, 1]) if not inner.is_empty else None
    cands = cells[cand_mask] if cand_mask is not None and cand_mask.any() else cells
    vis = seen_cells(area, [tuple(p) for p in cands], cells, sight_m)
    unseen = vis.any(axis=0)
    here = np.array(start if start is not None else cands[0], float)
    chosen: list[int] = []
    while unseen.any():
        gain = (vis & unseen).sum(axis=1)
        best = int(gain.max())
        if best == 0:
            break
        ties = np.nonzero(gain == best)[0]
        pick = int(ties[np.argmin(np.hypot(*(cands[ties] - here).T))])
        chosen.append(pick)
        unseen &= ~vis[pick]
    seen = int(vis[chosen].any(axis=0).sum()) if chosen else 0
    tour: list[Point] = []
    left = list(chosen)
    pos = here
    while left:
        k = min(left, key=lambda i: math.hypot(*(cands[i] - pos)))
        left.remove(k)
        tour.append((float(cands[k][0]), float(cands[k][1])))
        pos = cands[k]
    return RoomCoverage(area.id, tuple(tour), tuple((float(x), float(y)) for x, y in cells), seen)
