"""The osmAG map model: areas (polygons), passages (door segments), levels and hierarchy.

Coordinates are local metres about the map's root node: x east, y north. ``level`` is kept as the
string the file uses (files disagree on the base level), and :attr:`OsmAGMap.levels` orders them.
The model is immutable; belief updates (closed passages, blocked areas) live in the planner.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

from haltnav_agent.errors import AmbiguousArea, UnknownArea, UnknownPassage

__all__ = [
    "AREA_TYPES",
    "Area",
    "AreaType",
    "Diagnostic",
    "DuplicateArea",
    "MapObject",
    "Node",
    "OsmAGMap",
    "Passage",
    "Point",
    "level_sort_key",
]

AreaType = Literal["room", "structure", "stairs", "elevator"]
AREA_TYPES: tuple[AreaType, ...] = ("room", "structure", "stairs", "elevator")

Point = tuple[float, float]

OBJECTS_TAG = "haltnav:objects"
OBJECT_TAG = "haltnav:object"
OBJECT_CLASS_TAG = "haltnav:object_class"


def level_sort_key(level: str | None) -> tuple[int, float, str]:
    """Order levels numerically where they are numbers, else by text; ``None`` last."""
    if level is None:
        return (2, 0.0, "")
    try:
        return (0, float(level), level)
    except ValueError:
        return (1, 0.0, level)


@dataclass(frozen=True)
class Diagnostic:
    """One problem found while reading a map.

    Attributes:
        kind: A stable machine-readable kind, e.g. ``"dangling_reference"``.
        element_id: The OSM element concerned.
        message: What is wrong, for people.
        severity: ``"error"`` makes the element unusable; ``"warning"`` keeps it.
        line: The 1-based source line of the element, if known.
        value: The offending value (a reference, a tag value), if any.
    """

    kind: str
    element_id: str
    message: str
    severity: Literal["error", "warning"] = "warning"
    line: int | None = None
    value: str | None = None

    def __str__(self) -> str:
        where = f"line {self.line}: " if self.line is not None else ""
        return f"{self.severity}: {where}{self.kind} ({self.element_id}): {self.message}"


@dataclass(frozen=True)
class Node:
    """An OSM node in local metres.

    Attributes:
        id: The OSM id as written in the file (JOSM ids are negative).
        x: Metres east of the root node.
        y: Metres north of the root node.
        lat: WGS84 latitude as read.
        lon: WGS84 longitude as read.
        tags: The node's tags.
        attrs: Extra XML attributes kept for writing back (``action``, ``visible``, ``root`` ...).
        line: Source line.
    """

    id: str
    x: float
    y: float
    lat: float
    lon: float
    tags: Mapping[str, str] = field(default_factory=dict)
    attrs: Mapping[str, str] = field(default_factory=dict)
    line: int | None = None


@dataclass(frozen=True)
class Area:
    """A room, corridor, stairwell, elevator or structure polygon.

    Attributes:
        id: The way id.
        name: The ``name`` tag, if any.
        level: The ``level`` tag as a string, if any.
        area_type: The classified type (name-based where the file does not say).
        polygon: Vertices in metres, without repeating the first one at the end.
        node_ids: The way's node ids, closing node included (as in the file).
        parent: The resolved parent area id, if any.
        tags: All tags of the way, unknown ones included.
        attrs: Extra XML attributes of the way.
        line: Source line.
        located: Names of the object nodes (:class:`MapObject`) inside the area, in file order.
    """

    id: str
    name: str | None
    level: str | None
    area_type: AreaType
    polygon: tuple[Point, ...]
    node_ids: tuple[str, ...]
    parent: str | None = None
    tags: Mapping[str, str] = field(default_factory=dict)
    attrs: Mapping[str, str] = field(default_factory=dict)
    line: int | None = None
    located: tuple[str, ...] = ()

    @property
    def label(self) -> str:
        """The name if the area has one, else its id."""
        return self.name or self.id

    @property
    def tagged_objects(self) -> tuple[str, ...]:
        """Object names from the area's ``haltnav:objects`` tag (``;``-separated), no positions."""
        raw = self.tags.get(OBJECTS_TAG, "")
        return tuple(o.strip() for o in raw.split(";") if o.strip())

    @property
    def objects(self) -> tuple[str, ...]:
        """Object names in this area: its object nodes, then the tag's names (each once)."""
        return tuple(dict.fromkeys((*self.located, *self.tagged_objects)))

    @property
    def is_vertical(self) -> bool:
        """True for stairs and elevators, which link floors."""
        return self.area_type in ("stairs", "elevator")

    @cached_property
    def centroid(self) -> Point:
        """Area-weighted centroid of the polygon (vertex mean for degenerate polygons)."""
        pts = self.polygon
        a = cx = cy = 0.0
        for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1], strict=True):
            cross = x0 * y1 - x1 * y0
            a += cross
            cx += (x0 + x1) * cross
            cy += (y0 + y1) * cross
        if abs(a) < 1e-12:
            n = max(len(pts), 1)
            return (sum(p[0] for p in pts) / n, sum(p[1] for p in pts) / n)
        return (cx / (3 * a), cy / (3 * a))

    @cached_property
    def area_m2(self) -> float:
        """Polygon area in square metres."""
        pts = self.polygon
        s = 0.0
        for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1], strict=True):
            s += x0 * y1 - x1 * y0
        return abs(s) / 2.0

    @cached_property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(min_x, min_y, max_x, max_y)``."""
        xs = [p[0] for p in self.polygon]
        ys = [p[1] for p in self.polygon]
        return (min(xs), min(ys), max(xs), max(ys))

    def contains(self, x: float, y: float) -> bool:
        """Even-odd point-in-polygon test (points on an edge may go either way)."""
        min_x, min_y, max_x, max_y = self.bounds
        if x < min_x or x > max_x or y < min_y or y > max_y:
            return False
        inside = False
        pts = self.polygon
        j = len(pts) - 1
        for i in range(len(pts)):
            xi, yi = pts[i]
            xj, yj = pts[j]
            if (yi > y) != (yj > y) and x < (xj - xi) * (y - yi) / (yj - yi) + xi:
                inside = not inside
            j = i
        return inside


@dataclass(frozen=True)
class MapObject:
    """An object with a position: a node tagged ``haltnav:object=<name>`` inside an area.

    Attributes:
        name: The object's name, as the tag writes it ("microwave").
        area: The id of the smallest leaf area holding the node on its level.
        x: Metres east of the root node.
        y: Metres north of the root node.
        level: The node's ``level`` tag, else its area's level.
        object_class: ``haltnav:object_class`` if given, else the name (see
            :mod:`haltnav_agent.osmag.objects` for how a name maps to a class).
        node_id: The node, or ``None`` for an object placed from a ``haltnav:objects`` tag.
        yaw: Which way its length runs (radians); 0 where the file does not say.
    """

    name: str
    area: str
    x: float
    y: float
    level: str | None
    object_class: str
    node_id: str | None = None
    yaw: float = 0.0


@dataclass(frozen=True)
class Passage:
    """A door or opening: the segment shared by two areas.

    Attributes:
        id: The way id.
        areas: The two resolved area ids (undirected; order as ``osmAG:from``, ``osmAG:to``).
        node_ids: The two node ids.
        segment: The two endpoints in metres.
        level: The passage's ``level`` tag.
        name: The ``name`` tag, if any (a number with no meaning in real files).
        closed: True when the file marks it ``osmAG:passage_status=closed``.
        tags: All tags, unknown ones included.
        attrs: Extra XML attributes.
        line: Source line.
        vertical: True for a standard vertical link: its nodes carry two ``level`` tags and its
            ends are resolved on them (``osmAG:from == osmAG:to``, a stairs or elevator name; or
            two ids or names of stairs or elevators, one on each node's level).
    """

    id: str
    areas: tuple[str, str]
    node_ids: tuple[str, str]
    segment: tuple[Point, Point]
    level: str | None
    name: str | None = None
    closed: bool = False
    tags: Mapping[str, str] = field(default_factory=dict)
    attrs: Mapping[str, str] = field(default_factory=dict)
    line: int | None = None
    vertical: bool = False

    @property
    def midpoint(self) -> Point:
        """The segment's midpoint: the graph vertex the planner uses."""
        (x0, y0), (x1, y1) = self.segment
        return ((x0 + x1) / 2.0, (y0 + y1) / 2.0)

    @property
    def width(self) -> float:
        """Segment length in metres."""
        (x0, y0), (x1, y1) = self.segment
        return math.hypot(x1 - x0, y1 - y0)

    def other(self, area_id: str) -> str:
        """The area on the other side of ``area_id``."""
        a, b = self.areas
        if area_id == a:
            return b
        if area_id == b:
            return a
        raise UnknownArea(f"passage {self.id} does not touch area {area_id}", element_id=area_id)


@dataclass(frozen=True)
class DuplicateArea:
    """A second copy of an area: same name, same level, same polygon (osmag.md §9).

    The copy is not a place of its own. It stays out of :attr:`OsmAGMap.areas`, so every lookup
    (references, names, points, the simulator's areas) sees the one copy references resolve
    to; it is kept only to be written back and reported.

    Attributes:
        area: The copy as read.
        kept: The id of the area every lookup uses instead (the first in the file).
    """

    area: Area
    kept: str


@dataclass(frozen=True)
class OsmAGMap:
    """An osmAG map: areas, passages and the nodes they use, in local metres.

    Attributes:
        areas: Areas by id, in file order.
        passages: Usable passages by id, in file order (dangling ones are dropped).
        nodes: Nodes by id.
        origin: ``(lat, lon)`` of the root node.
        reference_style: ``"fix_id"`` or ``"semantic"``, as detected.
        diagnostics: What the tolerant parse found wrong.
        source: The file the map came from, if any.
        header: Attributes of the ``<osm>`` element, kept for writing back.
        extra_ways: Ways that are neither usable areas nor usable passages (untyped auxiliary
            ways, and osmAG ways dropped as unusable), kept verbatim for writing back as
            ``(id, node_ids, tags, attrs)``.
        extra_xml: Other top-level elements (``bounds``, ``relation`` ...) as XML text, kept
            for writing back.
        duplicates: Copies of areas, by the copy's id (see :class:`DuplicateArea`); their ids
            resolve to the kept area in :meth:`area` and :meth:`find_area`.
        objects: Objects with positions (object nodes), in file order.
    """

    areas: Mapping[str, Area]
    passages: Mapping[str, Passage]
    nodes: Mapping[str, Node]
    origin: tuple[float, float]
    reference_style: Literal["fix_id", "semantic"] = "fix_id"
    diagnostics: tuple[Diagnostic, ...] = ()
    source: str | None = None
    header: Mapping[str, str] = field(default_factory=dict)
    extra_ways: tuple[tuple[str, tuple[str, ...], Mapping[str, str], Mapping[str, str]], ...] = ()
    extra_xml: tuple[str, ...] = ()
    duplicates: Mapping[str, DuplicateArea] = field(default_factory=dict)
    objects: tuple[MapObject, ...] = ()

    # ---- structure ---------------------------------------------------------------------------

    @cached_property
    def levels(self) -> tuple[str, ...]:
        """The levels that areas use, in numeric order."""
        found = {a.level for a in self.areas.values() if a.level is not None}
        return tuple(sorted(found, key=level_sort_key))

    @cached_property
    def _children(self) -> dict[str, tuple[str, ...]]:
        kids: dict[str, list[str]] = {}
        for a in self.areas.values():
            if a.parent is not None:
                kids.setdefault(a.parent, []).append(a.id)
        return {k: tuple(v) for k, v in kids.items()}

    def children(self, area_id: str) -> tuple[str, ...]:
        """Ids of the areas whose parent is ``area_id``."""
        return self._children.get(area_id, ())

    @cached_property
    def leaf_ids(self) -> tuple[str, ...]:
        """Ids of leaf areas (nobody's parent): where planning happens."""
        return tuple(a for a in self.areas if a not in self._children)

    def leaf_areas(self) -> list[Area]:
        """Leaf areas in file order."""
        return [self.areas[i] for i in self.leaf_ids]

    @cached_property
    def _passages_by_area(self) -> dict[str, tuple[str, ...]]:
        out: dict[str, list[str]] = {}
        for p in self.passages.values():
            for a in dict.fromkeys(p.areas):
                out.setdefault(a, []).append(p.id)
        return {k: tuple(v) for k, v in out.items()}

    def passages_of(self, area_id: str) -> list[Passage]:
        """Passages that touch ``area_id``."""
        return [self.passages[p] for p in self._passages_by_area.get(area_id, ())]

    def neighbours(self, area_id: str) -> list[str]:
        """Areas one passage away from ``area_id`` (each once)."""
        seen: dict[str, None] = {}
        for p in self.passages_of(area_id):
            other = p.other(area_id)
            if other != area_id:
                seen[other] = None
        return list(seen)

    # ---- lookup ------------------------------------------------------------------------------

    def canonical_id(self, area_id: str) -> str:
        """The id lookups use for ``area_id``: the kept copy's for a duplicate, else itself."""
        dup = self.duplicates.get(area_id)
        return dup.kept if dup is not None else area_id

    def area(self, area_id: str) -> Area:
        """The area with this id (a duplicate's id gives the kept copy).

        Raises:
            UnknownArea: No area has this id.
        """
        try:
            return self.areas[self.canonical_id(area_id)]
        except KeyError:
            raise UnknownArea(
                f"no area with id {area_id!r}; use an area id or name from the map "
                f"(haltnav validate MAP lists them)",
                element_id=area_id,
            ) from None

    def passage(self, passage_id: str) -> Passage:
        """The passage with this id; raises :class:`UnknownPassage`."""
        try:
            return self.passages[passage_id]
        except KeyError:
            raise UnknownPassage(
                f"no passage with id {passage_id!r}", element_id=passage_id
            ) from None

    def areas_named(self, ref: str, level: str | None = None) -> tuple[Area, ...]:
        """Areas whose name is ``ref``: exact first, then case-insensitive.

        Where several match, ``level`` keeps those on that level (all when none is on it), and a
        single leaf among structures of the same name wins. The grounder's name stage and
        :meth:`find_area` both use this, so they cannot disagree.
        """
        leaves = set(self.leaf_ids)
        for exact in (True, False):
            hits = [
                a
                for a in self.areas.values()
                if a.name is not None
                and (a.name == ref if exact else a.name.casefold() == ref.strip().casefold())
            ]
            if level is not None:
                hits = [a for a in hits if a.level == level] or hits
            if len(hits) > 1:
                leaf_hits = [a for a in hits if a.id in leaves]
                if len(leaf_hits) == 1:
                    return (leaf_hits[0],)
            if hits:
                return tuple(hits)
        return ()

    def find_area(self, ref: str, level: str | None = None) -> Area:
        """Resolve an area by id, exact name, or case-insensitive name.

        Args:
            ref: An area id or name.
            level: Restrict name matches to this level where a name repeats across floors.

        Raises:
            UnknownArea: Nothing matches.
            AmbiguousArea: Several areas match and ``level`` does not settle it.
        """
        if ref in self.areas or ref in self.duplicates:
            return self.area(ref)
        hits = self.areas_named(ref, level)
        if len(hits) == 1:
            return hits[0]
        if hits:
            raise AmbiguousArea(
                f"{len(hits)} areas are named {ref!r} (levels "
                f"{', '.join(sorted({str(a.level) for a in hits}))}); give an id or a level",
                candidates=tuple(a.id for a in hits),
            )
        raise UnknownArea(f"no area with id or name {ref!r}", element_id=ref)

    def area_at(self, x: float, y: float, level: str | None) -> Area | None:
        """The smallest leaf area on ``level`` containing ``(x, y)``, or ``None``."""
        best: Area | None = None
        for aid in self.leaf_ids:
            a = self.areas[aid]
            if level is not None and a.level is not None and a.level != level:
                continue
            if a.contains(x, y) and (best is None or a.area_m2 < best.area_m2):
                best = a
        return best

    @cached_property
    def object_index(self) -> dict[str, tuple[str, ...]]:
        """Object name (case-folded) to the ids of the areas that hold one."""
        idx: dict[str, list[str]] = {}
        for a in self.areas.values():
            for o in a.objects:
                idx.setdefault(o.casefold(), []).append(a.id)
        return {k: tuple(v) for k, v in idx.items()}

    def areas_on(self, level: str | None) -> Iterator[Area]:
        """Areas on ``level`` (all areas when ``level`` is None)."""
        for a in self.areas.values():
            if level is None or a.level == level:
                yield a

    # ---- identity ----------------------------------------------------------------------------

    @cached_property
    def content_hash(self) -> str:
        """A hash of the geometry and topology, for cache keys (tags other than type ignored)."""
        h = hashlib.sha256()

        def q(v: float) -> str:
            # Adding 0.0 turns -0.0 into 0.0: round-off either side of zero is the same map.
            return f"{round(v, 4) + 0.0:.4f}"

        for a in self.areas.values():
            h.update(f"A{a.id}|{a.level}|{a.area_type}|{a.parent}|".encode())
            for x, y in a.polygon:
                h.update(f"{q(x)},{q(y)};".encode())
        for p in self.passages.values():
            (x0, y0), (x1, y1) = p.segment
            h.update(f"P{p.id}|{p.areas}|{p.level}|{q(x0)},{q(y0)},{q(x1)},{q(y1)}".encode())
        return h.hexdigest()[:32]

    def errors(self) -> list[Diagnostic]:
        """Diagnostics of severity ``error``."""
        return [d for d in self.diagnostics if d.severity == "error"]

    def with_diagnostics(self, extra: Iterable[Diagnostic]) -> OsmAGMap:
        """A copy with more diagnostics appended."""
        from dataclasses import replace

        return replace(self, diagnostics=(*self.diagnostics, *extra))
