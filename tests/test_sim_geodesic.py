"""Geodesic distances on the simulator's traversable grid."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from haltnav_agent.executor.sim.geodesic import GeodesicGrid, _dijkstra, _Layout
from haltnav_agent.executor.sim.obstacles import BoxSpec
from haltnav_agent.executor.sim.raster import GridSpec
from haltnav_agent.executor.sim.world import World
from haltnav_agent.osmag import load_map
from haltnav_agent.resources import bundled_map
from haltnav_agent.types import Pose, Target
from tests.sim_support import make_map, rect, two_levels, two_rooms


def test_straight_line_in_free_space_is_close_to_euclidean() -> None:
    g = GeodesicGrid(World(make_map([("A", "r", None, "room", rect(0, 0, 10, 10))], [])))
    d = g.distance((2.0, 5.0), (8.0, 5.0))
    assert d == pytest.approx(6.0, abs=0.11)
    diag = g.distance((2.0, 2.0), (8.0, 8.0))
    assert diag == pytest.approx(6.0 * math.sqrt(2.0), abs=0.15)
    # Octile steps overestimate off-axis lines by at most about 8 %.
    odd = g.distance((2.0, 2.0), (8.0, 4.5))
    assert math.dist((2, 2), (8, 4.5)) <= odd + 0.1 <= 1.09 * math.dist((2, 2), (8, 4.5)) + 0.2


def test_path_goes_through_the_door_and_closing_it_disconnects() -> None:
    world = World(two_rooms())
    g = GeodesicGrid(world)
    a, b = (2.0, 0.5), (6.0, 0.5)
    # Round the door post's inflated corner: the centre passes at y >= 1.75.
    via_door = math.dist(a, (4.0, 1.75)) + math.dist((4.0, 1.75), b)
    d = g.distance(a, b)
    assert via_door - 0.1 < d < 1.09 * via_door
    door = world.close_passage("P")
    assert g.distance(a, b) == math.inf
    assert g.distance(a, (1.0, 3.0)) < math.inf
    world.remove_obstacle(door)
    assert g.distance(a, b) == pytest.approx(d)


def test_obstacles_lengthen_paths() -> None:
    world = World(make_map([("A", "r", None, "room", rect(0, 0, 10, 4))], []))
    g = GeodesicGrid(world)
    free = g.distance((1.0, 2.0), (9.0, 2.0))
    world.add_obstacle(BoxSpec(5.0, 1.5, size=(1.0, 3.0, 1.0)))
    around = g.distance((1.0, 2.0), (9.0, 2.0))
    assert around > free + 0.5


def test_fields_are_cached_per_goal_and_obstacle_set() -> None:
    world = World(two_rooms())
    g = GeodesicGrid(world)
    f1 = g.field((6.0, 2.0))
    assert g.field(Target(6.0, 2.0)) is f1
    world.add_obstacle(BoxSpec(1.0, 1.0, size=(0.3, 0.3, 0.3)))
    assert g.field((6.0, 2.0)) is not f1


def test_levels_join_at_vertical_and_boundary_links() -> None:
    world = World(two_levels())
    g = GeodesicGrid(world)
    start, goal = Pose(3.0, 2.0, "1"), Pose(3.0, 2.0, "2")
    # Level 2's hall reaches the level-1 elevator through the boundary passage X, and on
    # level 1 the elevator opens into the hall below.
    assert g.distance(Pose(2.0, 2.0, "2"), Pose(2.0, 5.0, "1")) < 4.0
    via_elevator = g.distance(start, goal)
    assert 4.0 < via_elevator < 6.0
    world.close_passage("X")
    # Hall -> stairs door -> link at (7, 2) -> back on level 2: about 2 x 4 m.
    assert 7.5 < g.distance(start, goal) < 9.0
    world.close_passage("V")
    assert g.distance(start, goal) == math.inf


def test_points_off_the_grid_snap_or_give_inf() -> None:
    g = GeodesicGrid(World(two_rooms()))
    assert g.distance((0.05, 0.05), (1.0, 1.0)) < 1.5
    assert g.distance((20.0, 20.0), (1.0, 1.0)) == math.inf
    assert g.locate((20.0, 20.0)) is None


def _reference_dijkstra(free: np.ndarray, source: tuple[int, int]) -> np.ndarray:
    ny, nx = free.shape
    dist = np.full(free.shape, np.inf)
    dist[source] = 0.0
    heap = [(0.0, source)]
    steps = [(dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx]
    while heap:
        d, (y, x) = heapq.heappop(heap)
        if d > dist[y, x]:
            continue
        for dy, dx in steps:
            yy, xx = y + dy, x + dx
            if not (0 <= yy < ny and 0 <= xx < nx and free[yy, xx]):
                continue
            if dy and dx and not (free[y + dy, x] and free[y, x + dx]):
                continue
            nd = d + (math.sqrt(2.0) if dy and dx else 1.0)
            if nd < dist[yy, xx]:
                dist[yy, xx] = nd
                heapq.heappush(heap, (nd, (yy, xx)))
    return dist


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bucketed_dijkstra_is_exact(seed: int) -> None:
    rng = np.random.default_rng(seed)
    free = rng.random((40, 50)) > 0.3
    free[0, :] = free[-1, :] = free[:, 0] = free[:, -1] = False
    ys, xs = np.nonzero(free)
    src = (int(ys[0]), int(xs[0]))
    grid = GridSpec(0.0, 0.0, 0.1, 50, 40)
    lay = _Layout(grid, (None,), free[None], np.zeros((2, 0), np.int64), np.zeros(0))
    got = _dijkstra(lay, src[0] * 50 + src[1]).reshape(40, 50)
    want = _reference_dijkstra(free, src)
    assert np.array_equal(np.isinf(got), np.isinf(want))
    fin = np.isfinite(want)
    assert np.allclose(got[fin], want[fin], atol=1e-9)


def test_office_map_rooms_are_reachable() -> None:
    m = load_map(bundled_map("office_floor"))
    g = GeodesicGrid(World(m))
    rooms = [a for a in m.leaf_areas() if a.area_type == "room"]
    goal = rooms[0].centroid
    f = g.field(goal)
    for a in rooms[1:]:
        cell = g.locate(a.centroid)
        assert cell is not None and math.isfinite(float(f.metres[cell])), a.label
