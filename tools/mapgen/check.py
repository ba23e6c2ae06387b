"""Physical-consistency checks on a built map, run before anything is written.

These hold independently of the parser: closed simple polygons, no overlaps, the floor structure
covered exactly by its rooms, T-junctions split on both sides, doors that are an edge of both
areas and wide enough, corridor widths, object lists, one connected passage graph.
"""

from __future__ import annotations

import networkx as nx
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union

from .geometry import BuiltMap, MapGenError

__all__ = ["check", "cycle_rank"]

MIN_DOOR = 0.9
CORRIDOR_WIDTH = (1.8, 2.5)
OBJECTS_PER_ROOM = (2, 5)
TOL = 1e-6


def _edges(ring: tuple[tuple[float, float], ...]) -> set[frozenset[tuple[float, float]]]:
    return {frozenset((ring[i], ring[(i + 1) % len(ring)])) for i in range(len(ring))}


def _corridor_width_ok(pg: Polygon) -> bool:
    lo, hi = CORRIDOR_WIDTH
    # Shrinking by half the minimum width must leave one piece; by half the maximum, nothing.
    inner = pg.buffer(-(lo / 2 - 1e-3), join_style="mitre")
    gone = pg.buffer(-(hi / 2 + 1e-3), join_style="mitre")
    return isinstance(inner, Polygon) and not inner.is_empty and gone.is_empty


def cycle_rank(m: BuiltMap) -> int:
    """Independent loops of the area multigraph (edges - nodes + components)."""
    g = nx.MultiGraph()
    g.add_nodes_from(a.key for a in m.areas if a.parent is not None)
    g.add_edges_from((p.a, p.b) for p in m.passages)
    return int(g.number_of_edges() - g.number_of_nodes() + nx.number_connected_components(g))


def check(m: BuiltMap, *, objects: bool = True) -> None:
    """Raise :class:`MapGenError` naming the first inconsistency of ``m``.

    ``objects=False`` is for maps without object tags (the descriptive grounding maps).
    """
    shapes = {a.key: Polygon(a.ring) for a in m.areas}
    rings = {a.key: a for a in m.areas}
    all_pts = {(a.key[0], p) for a in m.areas for p in a.ring}
    for a in m.areas:
        pg = shapes[a.key]
        where = f"{m.name}: area {a.spec.name!r} (level {a.key[0]})"
        if not pg.is_valid or len(set(a.ring)) != len(a.ring):
            raise MapGenError(f"{where}: polygon is not simple")
        for lvl, q in all_pts:
            if lvl == a.key[0] and q not in a.ring and pg.exterior.distance(Point(q)) < TOL:
                raise MapGenError(f"{where}: vertex {q} of a neighbour lies on an edge, unsplit")
        if a.parent is None:
            continue
        lo, hi = OBJECTS_PER_ROOM
        if objects and not lo <= len(a.spec.objects) <= hi:
            raise MapGenError(f"{where}: {len(a.spec.objects)} objects, want {lo}-{hi}")
        if a.spec.corridor and not _corridor_width_ok(pg):
            raise MapGenError(f"{where}: corridor width outside {CORRIDOR_WIDTH} m")
    for level in dict.fromkeys(k[0] for k in shapes):
        rooms = [shapes[a.key] for a in m.areas if a.key[0] == level and a.parent is not None]
        struct = [shapes[a.key] for a in m.areas if a.key[0] == level and a.parent is None]
        total = sum(r.area for r in rooms)
        union = unary_union(rooms)
        if abs(union.area - total) > TOL or len(struct) != 1:
            raise MapGenError(f"{m.name}: level {level}: areas overlap ({total} vs {union.area})")
        if struct[0].symmetric_difference(union).area > TOL:
            raise MapGenError(f"{m.name}: level {level}: structure does not match its rooms")
    for p in m.passages:
        where = f"{m.name}: passage {p.name!r}"
        if p.vertical:
            for k in (p.a, p.b):
                if not shapes[k].contains(Point(p.segment[0])):
                    raise MapGenError(f"{where}: vertical link node outside {k}")
            continue
        seg = LineString(p.segment)
        if seg.length < MIN_DOOR - TOL:
            raise MapGenError(f"{where}: {seg.length:.2f} m wide, want >= {MIN_DOOR}")
        for k in (p.a, p.b):
            if frozenset(p.segment) not in _edges(rings[k].ring):
                raise MapGenError(f"{where}: not an edge of {k}")
            if shapes[k].exterior.distance(seg.interpolate(0.5, normalized=True)) > TOL:
                raise MapGenError(f"{where}: off the boundary of {k}")
    g = nx.MultiGraph()
    g.add_nodes_from(a.key for a in m.areas if a.parent is not None)
    g.add_edges_from((p.a, p.b) for p in m.passages)
    if not nx.is_connected(g):
        parts = sorted(sorted(c) for c in nx.connected_components(g))
        raise MapGenError(f"{m.name}: passage graph is not connected: {parts}")
