"""One occupancy grid for a whole level: the union of its leaf areas' grids.

The passage planner never needs it; it is the baseline the planner benchmark compares against
(grid A* over a floor, as upstream's ``PlanInGridMap``), and a handy picture of free space. Like
each area's grid it has a cell budget, checked before the level array is allocated.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import MapError
from haltnav_agent.osmag.model import OsmAGMap, Point
from haltnav_agent.planning.grid import AreaGrid, GridParams, cell_floor, rasterise_area

__all__ = ["DEFAULT_MAX_LEVEL_CELLS", "LevelGrid", "rasterise_level"]

# 64 MB of booleans; the largest real level (fixid, level 2) needs 3.5 million cells.
DEFAULT_MAX_LEVEL_CELLS = 64_000_000


@dataclass(frozen=True, eq=False)
class LevelGrid:
    """Free space of one level.

    Attributes:
        level: The level.
        resolution: Cell size in metres.
        origin: World coordinates of the corner of cell ``(0, 0)``.
        free: Boolean array ``(rows, cols)``.
    """

    level: str | None
    resolution: float
    origin: Point
    free: npt.NDArray[np.bool_]

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """The cell containing a world point."""
        ox, oy = self.origin
        return (cell_floor((y - oy) / self.resolution), cell_floor((x - ox) / self.resolution))

    def centre(self, cell: tuple[int, int]) -> Point:
        """World coordinates of a cell centre."""
        ox, oy = self.origin
        return (ox + (cell[1] + 0.5) * self.resolution, oy + (cell[0] + 0.5) * self.resolution)


def rasterise_level(
    m: OsmAGMap,
    level: str | None,
    params: GridParams | None = None,
    grids: Mapping[str, AreaGrid] | None = None,
    max_cells: int = DEFAULT_MAX_LEVEL_CELLS,
) -> LevelGrid:
    """Paste the leaf areas of ``level`` that have passages into one grid.

    Walls, doors and inflation are as in each area's own grid.

    Args:
        m: The map.
        level: The level to rasterise.
        params: Grid parameters (must match ``grids`` if given).
        grids: Already rasterised area grids to reuse.
        max_cells: Refuse a level grid with more cells than this.

    Raises:
        MapError: An area's grid, or the level's, is over its cell budget.
    """
    params = params or GridParams()
    res = params.resolution
    parts: list[AreaGrid] = []
    for aid in m.leaf_ids:
        a = m.areas[aid]
        # Areas without passages (floor outlines kept as leaf structures) are not walkable:
        # pasting them would open the whole floor.
        if a.level != level or not m.passages_of(aid):
            continue
        g = grids.get(aid) if grids is not None else None
        if g is None:
            ps = [p for p in m.passages_of(aid) if p.areas[0] != p.areas[1]]
            g = rasterise_area(a, ps, params)
        parts.append(g)
    if not parts:
        return LevelGrid(level, res, (0.0, 0.0), np.zeros((0, 0), dtype=bool))
    # Area grid origins are multiples of the resolution, so each pastes at an integer offset.
    ox = min(g.origin[0] for g in parts)
    oy = min(g.origin[1] for g in parts)
    offs = [(round((g.origin[1] - oy) / res), round((g.origin[0] - ox) / res)) for g in parts]
    rows = max(r + g.shape[0] for (r, _), g in zip(offs, parts, strict=True))
    cols = max(c + g.shape[1] for (_, c), g in zip(offs, parts, strict=True))
    if rows * cols > max_cells:
        raise MapError(
            f"level {level} spans {cols * res:.0f} m x {rows * res:.0f} m: its grid would have "
            f"{rows * cols:,} cells at {res} m, over the budget of {max_cells:,} (check the "
            "level's areas with haltnav validate, or pass max_cells)"
        )
    free = np.zeros((rows, cols), dtype=bool)
    for (r, c), g in zip(offs, parts, strict=True):
        h, w = g.shape
        free[r : r + h, c : c + w] |= g.free
    return LevelGrid(level, res, (ox, oy), free)
