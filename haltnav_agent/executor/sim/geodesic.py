"""Geodesic distance on the simulator's own traversable grid.

Each level is rasterised at ``resolution`` (0.1 m by default) on one common grid: a cell is free
when its centre lies inside an area (or on a passage opened there) and at least
``radius - resolution/2`` from every wall and injected obstacle (the half cell keeps narrow doors
the exact motion check lets through from closing on the grid). Cells are 8-connected with
octile steps (1 and sqrt 2 cells), diagonals only where both side cells are free, and levels
are joined at the world's level links (a vertical link costs one cell). As vln.md §1 notes,
octile paths overestimate straight free-space distances by up to about 8 %.

Shortest paths come from an exact bucketed Dijkstra in numpy (Dial's rule: with every step at
least one cell long, all labels below ``min + 1`` are final, so each round settles a whole band
of cells at once). Distance fields are cached per goal cell and obstacle set.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from haltnav_agent.executor.sim.raster import GridSpec
from haltnav_agent.executor.sim.world import World
from haltnav_agent.types import Pose, Target

__all__ = ["DistanceField", "GeodesicGrid", "PointLike"]

Level = str | None
PointLike = Pose | Target | tuple[float, float] | tuple[float, float, str | None]

_SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True, eq=False)
class DistanceField:
    """Geodesic distances in metres from every cell to one goal (``inf``: unreachable).

    Attributes:
        grid: The common grid of all levels.
        levels: Level keys, in the order of the first axis of ``metres``.
        metres: ``float32 (levels, ny, nx)``.
        goal: The goal cell ``(level index, iy, ix)``, or ``None`` if the goal is not on the grid.
    """

    grid: GridSpec
    levels: tuple[Level, ...]
    metres: npt.NDArray[np.float32]
    goal: tuple[int, int, int] | None


@dataclass(frozen=True, eq=False)
class _Layout:
    grid: GridSpec
    levels: tuple[Level, ...]
    free: npt.NDArray[np.bool_]
    portals: npt.NDArray[np.int64]
    portal_w: npt.NDArray[np.float64]


def _as_point(p: PointLike) -> tuple[float, float, Level]:
    if isinstance(p, Pose | Target):
        return (float(p.x), float(p.y), p.level)
    if len(p) == 2:
        return (float(p[0]), float(p[1]), None)
    return (float(p[0]), float(p[1]), p[2])


class GeodesicGrid:
    """The traversable grid of a :class:`World` and geodesic queries on it.

    Args:
        world: The world (its obstacles count; the grid follows their changes).
        resolution: Cell size in metres.
        radius: The robot's radius: cells nearer than this to anything are blocked.
        snap_radius: Points off the free cells snap to the nearest free cell within this.
        cache_size: Distance fields kept.
    """

    def __init__(
        self,
        world: World,
        *,
        resolution: float = 0.1,
        radius: float = 0.2,
        snap_radius: float = 0.5,
        cache_size: int = 4,
    ) -> None:
        self.world = world
        self.resolution = resolution
        self.radius = radius
        self.snap_radius = snap_radius
        self._cache_size = cache_size
        self._layout: tuple[int, _Layout] | None = None
        self._fields: OrderedDict[tuple[int, int], DistanceField] = OrderedDict()

    # ---- the grid ----------------------------------------------------------------------------

    def layout(self) -> _Layout:
        """The free cells of every level (rebuilt when the obstacles change)."""
        if self._layout is not None and self._layout[0] == self.world.version:
            return self._layout[1]
        w = self.world
        levels = tuple(w.levels)
        bounds = [g.bounds for g in w.levels.values()]
        union = (
            min(b[0] for b in bounds),
            min(b[1] for b in bounds),
            max(b[2] for b in bounds),
            max(b[3] for b in bounds),
        )
        grid = GridSpec.covering(union, self.resolution, margin=2.0 * self.resolution)
        free = np.zeros((len(levels), grid.ny, grid.nx), bool)
        for i, lvl in enumerate(levels):
            free[i] = self._free_level(grid, lvl)
        # A one-cell frame of blocked cells keeps flat-index neighbours from wrapping round.
        free[:, 0, :] = free[:, -1, :] = free[:, :, 0] = free[:, :, -1] = False
        src, dst, wts = [], [], []
        closed = w.closed_passages()
        for link in w.links:
            if link.passage_id in closed:
                continue
            (ax, ay), (bx, by) = link.segment
            mx, my = (ax + bx) / 2.0, (ay + by) / 2.0
            ia, ib = levels.index(link.levels[0]), levels.index(link.levels[1])
            if link.kind == "vertical":
                pa = pb = (mx, my)
            else:
                ln = max(math.hypot(bx - ax, by - ay), 1e-9)
                nx, ny = -(by - ay) / ln * link.side_a, (bx - ax) / ln * link.side_a
                off = self.radius + self.resolution
                pa, pb = (mx + off * nx, my + off * ny), (mx - off * nx, my - off * ny)
            ca = self._snap(grid, free, ia, pa)
            cb = self._snap(grid, free, ib, pb)
            if ca is None or cb is None:
                continue
            fa = self._flat(grid, ia, ca)
            fb = self._flat(grid, ib, cb)
            wt = max(math.dist(pa, pb) / self.resolution, 1.0)
            src += [fa, fb]
            dst += [fb, fa]
            wts += [wt, wt]
        lay = _Layout(
            grid=grid,
            levels=levels,
            free=free,
            portals=np.array([src, dst], np.int64).reshape(2, -1),
            portal_w=np.array(wts, np.float64),
        )
        self._layout = (w.version, lay)
        self._fields.clear()
        return lay

    def free_mask(self, level: Level) -> tuple[GridSpec, npt.NDArray[np.bool_]]:
        """``(grid, free)`` of one level; ``free[iy, ix]``."""
        lay = self.layout()
        return lay.grid, lay.free[lay.levels.index(level)]

    def _free_level(self, grid: GridSpec, level: Level) -> npt.NDArray[np.bool_]:
        geo = self.world.levels[level]
        inside = np.zeros(grid.shape, np.uint8)
        grid.fill_polygons(inside, [f.polygon for f in geo.floors], 1)
        for pid in geo.openings:
            (ax, ay), (bx, by) = self.world.map.passages[pid].segment
            grid.draw_segments(inside, [[ax, ay, bx, by]], 1, thickness_m=0.4)
        prims = self.world.prims(level).collision
        blocked = np.zeros(grid.shape, np.uint8)
        grid.draw_segments(blocked, prims.segs, 1)
        grid.draw_discs(blocked, prims.circles, 1)
        grid.fill_polygons(blocked, prims.footprints, 1)
        clear = cv2.distanceTransform(
            (blocked == 0).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE
        )
        need = (self.radius - 0.5 * self.resolution) / self.resolution
        return np.asarray((inside > 0) & (clear > need))

    @staticmethod
    def _flat(grid: GridSpec, li: int, cell: tuple[int, int]) -> int:
        return (li * grid.ny + cell[0]) * grid.nx + cell[1]

    def _snap(
        self,
        grid: GridSpec,
        free: npt.NDArray[np.bool_],
        li: int,
        p: tuple[float, float],
    ) -> tuple[int, int] | None:
        cell = grid.cell(*p)
        if cell is not None and free[li, cell[0], cell[1]]:
            return cell
        r = int(math.ceil(self.snap_radius / grid.res))
        cx = math.floor((p[0] - grid.x0) / grid.res)
        cy = math.floor((p[1] - grid.y0) / grid.res)
        y0, y1 = max(cy - r, 0), min(cy + r + 1, grid.ny)
        x0, x1 = max(cx - r, 0), min(cx + r + 1, grid.nx)
        if y0 >= y1 or x0 >= x1:
            return None
        win = free[li, y0:y1, x0:x1]
        ys, xs = np.nonzero(win)
        if not len(ys):
            return None
        wx = grid.x0 + (xs + x0 + 0.5) * grid.res - p[0]
        wy = grid.y0 + (ys + y0 + 0.5) * grid.res - p[1]
        d = np.hypot(wx, wy)
        k = int(np.argmin(d))
        if d[k] > self.snap_radius:
            return None
        return (int(ys[k] + y0), int(xs[k] + x0))

    # ---- queries -----------------------------------------------------------------------------

    def locate(self, p: PointLike) -> tuple[int, int, int] | None:
        """The free cell ``(level index, iy, ix)`` a point snaps to, or ``None``."""
        x, y, level = _as_point(p)
        lay = self.layout()
        level = self.world.resolve_level(x, y, level)
        li = lay.levels.index(level)
        cell = self._snap(lay.grid, lay.free, li, (x, y))
        return None if cell is None else (li, cell[0], cell[1])

    def field(self, goal: PointLike) -> DistanceField:
        """The distance field to ``goal`` (cached)."""
        lay = self.layout()
        cell = self.locate(goal)
        key = (self.world.version, -1 if cell is None else self._flat(lay.grid, cell[0], cell[1:]))
        hit = self._fields.get(key)
        if hit is not None:
            self._fields.move_to_end(key)
            return hit
        if cell is None:
            metres = np.full(lay.free.shape, np.inf, np.float32)
        else:
            cells = _dijkstra(lay, key[1])
            metres = (cells * self.resolution).astype(np.float32).reshape(lay.free.shape)
        out = DistanceField(lay.grid, lay.levels, metres, cell)
        self._fields[key] = out
        while len(self._fields) > self._cache_size:
            self._fields.popitem(last=False)
        return out

    def distance(self, start: PointLike, goal: PointLike) -> float:
        """Geodesic metres from ``start`` to ``goal``.

        Returns ``inf`` when either point is off the free grid (beyond ``snap_radius``) or no
        path joins them.
        """
        s = self.locate(start)
        if s is None:
            return math.inf
        f = self.field(goal)
        return float(f.metres[s])


def _relax(
    dist: npt.NDArray[np.float64],
    nb: npt.NDArray[np.int64],
    nd: npt.NDArray[np.float64],
    found: list[npt.NDArray[np.int64]],
) -> None:
    """Lower ``dist`` at the cells ``nb`` to ``nd`` where that is shorter; note those cells."""
    better = nd < dist[nb]
    if better.any():
        nb = nb[better]
        np.minimum.at(dist, nb, nd[better])
        found.append(nb)


def _dijkstra(lay: _Layout, source: int) -> npt.NDArray[np.float64]:
    """Octile distances in cells from ``source`` over the free cells and the portals."""
    free = lay.free.reshape(-1)
    nx = lay.grid.nx
    n = free.size
    dist = np.full(n, np.inf)
    dist[source] = 0.0
    queued = np.zeros(n, bool)
    queued[source] = True
    pend = np.array([source], np.int64)
    straight = [(1, 1.0), (-1, 1.0), (nx, 1.0), (-nx, 1.0)]
    diagonal = [(nx + 1, 1, nx), (nx - 1, -1, nx), (-nx + 1, 1, -nx), (-nx - 1, -1, -nx)]
    p_src, p_dst = lay.portals
    has_portals = p_src.size > 0
    while pend.size:
        dp = dist[pend]
        theta = float(dp.min())
        sel = dp < theta + 1.0
        cur = pend[sel]
        pend = pend[~sel]
        queued[cur] = False
        dc = dist[cur]
        found: list[npt.NDArray[np.int64]] = []
        for off, w in straight:
            nb = cur + off
            ok = free[nb]
            _relax(dist, nb[ok], dc[ok] + w, found)
        for off, ox, oy in diagonal:
            nb = cur + off
            ok = free[nb] & free[cur + ox] & free[cur + oy]
            _relax(dist, nb[ok], dc[ok] + _SQRT2, found)
        if has_portals:
            hit = np.isin(p_src, cur)
            if hit.any():
                _relax(dist, p_dst[hit], dist[p_src[hit]] + lay.portal_w[hit], found)
        if found:
            new = np.unique(np.concatenate(found))
            new = new[~queued[new]]
            queued[new] = True
            pend = np.concatenate([pend, new])
    return dist
