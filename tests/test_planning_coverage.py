"""Room coverage: viewpoints from the polygon that together see the whole floor."""

from __future__ import annotations

import math

import numpy as np
from shapely.geometry import Point as ShapelyPoint
from shapely.geometry import Polygon

from haltnav_agent.osmag.model import Area
from haltnav_agent.planning.coverage import room_coverage, seen_cells


def _area(poly: list[tuple[float, float]]) -> Area:
    return Area("R", "room", "1", "room", tuple(poly), ())


L_SHAPE = [(0, 0), (20, 0), (20, 2), (2, 2), (2, 12), (0, 12)]


def test_a_small_room_is_seen_whole_from_one_viewpoint() -> None:
    cov = room_coverage(_area([(0, 0), (4, 0), (4, 3), (0, 3)]), sight_m=4.0)
    assert len(cov.viewpoints) == 1 and cov.status == "complete" and cov.fraction == 1.0


def test_the_viewpoints_see_every_floor_cell_of_an_l_shaped_corridor() -> None:
    area = _area(L_SHAPE)
    cov = room_coverage(area, sight_m=4.0, start=(1.0, 11.0))
    assert cov.status == "complete"
    cells = np.array(cov.cells)
    vis = seen_cells(area, cov.viewpoints, cells, 4.0)
    assert vis.any(axis=0).all()  # the whole floor area is seen
    poly = Polygon(L_SHAPE)
    for x, y in cov.viewpoints:
        assert poly.buffer(-0.45 + 1e-9).contains(ShapelyPoint(x, y))
    assert math.dist(cov.viewpoints[0], (1.0, 11.0)) < 4.0  # the tour starts near the robot
    # The wall of the L hides the corner: nothing sees round it from the far end of a leg.
    assert not seen_cells(area, [(1.0, 11.0)], np.array([(19.0, 1.0)]), 40.0).any()
    # 20 m and 12 m legs seen 4 m either way: a set cover needs a handful, not one per cell.
    assert 3 <= len(cov.viewpoints) <= 8
