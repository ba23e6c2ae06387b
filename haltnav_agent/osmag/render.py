"""Drawing one level of an osmAG map to PNG with OpenCV, optionally with a route over it.

Areas are filled by type (rooms, corridors, stairs, elevators; structures as outlines), passages
are coloured segments (closed ones red with an X, links between floors purple), and a route
polyline, a driven path, start/goal markers, a legend, a scale bar and a title go on top. The
overlays are plain arguments so that demos can redraw a frame as the belief changes.

Area names are laid out greedily, larger areas first (:func:`label_layout`): each goes at its
polygon's pole of inaccessibility (the inner point farthest from its edges, so a ring-shaped
corridor is labelled on the ring, not in its courtyard), shrunk until it fits the polygon and
clears the labels and floor-link markers already placed, and is left out where no size does.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
import shapely
from shapely.geometry import Polygon, box
from shapely.ops import polylabel

from haltnav_agent.errors import UserError
from haltnav_agent.osmag.classify import is_corridor
from haltnav_agent.osmag.model import Area, OsmAGMap, Passage
from haltnav_agent.outputs import write_image

__all__ = ["LabelBox", "PathPoint", "label_layout", "pick_level", "render_image", "render_map"]

PathPoint = tuple[float, float] | tuple[float, float, str | None]

# Colours are BGR (OpenCV order).
_BG = (255, 255, 255)
_FILL = {
    "room": (214, 244, 255),
    "corridor": (255, 236, 214),
    "stairs": (130, 190, 255),
    "elevator": (255, 190, 215),
    "structure": (243, 243, 243),
}
_EDGE = (90, 90, 90)
_STRUCT_EDGE = (120, 120, 120)
_TEXT = (40, 40, 40)
_PASSAGE = (40, 160, 40)
_CLOSED = (30, 30, 220)
_VERTICAL = (170, 40, 150)
_ROUTE = (200, 90, 20)
_DRIVEN = (0, 140, 255)
_START = (40, 170, 40)
_GOAL = (40, 40, 210)
_HATCH = (60, 60, 230)

_FONT = cv2.FONT_HERSHEY_SIMPLEX
_SHIFT = 4  # sub-pixel bits for OpenCV drawing
_MARGIN = 30
_LEGEND_W = 190
_MAX_SIDE_PX = 12000
# Labels: smallest readable font scale, shrink step, share of the text box that must lie inside
# its area, and the gap (px) kept between two labels or a label and a floor-link marker.
_MIN_LABEL_SCALE = 0.22
_LABEL_SHRINK = 0.85
_LABEL_INSIDE = 0.7
_LABEL_GAP_PX = 2
_HALO_PX = 2


def pick_level(
    osm_map: OsmAGMap, level: str | None, path: Sequence[PathPoint] | None
) -> str | None:
    """The level to draw: the one asked for, else the route's start level, else the first level.

    Raises:
        UserError: ``level`` is not a level of the map.
    """
    if level is not None:
        if osm_map.levels and level not in osm_map.levels:
            raise UserError(
                f"level {level!r} is not in the map (levels: {', '.join(osm_map.levels)})"
            )
        return level
    for pt in path or ():
        if len(pt) > 2 and pt[2] is not None:
            return str(pt[2])
    return osm_map.levels[0] if osm_map.levels else None


def _ascii(text: str) -> str:
    # Hershey fonts have no CJK glyphs; keep the ASCII part (e.g. "#1" of a Chinese outline name).
    return "".join(c for c in text if 32 <= ord(c) < 127).strip()


def _category(area: Area) -> str:
    return "corridor" if is_corridor(area) else area.area_type


class _Canvas:
    """Metric-to-pixel transform over a bounding box, with y pointing north."""

    def __init__(self, bounds: tuple[float, float, float, float], scale: float, top: int) -> None:
        self.min_x, self.min_y, self.max_x, self.max_y = bounds
        self.s = scale
        self.top = top
        self.map_w = int(math.ceil((self.max_x - self.min_x) * scale)) + 2 * _MARGIN
        self.map_h = int(math.ceil((self.max_y - self.min_y) * scale)) + 2 * _MARGIN
        self.img = np.full((self.map_h + top, self.map_w + _LEGEND_W, 3), _BG, np.uint8)

    def px(self, x: float, y: float) -> tuple[int, int]:
        return (
            round(((x - self.min_x) * self.s + _MARGIN) * (1 << _SHIFT)),
            round(((self.max_y - y) * self.s + _MARGIN + self.top) * (1 << _SHIFT)),
        )

    def ipx(self, x: float, y: float) -> tuple[int, int]:
        u, v = self.px(x, y)
        return (u >> _SHIFT, v >> _SHIFT)

    def metres(self, u: float, v: float) -> tuple[float, float]:
        """The metric point at image pixel ``(u, v)`` (the inverse of :meth:`ipx`)."""
        return (
            (u - _MARGIN) / self.s + self.min_x,
            self.max_y - (v - _MARGIN - self.top) / self.s,
        )

    def poly(self, pts: Iterable[tuple[float, float]]) -> np.ndarray:
        return np.array([self.px(x, y) for x, y in pts], np.int32).reshape(-1, 1, 2)

    def line(
        self, a: tuple[float, float], b: tuple[float, float], color: tuple[int, int, int], w: int
    ) -> None:
        cv2.line(self.img, self.px(*a), self.px(*b), color, w, cv2.LINE_AA, _SHIFT)


def _level_bounds(
    areas: list[Area], extra: Sequence[Sequence[PathPoint]]
) -> tuple[float, float, float, float]:
    xs = [x for a in areas for x, _ in a.polygon] + [p[0] for path in extra for p in path]
    ys = [y for a in areas for _, y in a.polygon] + [p[1] for path in extra for p in path]
    if not xs:
        return (0.0, 0.0, 1.0, 1.0)
    return (min(xs), min(ys), max(max(xs), min(xs) + 1.0), max(max(ys), min(ys) + 1.0))


def _on_level(pt: PathPoint, level: str | None) -> bool:
    return len(pt) < 3 or pt[2] is None or level is None or str(pt[2]) == level


def _draw_areas(cv: _Canvas, areas: list[Area], blocked: set[str]) -> None:
    order = sorted(areas, key=lambda a: (a.area_type != "structure", -a.area_m2))
    for a in order:
        poly = cv.poly(a.polygon)
        if a.area_type == "structure":
            cv2.fillPoly(cv.img, [poly], _FILL["structure"], cv2.LINE_AA, _SHIFT)
        else:
            cv2.fillPoly(cv.img, [poly], _FILL[_category(a)], cv2.LINE_AA, _SHIFT)
    for a in order:
        poly = cv.poly(a.polygon)
        if a.area_type == "structure":
            cv2.polylines(cv.img, [poly], True, _STRUCT_EDGE, 2, cv2.LINE_AA, _SHIFT)
        else:
            cv2.polylines(cv.img, [poly], True, _EDGE, 1, cv2.LINE_AA, _SHIFT)
        if a.id in blocked:
            _hatch(cv, a)


def _hatch(cv: _Canvas, a: Area) -> None:
    mask = np.zeros(cv.img.shape[:2], np.uint8)
    cv2.fillPoly(mask, [cv.poly(a.polygon)], 255, cv2.LINE_8, _SHIFT)
    lines = np.zeros_like(cv.img)
    h, w = mask.shape
    for off in range(-h, w, 10):
        cv2.line(lines, (off, 0), (off + h, h), _HATCH, 2, cv2.LINE_AA)
    sel = mask > 0
    hatch = lines.any(axis=2) & sel
    cv.img[hatch] = lines[hatch]


@dataclass(frozen=True)
class LabelBox:
    """Where an area's name goes on a rendered level, or why it is left out.

    Attributes:
        area_id: The area.
        text: The name as drawn (its ASCII part).
        status: ``placed``; ``too_small`` (no readable size fits the polygon) or ``crowded``
            (every size that fits collides with a label or marker placed before it).
        scale: Font scale drawn at (0 when left out).
        box: ``(left, top, right, bottom)`` image pixels of the text with its halo (placed only).
        anchor: The inner point of the polygon the label is centred on (or just below or
            above, off a floor-link marker), in metres.
        org: The text's baseline origin in image pixels, as ``cv2.putText`` takes it (placed only).
    """

    area_id: str
    text: str
    status: Literal["placed", "too_small", "crowded"]
    scale: float = 0.0
    box: tuple[int, int, int, int] | None = None
    anchor: tuple[float, float] | None = None
    org: tuple[int, int] | None = None


def _footprint(a: Area) -> shapely.Geometry | None:
    poly = Polygon(a.polygon)
    if not poly.is_valid:
        poly = shapely.make_valid(poly)
    pieces = [g for g in getattr(poly, "geoms", [poly]) if isinstance(g, Polygon) and g.area > 0]
    return max(pieces, key=lambda g: g.area) if pieces else None


def _label_anchor(a: Area, fp: shapely.Geometry | None) -> tuple[float, float]:
    """The point a label is centred on: inside the polygon, as far from its edges as can be."""
    if fp is None:
        return a.centroid
    x0, y0, x1, y1 = fp.bounds
    # A fiftieth of the short side: close enough to the best point, cheap on long corridors.
    p = polylabel(fp, tolerance=max(min(x1 - x0, y1 - y0) / 50.0, 0.01))
    return (float(p.x), float(p.y))


def _overlaps(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _layout_labels(
    cv: _Canvas, areas: Sequence[Area], markers: Sequence[tuple[int, int]]
) -> list[LabelBox]:
    """Greedy label placement, larger areas first: each at the largest size that fits and clears."""
    taken = [(u - 9, v - 9, u + 9, v + 9) for u, v in markers]
    out: list[LabelBox] = []
    for a in sorted(areas, key=lambda x: (-x.area_m2, x.id)):
        text = _ascii(a.name or "")
        if not text or a.area_type == "structure":
            continue
        fp = _footprint(a)
        anchor = _label_anchor(a, fp)
        u, v = cv.ipx(*anchor)
        scale = min(0.45, max(0.25, cv.s / 40.0))
        fits_somewhere = False
        placed: LabelBox | None = None
        while scale >= _MIN_LABEL_SCALE and placed is None:
            (tw, th), base = cv2.getTextSize(text, _FONT, scale, 1)
            # Centred on the anchor, else just below or above it (off a floor-link marker).
            for dv in (0, th + 12, -(th + 12)):
                org = (u - tw // 2, v + dv + th // 2)
                rect = (
                    org[0] - _HALO_PX,
                    org[1] - th - _HALO_PX,
                    org[0] + tw + _HALO_PX,
                    org[1] + base + _HALO_PX,
                )
                if fp is not None and _inside_share(cv, fp, rect) < _LABEL_INSIDE:
                    continue
                fits_somewhere = True
                g = _LABEL_GAP_PX
                padded = (rect[0] - g, rect[1] - g, rect[2] + g, rect[3] + g)
                if not any(_overlaps(padded, t) for t in taken):
                    placed = LabelBox(a.id, text, "placed", scale, rect, anchor, org)
                    taken.append(rect)
                    break
            scale *= _LABEL_SHRINK
        if placed is None:
            placed = LabelBox(
                a.id, text, "crowded" if fits_somewhere else "too_small", 0.0, None, anchor
            )
        out.append(placed)
    return out


def _inside_share(cv: _Canvas, fp: shapely.Geometry, rect: tuple[int, int, int, int]) -> float:
    """Share of a pixel rectangle that lies inside the area's polygon."""
    x0, y1 = cv.metres(rect[0], rect[1])
    x1, y0 = cv.metres(rect[2], rect[3])
    r = box(x0, y0, x1, y1)
    return float(fp.intersection(r).area / r.area) if r.area > 0 else 0.0


def _draw_label(cv: _Canvas, lb: LabelBox) -> None:
    assert lb.org is not None
    # A white halo keeps names readable over passages and markers drawn underneath.
    cv2.putText(cv.img, lb.text, lb.org, _FONT, lb.scale, _BG, 3, cv2.LINE_AA)
    cv2.putText(cv.img, lb.text, lb.org, _FONT, lb.scale, _TEXT, 1, cv2.LINE_AA)


def _draw_passages(cv: _Canvas, osm_map: OsmAGMap, level: str | None, closed: set[str]) -> None:
    w = max(2, min(5, round(cv.s * 0.25)))
    for p in osm_map.passages.values():
        levels = {p.level, *(osm_map.areas[a].level for a in p.areas)}
        if level is not None and level not in levels:
            continue
        a, b = p.segment
        multi = len({osm_map.areas[x].level for x in p.areas}) > 1
        if p.id in closed or p.closed:
            cv.line(a, b, _CLOSED, w)
            _cross(cv, p, w)
        elif p.vertical or multi:
            cv.line(a, b, _VERTICAL, w)
            _diamond(cv, p.midpoint, _VERTICAL, max(4, w + 2))
        else:
            cv.line(a, b, _PASSAGE, w)


def _cross(cv: _Canvas, p: Passage, w: int) -> None:
    r = max(5.0, 0.6 * cv.s) / cv.s
    mx, my = p.midpoint
    cv.line((mx - r, my - r), (mx + r, my + r), _CLOSED, w)
    cv.line((mx - r, my + r), (mx + r, my - r), _CLOSED, w)


def _diamond(cv: _Canvas, xy: tuple[float, float], color: tuple[int, int, int], r: int) -> None:
    u, v = cv.ipx(*xy)
    pts = np.array([(u, v - r), (u + r, v), (u, v + r), (u - r, v)], np.int32)
    cv2.fillPoly(cv.img, [pts], color, cv2.LINE_AA)


def _draw_path(
    cv: _Canvas,
    path: Sequence[PathPoint],
    level: str | None,
    color: tuple[int, int, int],
    w: int,
    dashed: bool,
) -> None:
    for p, q in zip(path, path[1:], strict=False):
        if not (_on_level(p, level) and _on_level(q, level)):
            continue
        if not dashed:
            cv.line((p[0], p[1]), (q[0], q[1]), color, w)
            continue
        length = math.dist(p[:2], q[:2])
        dash = 6.0 / cv.s
        n = max(1, int(length / dash))
        for i in range(0, n, 2):
            t0, t1 = i / n, min(1.0, (i + 1) / n)
            a = (p[0] + (q[0] - p[0]) * t0, p[1] + (q[1] - p[1]) * t0)
            b = (p[0] + (q[0] - p[0]) * t1, p[1] + (q[1] - p[1]) * t1)
            cv.line(a, b, color, w)
    # Where the path changes floor, mark the point on this level.
    for p, q in zip(path, path[1:], strict=False):
        if _on_level(p, level) != _on_level(q, level):
            here = p if _on_level(p, level) else q
            _diamond(cv, (here[0], here[1]), _VERTICAL, 7)


def _marker(cv: _Canvas, xy: tuple[float, float], color: tuple[int, int, int], text: str) -> None:
    u, v = cv.ipx(*xy)
    cv2.circle(cv.img, (u, v), 9, (255, 255, 255), -1, cv2.LINE_AA)
    cv2.circle(cv.img, (u, v), 7, color, -1, cv2.LINE_AA)
    cv2.putText(cv.img, text, (u - 4, v + 4), _FONT, 0.4, (255, 255, 255), 1, cv2.LINE_AA)


def _legend(cv: _Canvas, entries: list[tuple[str, str, tuple[int, int, int]]]) -> None:
    x0 = cv.map_w + 5
    y = cv.top + _MARGIN
    cv2.putText(cv.img, "Legend", (x0, y), _FONT, 0.5, _TEXT, 1, cv2.LINE_AA)
    y += 12
    for kind, text, color in entries:
        y += 22
        if kind == "fill":
            cv2.rectangle(cv.img, (x0, y - 12), (x0 + 26, y + 2), color, -1)
            cv2.rectangle(cv.img, (x0, y - 12), (x0 + 26, y + 2), _EDGE, 1)
        elif kind == "dot":
            cv2.circle(cv.img, (x0 + 13, y - 5), 7, color, -1, cv2.LINE_AA)
        else:
            cv2.line(cv.img, (x0, y - 5), (x0 + 26, y - 5), color, 3, cv2.LINE_AA)
            if kind == "x":
                cv2.line(cv.img, (x0 + 8, y - 11), (x0 + 18, y + 1), color, 2, cv2.LINE_AA)
                cv2.line(cv.img, (x0 + 8, y + 1), (x0 + 18, y - 11), color, 2, cv2.LINE_AA)
        cv2.putText(cv.img, text, (x0 + 34, y), _FONT, 0.42, _TEXT, 1, cv2.LINE_AA)


def _scale_bar(cv: _Canvas) -> None:
    target = (cv.map_w - 2 * _MARGIN) / 5 / cv.s
    nice = max((n for n in (0.5, 1, 2, 5, 10, 20, 50, 100, 200, 500) if n <= target), default=0.5)
    length = int(round(nice * cv.s))
    x0, y0 = _MARGIN, cv.img.shape[0] - 12
    cv2.rectangle(cv.img, (x0, y0 - 6), (x0 + length, y0), _TEXT, -1)
    cv2.rectangle(cv.img, (x0 + length // 2, y0 - 5), (x0 + length - 1, y0 - 1), _BG, -1)
    label = f"{nice:g} m"
    cv2.putText(cv.img, label, (x0 + length + 6, y0), _FONT, 0.45, _TEXT, 1, cv2.LINE_AA)


def _frame(
    osm_map: OsmAGMap,
    level: str | None,
    route: Sequence[PathPoint],
    driven: Sequence[PathPoint],
    scale_px_per_m: float | None,
) -> tuple[str | None, list[Area], _Canvas]:
    """The level drawn, its areas and the canvas, as :func:`render_image` sets them up."""
    lvl = pick_level(osm_map, level, route or driven)
    areas = [a for a in osm_map.areas.values() if lvl is None or a.level in (lvl, None)]
    on_level = [[p for p in path if _on_level(p, lvl)] for path in (route, driven)]
    bounds = _level_bounds([a for a in areas if a.level is not None] or areas, on_level)
    span = max(bounds[2] - bounds[0], bounds[3] - bounds[1])
    scale = scale_px_per_m or min(80.0, max(3.0, 1600.0 / span))
    if span * scale > _MAX_SIDE_PX:
        raise UserError(f"scale {scale:g} px/m makes an image over {_MAX_SIDE_PX} px; lower it")
    return lvl, areas, _Canvas(bounds, scale, top=34)


def _link_markers(cv: _Canvas, osm_map: OsmAGMap, lvl: str | None) -> list[tuple[int, int]]:
    # The diamonds of floor links on this level: labels keep clear of them.
    return [
        cv.ipx(*p.midpoint)
        for p in osm_map.passages.values()
        if p.vertical and lvl in {osm_map.areas[x].level for x in p.areas}
    ]


def label_layout(
    osm_map: OsmAGMap,
    *,
    level: str | None = None,
    route_polyline: Sequence[PathPoint] | None = None,
    driven_path: Sequence[PathPoint] | None = None,
    scale_px_per_m: float | None = None,
) -> tuple[LabelBox, ...]:
    """Where :func:`render_image` puts each area name of a level, for the same arguments.

    Raises:
        UserError: Bad level or a too-large image.
    """
    route, driven = list(route_polyline or []), list(driven_path or [])
    lvl, areas, cv = _frame(osm_map, level, route, driven, scale_px_per_m)
    return tuple(_layout_labels(cv, areas, _link_markers(cv, osm_map, lvl)))


def render_image(
    osm_map: OsmAGMap,
    *,
    level: str | None = None,
    route_polyline: Sequence[PathPoint] | None = None,
    blocked_passages: Iterable[str] = (),
    blocked_areas: Iterable[str] = (),
    driven_path: Sequence[PathPoint] | None = None,
    title: str | None = None,
    scale_px_per_m: float | None = None,
    start: PathPoint | None = None,
    goal: PathPoint | None = None,
    labels: bool = True,
) -> np.ndarray:
    """Draw one level as a BGR image (see :func:`render_map` for the arguments)."""
    closed = set(blocked_passages)
    for pid in closed:
        osm_map.passage(pid)  # raises UnknownPassage naming it
    blocked = set(blocked_areas)
    for aid in blocked:
        osm_map.area(aid)
    route = list(route_polyline or [])
    driven = list(driven_path or [])
    lvl, areas, cv = _frame(osm_map, level, route, driven, scale_px_per_m)
    scale = cv.s
    _draw_areas(cv, areas, blocked)
    _draw_passages(cv, osm_map, lvl, closed)
    if labels:
        for lb in _layout_labels(cv, areas, _link_markers(cv, osm_map, lvl)):
            if lb.status == "placed":
                _draw_label(cv, lb)
    if route:
        _draw_path(cv, route, lvl, _ROUTE, max(2, min(4, round(scale * 0.3))), dashed=False)
    if driven:
        # On top of the route, thinner and dashed, so both stay visible where they coincide.
        _draw_path(cv, driven, lvl, _DRIVEN, 2, dashed=True)
    s = start or (route[0] if route else None)
    g = goal or (route[-1] if route else None)
    if s is not None and _on_level(s, lvl):
        _marker(cv, (s[0], s[1]), _START, "S")
    if g is not None and _on_level(g, lvl):
        _marker(cv, (g[0], g[1]), _GOAL, "G")
    heading = title or f"{Path(osm_map.source).name if osm_map.source else 'osmAG map'}"
    heading = _ascii(f"{heading} - level {lvl}" if lvl is not None else heading)
    cv2.putText(cv.img, heading, (_MARGIN, 24), _FONT, 0.6, _TEXT, 1, cv2.LINE_AA)
    entries = [
        ("fill", "room", _FILL["room"]),
        ("fill", "corridor", _FILL["corridor"]),
        ("fill", "stairs", _FILL["stairs"]),
        ("fill", "elevator", _FILL["elevator"]),
        ("fill", "structure", _FILL["structure"]),
        ("line", "passage", _PASSAGE),
        ("x", "closed passage", _CLOSED),
        ("line", "floor link", _VERTICAL),
    ]
    if route:
        entries.append(("line", "route", _ROUTE))
    if driven:
        entries.append(("line", "driven path", _DRIVEN))
    if s is not None or g is not None:
        entries += [("dot", "start", _START), ("dot", "goal", _GOAL)]
    if blocked:
        entries.append(("fill", "blocked area", _HATCH))
    _legend(cv, entries)
    _scale_bar(cv)
    return cv.img


def render_map(
    osm_map: OsmAGMap,
    path: str | Path,
    *,
    level: str | None = None,
    route_polyline: Sequence[PathPoint] | None = None,
    blocked_passages: Iterable[str] = (),
    blocked_areas: Iterable[str] = (),
    driven_path: Sequence[PathPoint] | None = None,
    title: str | None = None,
    scale_px_per_m: float | None = None,
    start: PathPoint | None = None,
    goal: PathPoint | None = None,
    labels: bool = True,
) -> Path:
    """Draw one level of ``osm_map`` to an image file (PNG by the suffix) and return its path.

    Args:
        osm_map: The map.
        path: Output file; missing folders are made.
        level: The level to draw; default: the route's start level, else the lowest level.
        route_polyline: ``(x, y[, level])`` points of a planned route; start/goal markers go on
            its ends unless ``start``/``goal`` are given.
        blocked_passages: Passage ids drawn closed (red with an X), besides those closed in the map.
        blocked_areas: Area ids drawn hatched.
        driven_path: ``(x, y[, level])`` points actually driven, drawn dashed.
        title: Heading text (default: the map file name).
        scale_px_per_m: Pixels per metre (default: fit the level into about 1600 px).
        start: Start marker position, if not the route's first point.
        goal: Goal marker position, if not the route's last point.
        labels: Write area names.

    Raises:
        UnknownPassage: A blocked passage id is not in the map.
        UnknownArea: A blocked area id is not in the map.
        UserError: Bad level, a too-large image, or no image format for the suffix.
        OutputError: The file cannot be written.
    """
    img = render_image(
        osm_map,
        level=level,
        route_polyline=route_polyline,
        blocked_passages=blocked_passages,
        blocked_areas=blocked_areas,
        driven_path=driven_path,
        title=title,
        scale_px_per_m=scale_px_per_m,
        start=start,
        goal=goal,
        labels=labels,
    )
    out = Path(path)
    write_image(out, img)
    return out
