"""Static geometry of each level: walls with door openings, door frames, floors.

Walls stand on every boundary edge of the areas that enclose space (leaf areas, plus rooms,
stairs and elevators that happen to have children), except where a passage opens it. Real files
do not always put a passage's two nodes on adjacent polygon vertices (osmag.md §9), so openings
are found geometrically: a passage opens the boundary stretch between the points nearest to its
two ends when both ends lie within ``tol`` of that boundary (1 m for the passage's own areas,
0.3 m for any other area there), taking the shorter way round. A wall two areas share is kept
once, with each face coloured by the area it faces.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from haltnav_agent.executor.sim.palette import (
    DOOR_FRAME,
    SURFACE_KINDS,
    MaterialTable,
    SurfaceKind,
    area_material,
    surface_kind,
)
from haltnav_agent.osmag.model import Area, OsmAGMap, Passage

__all__ = ["Floor", "LevelGeometry", "Opening", "build_levels", "level_keys", "wall_areas"]

Level = str | None

_POST_W = 0.05
_FRAMED_MAX_WIDTH = 2.5
_OPEN_KINDS = frozenset({"corridor", "structure"})


@dataclass(frozen=True)
class Floor:
    """A floor region: one area's polygon on its level."""

    area_id: str
    polygon: npt.NDArray[np.float64]
    kind: SurfaceKind

    @property
    def kind_index(self) -> int:
        """Index of :attr:`kind` in ``SURFACE_KINDS``."""
        return SURFACE_KINDS.index(self.kind)


@dataclass(frozen=True)
class Opening:
    """A passage opened in this level's walls.

    Attributes:
        passage_id: The passage.
        framed: True for doors (a frame and a head above ``door_height``), False for open
            boundaries between corridors or wide openings.
        door_height: Height of the clear opening.
    """

    passage_id: str
    framed: bool
    door_height: float


@dataclass(frozen=True, eq=False)
class LevelGeometry:
    """The static primitives of one level.

    Attributes:
        level: The level key.
        ceiling: Ceiling height in metres (the tallest area of the level).
        segs: ``(n, 4)`` segments ``ax, ay, bx, by``.
        seg_z: ``(n, 2)`` bottom and top height.
        mat_left: Material id seen from the left of ``a -> b``.
        mat_right: Material id seen from the right.
        full: True where the segment reaches the ceiling (walls, frame posts); False for the
            heads above doors.
        floors: The floor regions.
        openings: Passages opened on this level, by passage id.
        bounds: ``(min_x, min_y, max_x, max_y)`` of the level's areas.
    """

    level: Level
    ceiling: float
    segs: npt.NDArray[np.float64]
    seg_z: npt.NDArray[np.float64]
    mat_left: npt.NDArray[np.int32]
    mat_right: npt.NDArray[np.int32]
    full: npt.NDArray[np.bool_]
    floors: tuple[Floor, ...]
    openings: Mapping[str, Opening]
    bounds: tuple[float, float, float, float]


def level_keys(m: OsmAGMap) -> tuple[Level, ...]:
    """The world's levels: the map's levels, or ``(None,)`` for a map without level tags."""
    return m.levels if m.levels else (None,)


def wall_areas(m: OsmAGMap, level: Level) -> list[Area]:
    """Areas that enclose space on ``level``: leaves, and non-structures with children."""
    leaves = set(m.leaf_ids)
    single = not m.levels
    return [
        a
        for a in m.areas.values()
        if (a.id in leaves or a.area_type != "structure")
        and (single or a.level == level)
        and len(a.polygon) >= 3
    ]


def _height(a: Area) -> float | None:
    try:
        h = float(a.tags.get("height", ""))
    except ValueError:
        return None
    return h if math.isfinite(h) and 1.8 <= h <= 20.0 else None


def _ring(a: Area) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    pts = np.asarray(a.polygon, np.float64)
    nxt = np.roll(pts, -1, axis=0)
    lengths = np.hypot(*(nxt - pts).T)
    return pts, np.concatenate([[0.0], np.cumsum(lengths)])


def _nearest_on_ring(
    pts: npt.NDArray[np.float64], cum: npt.NDArray[np.float64], p: tuple[float, float]
) -> tuple[float, float]:
    """``(distance, arc position)`` of the ring point nearest to ``p``."""
    a = pts
    e = np.roll(pts, -1, axis=0) - pts
    ll = np.maximum((e * e).sum(axis=1), 1e-18)
    t = np.clip(((p[0] - a[:, 0]) * e[:, 0] + (p[1] - a[:, 1]) * e[:, 1]) / ll, 0.0, 1.0)
    q = a + t[:, None] * e
    d = np.hypot(q[:, 0] - p[0], q[:, 1] - p[1])
    i = int(np.argmin(d))
    return float(d[i]), float(cum[i] + t[i] * (cum[i + 1] - cum[i]))


def _arc_opening(
    pts: npt.NDArray[np.float64],
    cum: npt.NDArray[np.float64],
    p: Passage,
    tol: float,
) -> list[tuple[float, float]] | None:
    """Arc intervals of the ring that ``p`` opens, or ``None`` when it is not on this ring."""
    (d0, s0), (d1, s1) = (_nearest_on_ring(pts, cum, q) for q in p.segment)
    if d0 > tol or d1 > tol:
        return None
    perimeter = float(cum[-1])
    lo, hi = min(s0, s1), max(s0, s1)
    inner = hi - lo
    limit = 1.5 * p.width + 0.5
    if inner <= perimeter - inner:
        return [(lo, hi)] if inner <= limit else None
    if perimeter - inner > limit:
        return None
    return [(hi, perimeter), (0.0, lo)]


def _subtract(lo: float, hi: float, holes: list[tuple[float, float]]) -> list[tuple[float, float]]:
    pieces = [(lo, hi)]
    for h0, h1 in holes:
        nxt = []
        for a, b in pieces:
            if h1 <= a or h0 >= b:
                nxt.append((a, b))
                continue
            if h0 > a:
                nxt.append((a, h0))
            if h1 < b:
                nxt.append((h1, b))
        pieces = nxt
    return [(a, b) for a, b in pieces if b - a > 0.01]


@dataclass
class _Piece:
    ax: float
    ay: float
    bx: float
    by: float
    mat_inside: int
    inside_left: bool


def _area_pieces(
    a: Area,
    passages: list[Passage],
    table: MaterialTable,
    opened: set[str],
) -> list[_Piece]:
    pts, cum = _ring(a)
    min_x, min_y, max_x, max_y = a.bounds
    holes: list[tuple[float, float]] = []
    for p in passages:
        own = a.id in p.areas
        tol = 1.0 if own else 0.3
        (x0, y0), (x1, y1) = p.segment
        if (
            min(x0, x1) > max_x + tol
            or max(x0, x1) < min_x - tol
            or min(y0, y1) > max_y + tol
            or max(y0, y1) < min_y - tol
        ):
            continue
        arcs = _arc_opening(pts, cum, p, tol)
        if arcs is not None:
            holes.extend(arcs)
            opened.add(p.id)
    signed = 0.0
    n = len(pts)
    for i in range(n):
        x0, y0 = pts[i]
        x1, y1 = pts[(i + 1) % n]
        signed += x0 * y1 - x1 * y0
    inside_left = signed > 0.0
    mat = table.add(area_material(a))
    out: list[_Piece] = []
    for i in range(n):
        s0, s1 = float(cum[i]), float(cum[i + 1])
        if s1 - s0 < 1e-9:
            continue
        ax, ay = pts[i]
        bx, by = pts[(i + 1) % n]
        for u0, u1 in _subtract(s0, s1, holes):
            f0, f1 = (u0 - s0) / (s1 - s0), (u1 - s0) / (s1 - s0)
            out.append(
                _Piece(
                    ax + f0 * (bx - ax),
                    ay + f0 * (by - ay),
                    ax + f1 * (bx - ax),
                    ay + f1 * (by - ay),
                    mat,
                    inside_left,
                )
            )
    return out


def _cluster(values: list[float], tol: float) -> list[list[int]]:
    order = sorted(range(len(values)), key=values.__getitem__)
    groups: list[list[int]] = []
    last = -math.inf
    for i in order:
        if values[i] - last > tol:
            groups.append([])
        groups[-1].append(i)
        last = values[i]
    return groups


def _merge(
    pieces: list[_Piece], exterior: int
) -> list[tuple[float, float, float, float, int, int]]:
    """Collinear overlapping pieces become one wall per stretch, with a material per face."""
    thetas = []
    for p in pieces:
        th = math.atan2(p.by - p.ay, p.bx - p.ax) % math.pi
        thetas.append(th - math.pi if th > math.pi - 0.01 else th)
    out = []
    for group in _cluster(thetas, math.radians(0.2)):
        th = sum(thetas[i] for i in group) / len(group)
        dx, dy = math.cos(th), math.sin(th)
        nx, ny = -dy, dx
        rhos = [nx * pieces[i].ax + ny * pieces[i].ay for i in group]
        for sub in _cluster(rhos, 0.03):
            idx = [group[k] for k in sub]
            rho = sum(rhos[k] for k in sub) / len(sub)
            spans = []
            for i in idx:
                p = pieces[i]
                s0, s1 = dx * p.ax + dy * p.ay, dx * p.bx + dy * p.by
                along = (p.bx - p.ax) * dx + (p.by - p.ay) * dy > 0.0
                left = p.inside_left == along
                spans.append((min(s0, s1), max(s0, s1), p.mat_inside, left))
            cuts = sorted({round(s, 3) for s0, s1, _, _ in spans for s in (s0, s1)})
            run: list[float] | None = None
            run_mats: tuple[int, int] | None = None
            for c0, c1 in zip(cuts, cuts[1:], strict=False):
                cover = [s for s in spans if s[0] <= c0 + 0.005 and s[1] >= c1 - 0.005]
                mats = None
                if cover and c1 - c0 > 0.005:
                    ml = next((m for _, _, m, lf in cover if lf), exterior)
                    mr = next((m for _, _, m, lf in cover if not lf), exterior)
                    mats = (ml, mr)
                if run is not None and run_mats == mats and abs(run[1] - c0) < 1e-9:
                    run[1] = c1
                    continue
                if run is not None and run_mats is not None:
                    out.append((run[0], run[1], rho, th, *run_mats))
                run, run_mats = ([c0, c1], mats) if mats is not None else (None, None)
            if run is not None and run_mats is not None:
                out.append((run[0], run[1], rho, th, *run_mats))
    segs = []
    for s0, s1, rho, th, ml, mr in out:
        dx, dy = math.cos(th), math.sin(th)
        px, py = -dy * rho, dx * rho
        segs.append((px + s0 * dx, py + s0 * dy, px + s1 * dx, py + s1 * dy, ml, mr))
    return segs


def _side_areas(m: OsmAGMap, p: Passage) -> tuple[Area | None, Area | None]:
    """The passage's areas as ``(left, right)`` of its ``a -> b`` direction."""
    (x0, y0), (x1, y1) = p.segment
    w = max(p.width, 1e-9)
    nx, ny = -(y1 - y0) / w, (x1 - x0) / w
    mx, my = p.midpoint
    a, b = (m.areas.get(i) for i in p.areas)
    for off in (0.2, 0.5, 1.0):
        if a is not None and a.contains(mx + off * nx, my + off * ny):
            return a, b
        if b is not None and b.contains(mx + off * nx, my + off * ny):
            return b, a
    return a, b


def _frames(
    m: OsmAGMap, p: Passage, table: MaterialTable, ceiling: float, door_h: float
) -> list[tuple[tuple[float, float, float, float], tuple[float, float], int, int, bool]]:
    (x0, y0), (x1, y1) = p.segment
    w = p.width
    ux, uy = (x1 - x0) / w, (y1 - y0) / w
    post = table.add(DOOR_FRAME)
    left, right = _side_areas(m, p)
    head_l = table.add(area_material(left, lintel_at=door_h))
    head_r = table.add(area_material(right, lintel_at=door_h))
    return [
        ((x0, y0, x0 + _POST_W * ux, y0 + _POST_W * uy), (0.0, ceiling), post, post, True),
        ((x1 - _POST_W * ux, y1 - _POST_W * uy, x1, y1), (0.0, ceiling), post, post, True),
        ((x0, y0, x1, y1), (door_h, ceiling), head_l, head_r, False),
    ]


def is_framed(m: OsmAGMap, p: Passage) -> bool:
    """Doors get frames; open boundaries between corridors or structures, and wide ones, not."""
    kinds = {surface_kind(m.areas[i]) for i in p.areas if i in m.areas}
    # A degenerate door (a point, as a file written without its level tags gives) has no
    # room for two posts; framing it would divide by its zero width.
    fits = 2 * _POST_W < p.width <= _FRAMED_MAX_WIDTH
    return fits and not kinds <= _OPEN_KINDS


def build_levels(
    m: OsmAGMap,
    table: MaterialTable,
    *,
    door_height: float = 2.1,
    default_height: float = 3.0,
) -> dict[Level, LevelGeometry]:
    """Build every level's walls, frames and floors."""
    out: dict[Level, LevelGeometry] = {}
    exterior = table.add(area_material(None))
    for level in level_keys(m):
        areas = wall_areas(m, level)
        heights = [h for h in (_height(a) for a in areas) if h is not None]
        ceiling = max(heights) if heights else default_height
        door_h = min(door_height, ceiling - 0.3)
        ids = {a.id for a in areas}
        passages = [
            p
            for p in m.passages.values()
            if not p.vertical
            and (p.level == level or any(i in ids for i in p.areas) or not m.levels)
        ]
        opened: set[str] = set()
        pieces: list[_Piece] = []
        for a in areas:
            pieces.extend(_area_pieces(a, passages, table, opened))
        rows: list[tuple[tuple[float, float, float, float], tuple[float, float], int, int, bool]]
        rows = [
            ((s[0], s[1], s[2], s[3]), (0.0, ceiling), s[4], s[5], True)
            for s in _merge(pieces, exterior)
        ]
        openings: dict[str, Opening] = {}
        for p in passages:
            if p.id not in opened:
                continue
            framed = is_framed(m, p)
            openings[p.id] = Opening(p.id, framed, door_h if framed else ceiling)
            if framed:
                rows.extend(_frames(m, p, table, ceiling, door_h))
        n = len(rows)
        segs = np.array([r[0] for r in rows], np.float64).reshape(n, 4)
        xs = [x for a in areas for x, _ in a.polygon] or [0.0]
        ys = [y for a in areas for _, y in a.polygon] or [0.0]
        floors = tuple(
            Floor(a.id, np.asarray(a.polygon, np.float64), surface_kind(a))
            for a in sorted(areas, key=lambda a: -a.area_m2)
        )
        out[level] = LevelGeometry(
            level=level,
            ceiling=ceiling,
            segs=segs,
            seg_z=np.array([r[1] for r in rows], np.float64).reshape(n, 2),
            mat_left=np.array([r[2] for r in rows], np.int32),
            mat_right=np.array([r[3] for r in rows], np.int32),
            full=np.array([r[4] for r in rows], bool),
            floors=floors,
            openings=openings,
            bounds=(min(xs), min(ys), max(xs), max(ys)),
        )
    return out
