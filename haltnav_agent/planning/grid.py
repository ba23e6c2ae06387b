"""Rasterising one leaf area to an occupancy grid, with its doors opened.

The polygon is filled free; every boundary stretch that is not a passage of the area is drawn as a
wall; free space is shrunk by the robot radius (distance to the nearest wall); then each door is
reopened so that inflation never closes it. Passages are matched to the boundary by node ids when
their nodes are adjacent vertices, and otherwise geometrically, because real files have passage
nodes that lie off the polygon or on non-adjacent vertices (osmag.md §9).

Cell ``(row, col)`` covers ``x in [ox + col*res, ox + (col+1)*res)`` and the same for ``y`` with
``row``; rows grow northwards (no image flip).

Reproducibility: map coordinates are snapped to 0.1 mm (:data:`COORD_DECIMALS`, the resolution of
:attr:`OsmAGMap.content_hash`, which keys the cost cache) before anything is rasterised. Projected
coordinates carry about 1e-7 m of round-off, and a vertex drawn on a cell edge (4.99999993 for 5.0)
would otherwise land in one cell or the other depending on it; snapped, the grid is a function of
exactly the geometry the cache key covers. Rasterising uses cv2 and numpy only (no shapely).

Size: a grid over :attr:`GridParams.max_cells` cells is refused with a :class:`MapError` naming
the area before anything is allocated (a vertex moved a kilometre away would otherwise ask for
gigabytes).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import MapError, UserError
from haltnav_agent.osmag.model import Area, Passage, Point

__all__ = [
    "COORD_DECIMALS",
    "DEFAULT_MAX_GRID_CELLS",
    "AreaGrid",
    "DoorAnchor",
    "GridParams",
    "cell_floor",
    "grid_extent",
    "rasterise_area",
    "snap_point",
]

Cell = tuple[int, int]

COORD_DECIMALS = 4
DEFAULT_MAX_GRID_CELLS = 4_000_000
ENV_MAX_GRID_CELLS = "HALTNAV_MAX_GRID_CELLS"


def snap_point(p: Point) -> Point:
    """``p`` rounded to 0.1 mm, the resolution the planner works at (see the module docstring)."""
    return (round(p[0], COORD_DECIMALS) + 0.0, round(p[1], COORD_DECIMALS) + 0.0)


def _default_max_cells() -> int:
    raw = os.environ.get(ENV_MAX_GRID_CELLS, "").strip()
    if not raw:
        return DEFAULT_MAX_GRID_CELLS
    try:
        value = int(raw.replace("_", ""))
    except ValueError:
        value = 0
    if value <= 0:
        raise UserError(f"{ENV_MAX_GRID_CELLS}={raw!r} is not a positive integer")
    return value


def cell_floor(v: float) -> int:
    """``floor`` that keeps a point on a cell edge in the upper cell despite rounding."""
    return math.floor(v + 1e-9)


_SHIFT = 4  # cv2 sub-pixel bits: vertices keep 1/16 of a cell of precision
_SCALE = float(1 << _SHIFT)


@dataclass(frozen=True)
class GridParams:
    """Rasterisation parameters (part of the cost cache key).

    Attributes:
        resolution: Cell size in metres.
        robot_radius: Free space is shrunk by this many metres from walls.
        door_disc_m: Radius of the free disc drawn at each door midpoint (upstream: 4 cells).
        match_tol_m: A boundary stretch within this distance of a passage opens for it.
        match_angle_deg: ... and only when it runs within this angle of the passage.
        max_snap_m: Passages farther than this from the polygon are left unmatched.
        margin_cells: Cells of border around the polygon's bounding box.
        max_cells: Refuse to rasterise an area whose grid would have more cells (default
            ``$HALTNAV_MAX_GRID_CELLS`` or 4,000,000, 200 m x 200 m at 0.1 m; the largest area of
            the real maps needs 640,000). Not part of the cost cache key: it changes no result.
    """

    resolution: float = 0.1
    robot_radius: float = 0.2
    door_disc_m: float = 0.4
    match_tol_m: float = 0.3
    match_angle_deg: float = 30.0
    max_snap_m: float = 1.0
    margin_cells: int = 4
    max_cells: int = field(default_factory=_default_max_cells)

    def __post_init__(self) -> None:
        if not (self.resolution > 0 and math.isfinite(self.resolution)):
            raise UserError(
                f"resolution must be a positive number of metres, not {self.resolution}"
            )
        if not (self.robot_radius >= 0 and math.isfinite(self.robot_radius)):
            raise UserError(f"robot_radius must be >= 0 metres, not {self.robot_radius}")
        if not (isinstance(self.max_cells, int) and self.max_cells > 0):
            raise UserError(f"max_cells must be a positive integer, not {self.max_cells!r}")


@dataclass(frozen=True)
class DoorAnchor:
    """Where a passage meets an area's grid.

    Attributes:
        passage_id: The passage.
        point: The passage midpoint in metres.
        cell: The grid cell of the midpoint, or ``None`` when the passage is too far from the
            polygon to be attached (its costs then fall back to straight lines).
        matched: ``"ids"`` (adjacent polygon vertices), ``"geometry"`` (boundary stretch found by
            projection) or ``"none"``.
    """

    passage_id: str
    point: Point
    cell: Cell | None
    matched: str


@dataclass(frozen=True, eq=False)
class AreaGrid:
    """An area's occupancy grid: ``free[row, col]`` is True where the robot centre may be.

    Attributes:
        area_id: The area rasterised.
        resolution: Cell size in metres.
        origin: World coordinates of the corner of cell ``(0, 0)``.
        free: Boolean array ``(rows, cols)`` after inflation and door reopening.
        inside: Boolean array of cells inside the polygon (before walls and inflation).
        doors: The area's passages by id.
    """

    area_id: str
    resolution: float
    origin: Point
    free: npt.NDArray[np.bool_]
    inside: npt.NDArray[np.bool_]
    doors: dict[str, DoorAnchor] = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)``."""
        return (int(self.free.shape[0]), int(self.free.shape[1]))

    def cell_of(self, x: float, y: float) -> Cell:
        """The cell containing a world point (may be outside the grid)."""
        ox, oy = self.origin
        return (cell_floor((y - oy) / self.resolution), cell_floor((x - ox) / self.resolution))

    def in_grid(self, cell: Cell) -> bool:
        """True when ``cell`` lies inside the array."""
        r, c = cell
        rows, cols = self.shape
        return 0 <= r < rows and 0 <= c < cols

    def centre(self, cell: Cell) -> Point:
        """World coordinates of a cell centre."""
        ox, oy = self.origin
        r, c = cell
        return (ox + (c + 0.5) * self.resolution, oy + (r + 0.5) * self.resolution)

    def nearest_free(self, x: float, y: float) -> Cell | None:
        """The free cell whose centre is closest to ``(x, y)``, or ``None`` if none is free."""
        cell = self.cell_of(x, y)
        if self.in_grid(cell) and self.free[cell]:
            return cell
        rows, cols = np.nonzero(self.free)
        if rows.size == 0:
            return None
        ox, oy = self.origin
        res = self.resolution
        d2 = (ox + (cols + 0.5) * res - x) ** 2 + (oy + (rows + 0.5) * res - y) ** 2
        k = int(np.argmin(d2))
        return (int(rows[k]), int(cols[k]))


# ---- geometry helpers -----------------------------------------------------------------------


def _seg_point_dist(p: Point, a: Point, b: Point) -> float:
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    n2 = dx * dx + dy * dy
    t = 0.0 if n2 == 0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / n2))
    return math.hypot(p[0] - (ax + t * dx), p[1] - (ay + t * dy))


def _closest_on_seg(p: Point, a: Point, b: Point) -> Point:
    dx, dy = b[0] - a[0], b[1] - a[1]
    n2 = dx * dx + dy * dy
    t = 0.0 if n2 == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / n2))
    return (a[0] + t * dx, a[1] + t * dy)


def _edges(area: Area) -> list[tuple[Point, Point]]:
    pts = area.polygon
    return [(pts[i], pts[(i + 1) % len(pts)]) for i in range(len(pts))]


def _open_intervals(
    area: Area, passage: Passage, params: GridParams
) -> tuple[dict[int, tuple[float, float]], str]:
    """Edge index -> open interval ``(t0, t1)`` along that edge for one passage."""
    ring = area.node_ids[:-1] if area.node_ids[:1] == area.node_ids[-1:] else area.node_ids
    n = len(area.polygon)
    a, b = passage.node_ids
    if len(ring) == n:
        for i in range(n):
            if {ring[i], ring[(i + 1) % n]} == {a, b}:
                return {i: (0.0, 1.0)}, "ids"
    (px, py), (qx, qy) = passage.segment
    pd = (qx - px, qy - py)
    plen = math.hypot(*pd)
    cos_tol = math.cos(math.radians(params.match_angle_deg))
    out: dict[int, tuple[float, float]] = {}
    for i, (e0, e1) in enumerate(_edges(area)):
        ex, ey = e1[0] - e0[0], e1[1] - e0[1]
        elen2 = ex * ex + ey * ey
        if elen2 < 1e-12 or plen < 1e-9:
            continue
        if abs(ex * pd[0] + ey * pd[1]) / (math.sqrt(elen2) * plen) < cos_tol:
            continue
        tp = ((px - e0[0]) * ex + (py - e0[1]) * ey) / elen2
        tq = ((qx - e0[0]) * ex + (qy - e0[1]) * ey) / elen2
        t0, t1 = max(0.0, min(tp, tq)), min(1.0, max(tp, tq))
        if (t1 - t0) * math.sqrt(elen2) < 1e-3:
            continue
        s0 = (e0[0] + t0 * ex, e0[1] + t0 * ey)
        s1 = (e0[0] + t1 * ex, e0[1] + t1 * ey)
        seg = passage.segment
        if (
            _seg_point_dist(s0, *seg) <= params.match_tol_m
            and _seg_point_dist(s1, *seg) <= params.match_tol_m
        ):
            out[i] = (t0, t1)
    return out, ("geometry" if out else "none")


def _merge(intervals: Iterable[tuple[float, float]]) -> list[tuple[float, float]]:
    merged: list[tuple[float, float]] = []
    for t0, t1 in sorted(intervals):
        if merged and t0 <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(merged[-1][1], t1))
        else:
            merged.append((t0, t1))
    return merged


def _lerp(a: Point, b: Point, t: float) -> Point:
    return (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))


# ---- rasterisation --------------------------------------------------------------------------


class _Canvas:
    """World-to-pixel conversion for cv2 drawing calls (pixel centres at integer coordinates)."""

    def __init__(self, origin: Point, res: float, shape: tuple[int, int]) -> None:
        self.ox, self.oy = origin
        self.res = res
        self.shape = shape

    def fixed(self, pts: Sequence[Point]) -> npt.NDArray[np.int32]:
        arr = np.asarray(pts, dtype=np.float64)
        px = ((arr[:, 0] - self.ox) / self.res - 0.5) * _SCALE
        py = ((arr[:, 1] - self.oy) / self.res - 0.5) * _SCALE
        return np.round(np.stack([px, py], axis=1)).astype(np.int32)

    def fixed1(self, p: Point) -> tuple[int, int]:
        """:meth:`fixed` of one point, in plain Python for the many two-point drawing calls.

        The same operations; ``round`` is half-to-even like ``np.round``.
        """
        return (
            round(((p[0] - self.ox) / self.res - 0.5) * _SCALE),
            round(((p[1] - self.oy) / self.res - 0.5) * _SCALE),
        )

    def blank(self) -> npt.NDArray[np.uint8]:
        return np.zeros(self.shape, dtype=np.uint8)

    def line(self, img: npt.NDArray[np.uint8], a: Point, b: Point, thickness: int = 1) -> None:
        cv2.line(img, self.fixed1(a), self.fixed1(b), 1, thickness, cv2.LINE_8, _SHIFT)

    def carve4(self, img: npt.NDArray[np.uint8], a: Point, b: Point) -> None:
        """Mark the cells a segment passes through, 4-connected.

        cv2's LINE_4 with sub-pixel endpoints can still step diagonally, which the
        no-corner-cutting rule makes impassable.
        """
        rows, cols = self.shape
        n = max(int(math.ceil(math.dist(a, b) / self.res * 4)), 1)
        prev: tuple[int, int] | None = None
        for k in range(n + 1):
            t = k / n
            x, y = a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])
            cell = (cell_floor((y - self.oy) / self.res), cell_floor((x - self.ox) / self.res))
            if prev is not None and cell[0] != prev[0] and cell[1] != prev[1]:
                self._set(img, (prev[0], cell[1]), rows, cols)
            self._set(img, cell, rows, cols)
            prev = cell

    @staticmethod
    def _set(img: npt.NDArray[np.uint8], cell: tuple[int, int], rows: int, cols: int) -> None:
        if 0 <= cell[0] < rows and 0 <= cell[1] < cols:
            img[cell] = 1

    def capsule(self, mask: npt.NDArray[np.bool_], a: Point, b: Point, radius: float) -> None:
        """Set the cells whose centre is closer than ``radius`` to segment ``ab``."""
        rows, cols = self.shape
        res = self.res
        c0 = max(math.floor((min(a[0], b[0]) - radius - self.ox) / res), 0)
        c1 = min(math.floor((max(a[0], b[0]) + radius - self.ox) / res) + 1, cols)
        r0 = max(math.floor((min(a[1], b[1]) - radius - self.oy) / res), 0)
        r1 = min(math.floor((max(a[1], b[1]) + radius - self.oy) / res) + 1, rows)
        if c0 >= c1 or r0 >= r1:
            return
        xs = self.ox + (np.arange(c0, c1) + 0.5) * res - a[0]
        ys = self.oy + (np.arange(r0, r1) + 0.5) * res - a[1]
        dx, dy = b[0] - a[0], b[1] - a[1]
        n2 = dx * dx + dy * dy
        px, py = xs[None, :], ys[:, None]
        # minimum(maximum()) is np.clip's result for finite values, with less call overhead.
        t = (
            np.minimum(np.maximum((px * dx + py * dy) / n2, 0.0), 1.0)
            if n2 > 0
            else np.zeros((1, 1))
        )
        d2 = (px - t * dx) ** 2 + (py - t * dy) ** 2
        mask[r0:r1, c0:c1] |= d2 < radius * radius

    def disc(self, img: npt.NDArray[np.uint8], c: Point, radius_m: float) -> None:
        r = max(int(round(radius_m / self.res * _SCALE)), 1)
        cv2.circle(img, self.fixed1(c), r, 1, -1, cv2.LINE_8, _SHIFT)


def _snap_target(
    mid: Point, stretches: list[tuple[Point, Point]], area: Area
) -> tuple[Point, float]:
    """The point a door connector runs to, and its distance from the midpoint."""
    cands = stretches or _edges(area)
    best = min((_closest_on_seg(mid, a, b) for a, b in cands), key=lambda q: math.dist(q, mid))
    return best, math.dist(best, mid)


def grid_extent(
    xs: Sequence[float], ys: Sequence[float], params: GridParams
) -> tuple[Point, tuple[int, int]]:
    """Origin and ``(rows, cols)`` of the grid covering points ``xs, ys`` with its margin."""
    res = params.resolution
    margin = params.margin_cells + math.ceil(max(params.robot_radius, params.door_disc_m) / res)
    ox = math.floor(min(xs) / res) * res - margin * res
    oy = math.floor(min(ys) / res) * res - margin * res
    cols = int(math.ceil((max(xs) - ox) / res)) + margin + 1
    rows = int(math.ceil((max(ys) - oy) / res)) + margin + 1
    return (ox, oy), (rows, cols)


def rasterise_area(
    area: Area, passages: Sequence[Passage], params: GridParams | None = None
) -> AreaGrid:
    """Rasterise ``area`` with its ``passages`` opened as doors.

    Args:
        area: A leaf area (its polygon in metres).
        passages: The passages that touch the area.
        params: Rasterisation parameters (defaults: 0.1 m cells, 0.2 m robot radius).

    Returns:
        The area's grid; a passage too far from the polygon gets ``DoorAnchor.cell = None``.
        Door points are the passages' midpoints after snapping (:func:`snap_point`).

    Raises:
        MapError: The grid would have more than ``params.max_cells`` cells.
    """
    params = params or GridParams()
    res = params.resolution
    area = replace(area, polygon=tuple(snap_point(p) for p in area.polygon))
    passages = [
        replace(p, segment=(snap_point(p.segment[0]), snap_point(p.segment[1]))) for p in passages
    ]
    edges = _edges(area)

    intervals: dict[int, list[tuple[float, float]]] = {}
    stretch_pts: dict[str, list[tuple[Point, Point]]] = {}
    matched: dict[str, str] = {}
    for p in passages:
        ivs, how = _open_intervals(area, p, params)
        matched[p.id] = how
        stretch_pts[p.id] = [
            (_lerp(*edges[i], t0), _lerp(*edges[i], t1)) for i, (t0, t1) in ivs.items()
        ]
        for i, iv in ivs.items():
            intervals.setdefault(i, []).append(iv)
    attached: dict[str, bool] = {}
    xs = [x for x, _ in area.polygon]
    ys = [y for _, y in area.polygon]
    for p in passages:
        _, snap = _snap_target(p.midpoint, stretch_pts[p.id], area)
        ok = matched[p.id] != "none" or snap <= params.max_snap_m or area.contains(*p.midpoint)
        attached[p.id] = ok
        if ok:
            xs += [p.segment[0][0], p.segment[1][0]]
            ys += [p.segment[0][1], p.segment[1][1]]

    (ox, oy), (rows, cols) = grid_extent(xs, ys, params)
    if rows * cols > params.max_cells:
        raise MapError(
            f"area {area.label!r} spans {max(xs) - min(xs):.0f} m x {max(ys) - min(ys):.0f} m: "
            f"its planning grid would have {rows * cols:,} cells at {res} m, over the budget of "
            f"{params.max_cells:,}. Check its vertices (haltnav validate flags implausible "
            f"extents), or raise GridParams.max_cells / ${ENV_MAX_GRID_CELLS}",
            element_id=area.id,
            line=area.line,
        )
    cv = _Canvas((ox, oy), res, (rows, cols))

    inside = cv.blank()
    cv2.fillPoly(inside, [cv.fixed(area.polygon)], 1, cv2.LINE_8, _SHIFT)
    wall = cv.blank()
    walls: list[tuple[Point, Point]] = []
    for i, (e0, e1) in enumerate(edges):
        t = 0.0
        for t0, t1 in _merge(intervals.get(i, ())):
            if t0 > t:
                walls.append((_lerp(e0, e1, t), _lerp(e0, e1, t0)))
            t = max(t, t1)
        if t < 1.0:
            walls.append((_lerp(e0, e1, t), e1))
    for a, b in walls:
        cv.line(wall, a, b)
    base = (inside > 0) & (wall == 0)
    free = base.copy()
    if params.robot_radius > 0:
        # Exact inflation: a cell is blocked when its centre is closer than the radius to a wall
        # segment (a pixel distance transform would be off by up to half a cell).
        blocked = np.zeros_like(free)
        for a, b in walls:
            cv.capsule(blocked, a, b, params.robot_radius)
        free &= ~blocked

    doors: dict[str, DoorAnchor] = {}
    reach = params.robot_radius + res
    thick = 2 * math.ceil(reach / res) + 1
    for p in passages:
        mid = p.midpoint
        if not attached[p.id]:
            doors[p.id] = DoorAnchor(p.id, mid, None, "none")
            continue
        zone = cv.blank()
        for a, b in stretch_pts[p.id]:
            cv.line(zone, a, b, thickness=thick)
        carved = cv.blank()
        target, _ = _snap_target(mid, stretch_pts[p.id], area)
        # 4-connected: a diagonal step needs both orthogonal neighbours free.
        cv.carve4(carved, mid, target)
        cv.carve4(carved, *p.segment)
        disc = cv.blank()
        cv.disc(disc, mid, max(params.door_disc_m, reach))
        cv.disc(zone, target, reach)
        carve = carved > 0
        free |= ((zone > 0) & base) | carve | ((disc > 0) & (base | carve))
        cell = (cell_floor((mid[1] - oy) / res), cell_floor((mid[0] - ox) / res))
        free[cell] = True
        doors[p.id] = DoorAnchor(p.id, mid, cell, matched[p.id])
    return AreaGrid(area.id, res, (ox, oy), free, inside > 0, doors)
