from __future__ import annotations

import math
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from planning_support import MERGE_2, MapBuilder, move_one_vertex, strip_map

from haltnav_agent.errors import MapError, UserError
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.planning.astar import octile_fields
from haltnav_agent.planning.grid import GridParams, rasterise_area
from haltnav_agent.planning.levelgrid import rasterise_level

ROOM = [(0.0, 0.0), (4.0, 0.0), (4.0, 1.0), (4.0, 1.3), (4.0, 3.0), (0.0, 3.0)]


def _connected(grid, a, b) -> bool:  # type: ignore[no-untyped-def]
    return math.isfinite(float(octile_fields(grid.free, [a])[0][b]))


def test_polygon_filled_walls_inflated_door_open() -> None:
    mb = MapBuilder().area("R", ROOM).area("S", [(4, 0), (6, 0), (6, 3), (4, 3)])
    # A 0.3 m door: narrower than the robot's 0.4 m diameter, so inflation alone would close it.
    m = mb.door("d", "R", "S", (4.0, 1.0), (4.0, 1.3)).build()
    g = rasterise_area(m.areas["R"], m.passages_of("R"))
    door = g.doors["d"]
    assert door.matched == "ids" and door.cell is not None
    centre = g.cell_of(2.0, 1.5)
    assert g.free[centre]
    assert _connected(g, door.cell, centre)
    # Cells within the robot radius of a wall are not free; the centre band is.
    assert not g.free[g.cell_of(2.0, 0.05)] and not g.free[g.cell_of(0.1, 1.5)]
    assert g.free[g.cell_of(2.0, 0.35)]
    assert not g.free[g.cell_of(-0.5, 1.5)]  # outside the polygon


def test_wall_edges_stay_closed_without_passage() -> None:
    m = MapBuilder().area("R", ROOM).build()
    g = rasterise_area(m.areas["R"], [])
    assert g.free[g.cell_of(2.0, 1.5)]
    assert not g.free[g.cell_of(4.0, 1.15)]  # where a door would be there is wall


def test_passage_off_polygon_matched_geometrically() -> None:
    mb = MapBuilder().area("R", ROOM)
    mb.area("S", [(4.2, 0), (6, 0), (6, 3), (4.2, 3)])
    # Drawn on S's wall, 0.2 m outside R, with nodes that are not R's vertices (osmag.md §9).
    m = mb.door("d", "R", "S", (4.2, 1.5), (4.2, 2.4)).build()
    g = rasterise_area(m.areas["R"], m.passages_of("R"))
    door = g.doors["d"]
    assert door.matched == "geometry" and door.cell is not None
    assert _connected(g, door.cell, g.cell_of(2.0, 1.5))


def test_passage_on_non_adjacent_vertices_opens_the_whole_stretch() -> None:
    mb = MapBuilder().area("R", ROOM).area("S", [(4, 0), (6, 0), (6, 3), (4, 3)])
    m = mb.door("d", "R", "S", (4.0, 0.0), (4.0, 1.3)).build()  # vertices 1 and 3 of R
    g = rasterise_area(m.areas["R"], m.passages_of("R"))
    assert g.doors["d"].matched == "geometry"
    for y in (0.5, 1.15):  # both sub-edges are open: no inflation next to them
        assert g.free[g.cell_of(3.85, y)]
    assert not g.free[g.cell_of(3.85, 2.5)]  # the rest of that side is wall


def test_far_passage_is_left_unattached() -> None:
    mb = MapBuilder().area("R", ROOM).area("S", [(10, 0), (12, 0), (12, 3), (10, 3)])
    m = mb.door("d", "R", "S", (10.0, 1.0), (10.0, 2.0)).build()
    g = rasterise_area(m.areas["R"], m.passages_of("R"))
    assert g.doors["d"].cell is None and g.doors["d"].matched == "none"


def test_resolution_and_radius_are_parameters() -> None:
    m = strip_map()
    fine = rasterise_area(m.areas["C"], m.passages_of("C"), GridParams(resolution=0.05))
    coarse = rasterise_area(m.areas["C"], m.passages_of("C"), GridParams(resolution=0.2))
    assert fine.shape[1] > 3 * coarse.shape[1]
    thin = rasterise_area(m.areas["C"], m.passages_of("C"), GridParams(robot_radius=0.0))
    fat = rasterise_area(m.areas["C"], m.passages_of("C"), GridParams(robot_radius=0.5))
    assert thin.free.sum() > fat.free.sum()
    for g in (fine, coarse, thin, fat):
        cells = [d.cell for d in g.doors.values()]
        fields = octile_fields(g.free, cells[:1])
        assert all(np.isfinite(fields[0][c]) for c in cells)  # every door reachable


@pytest.mark.parametrize(
    "kw", [{"resolution": 0.0}, {"robot_radius": -1.0}, {"max_cells": 0}, {"max_cells": 1.5}]
)
def test_bad_parameters(kw: dict[str, float]) -> None:
    with pytest.raises(UserError):
        GridParams(**kw)


def test_grid_is_the_same_for_coordinates_that_differ_below_a_tenth_of_a_millimetre() -> None:
    # Projected coordinates carry ~1e-7 m of round-off (4.99999993 for a wall drawn at 5.0): the
    # grid must not depend on which side of a cell edge that round-off falls.
    def build(noise: float):  # type: ignore[no-untyped-def]
        room = [(0.0, 0.0), (5.0, 0.0), (5.0, 1.0), (5.0, 2.0), (5.0, 3.0), (0.0, 3.0)]
        side = [(5.0, 0.0), (8.0, 0.0), (8.0, 3.0), (5.0, 3.0), (5.0, 2.0), (5.0, 1.0)]
        mb = MapBuilder()
        mb.area("R", [(x + noise, y - noise) for x, y in room])
        mb.area("S", [(x + noise, y - noise) for x, y in side])
        m = mb.door("d", "R", "S", (5.0 + noise, 1.0 - noise), (5.0 + noise, 2.0 - noise)).build()
        return rasterise_area(m.areas["R"], m.passages_of("R"))

    clean = build(0.0)
    for noise in (-7e-8, 2e-7, -4e-7):
        g = build(noise)
        assert g.origin == clean.origin and g.doors == clean.doors
        assert np.array_equal(g.free, clean.free) and np.array_equal(g.inside, clean.inside)


def test_a_grid_over_the_cell_budget_is_refused_before_allocating(tmp_path: Path) -> None:
    moved = tmp_path / "moved.osm"
    aid, _ = move_one_vertex(MERGE_2, moved)
    m = load_map(moved)
    tracemalloc.start()
    try:
        with pytest.raises(MapError) as info:
            rasterise_area(m.areas[aid], m.passages_of(aid))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 5_000_000  # numpy's allocations are traced; the grid would be ~50 MB each
    err = info.value
    assert err.element_id == aid and err.line == m.areas[aid].line
    assert m.areas[aid].label in err.message and "over the budget of 4,000,000" in err.message
    assert "HALTNAV_MAX_GRID_CELLS" in err.message


def test_cell_budget_is_configurable(monkeypatch: pytest.MonkeyPatch) -> None:
    m = strip_map()
    g = rasterise_area(m.areas["C"], m.passages_of("C"))
    budget = g.free.size
    assert rasterise_area(m.areas["C"], m.passages_of("C"), GridParams(max_cells=budget))
    with pytest.raises(MapError, match=f"over the budget of {budget - 1:,}"):
        rasterise_area(m.areas["C"], m.passages_of("C"), GridParams(max_cells=budget - 1))
    monkeypatch.setenv("HALTNAV_MAX_GRID_CELLS", str(budget - 1))
    with pytest.raises(MapError, match="over the budget"):
        rasterise_area(m.areas["C"], m.passages_of("C"))
    monkeypatch.setenv("HALTNAV_MAX_GRID_CELLS", "lots")
    with pytest.raises(UserError, match="HALTNAV_MAX_GRID_CELLS"):
        GridParams()


def test_level_grid_has_a_budget_too() -> None:
    m = strip_map()
    lg = rasterise_level(m, "1")
    assert rasterise_level(m, "1", max_cells=lg.free.size).free.shape == lg.free.shape
    with pytest.raises(MapError, match="level 1 spans"):
        rasterise_level(m, "1", max_cells=lg.free.size - 1)


def test_one_point_fixed_is_the_array_version() -> None:
    from haltnav_agent.planning.grid import _Canvas

    rng = np.random.default_rng(7)
    cv = _Canvas((-12.3, 4.05), 0.1, (100, 100))
    pts = [(float(x), float(y)) for x, y in rng.uniform(-20, 20, (500, 2))]
    pts += [(-12.3 + 0.1 * k / 32, 4.05 + 0.1 * k / 32) for k in range(64)]  # half-steps: ties
    want = cv.fixed(pts).tolist()
    assert [list(cv.fixed1(p)) for p in pts] == want
