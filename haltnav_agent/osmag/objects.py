"""Objects with positions: their classes (size, mount, colour) and where untagged ones stand.

A map says where an object is with a node tagged ``haltnav:object=<name>`` inside its room (parsed
into :attr:`OsmAGMap.objects`). A room that only lists names in ``haltnav:objects`` gets each
name placed by :func:`place_objects` at a deterministic free spot:

- against a wall (a random point along the room's walls, seeded by ``seed``, the area id and the
  name, so the same map and seed always give the same spots), the object's length along the wall;
- its footprint inside the room, at least :data:`DOOR_CLEARANCE_M` from every passage of the room,
  :data:`POINT_CLEARANCE_M` from the room's free point (where robots start and room goals end)
  and :data:`AISLE_M` from every other solid object (so a robot fits between two);
- ceiling fixtures above the room's free point;
- where no wall spot is free, the free spot of a 0.25 m grid over the room; where none is, the
  same with 0.6 m door clearance and a 0.45 m aisle; where none is still, the object is listed in
  :attr:`Placement.unplaced` with the reason.

Sizes and colours come from ``objects.toml`` (one ``[class]`` table each).
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Literal

from shapely.geometry import LineString, Polygon
from shapely.geometry import Point as ShapelyPoint
from shapely.geometry.base import BaseGeometry

from haltnav_agent.errors import UserError
from haltnav_agent.osmag.model import OBJECT_TAG, OBJECTS_TAG, Area, MapObject, OsmAGMap
from haltnav_agent.osmag.placement import free_point
from haltnav_agent.resources import packaged_toml

__all__ = [
    "AISLE_M",
    "DOOR_CLEARANCE_M",
    "POINT_CLEARANCE_M",
    "ObjectClass",
    "Placement",
    "Unplaced",
    "class_of",
    "footprint",
    "object_classes",
    "place_objects",
    "without_objects",
]

Mount = Literal["floor", "counter", "wall", "ceiling"]

DOOR_CLEARANCE_M = 0.9
POINT_CLEARANCE_M = 0.5
AISLE_M = 0.6
COUNTER_HEIGHT_M = 0.9
_STEP_M = 0.2
_GRID_M = 0.25
_WALL_GAP_M = 0.03
# Door clearance and aisle width, tried in order until a spot is free: a small bathroom still
# gets its shower, with just room for the robot (0.4 m wide) to pass.
_RELAXED = ((DOOR_CLEARANCE_M, AISLE_M), (0.6, 0.45))


@dataclass(frozen=True)
class ObjectClass:
    """How big a kind of object is, where it sits and its colour.

    Attributes:
        name: The class key in ``objects.toml``.
        size: ``(length along the wall, depth, height)`` in metres.
        mount: ``floor``, ``counter`` (on a 0.9 m box), ``wall`` or ``ceiling``.
        z: Bottom height of the object itself (the counter top for ``counter``).
        rgb: Its colour.
        solid: False for things the robot drives over.
    """

    name: str
    size: tuple[float, float, float]
    mount: Mount
    z: float
    rgb: tuple[int, int, int]
    solid: bool = True


@dataclass(frozen=True)
class Unplaced:
    """A tagged object that found no free spot in its room."""

    area: str
    name: str
    reason: str


@dataclass(frozen=True)
class Placement:
    """Every object of a map with a position.

    Attributes:
        objects: The map's object nodes, then the placed tag-only names, area by area.
        unplaced: Tag-only names that did not fit.
        status: ``complete`` or ``partial`` (something is in :attr:`unplaced`).
    """

    objects: tuple[MapObject, ...]
    unplaced: tuple[Unplaced, ...] = ()

    @property
    def status(self) -> Literal["complete", "partial"]:
        """``partial`` when an object could not be placed."""
        return "partial" if self.unplaced else "complete"


@lru_cache(maxsize=1)
def object_classes() -> Mapping[str, ObjectClass]:
    """The packaged classes by key, and every listed name mapped to its class."""
    data = packaged_toml("haltnav_agent.osmag", "objects.toml")
    by_name: dict[str, ObjectClass] = {}
    for key, t in data.items():
        mount = t.get("mount", "floor")
        if mount not in ("floor", "counter", "wall", "ceiling"):
            raise UserError(
                f"objects.toml [{key}]: mount {mount!r} is not floor/counter/wall/ceiling"
            )
        size = tuple(float(v) for v in t["size"])
        z = COUNTER_HEIGHT_M if mount == "counter" else float(t.get("z", 0.0))
        rgb = tuple(int(v) for v in t["rgb"])
        cls = ObjectClass(key, size, mount, z, rgb, bool(t.get("solid", True)))  # type: ignore[arg-type]
        by_name[key] = cls
        for n in t.get("names", ()):
            by_name.setdefault(str(n).casefold(), cls)
    return by_name


def class_of(name: str) -> ObjectClass:
    """The class of an object name or class name: exact, then its last word, else ``object``."""
    classes = object_classes()
    key = name.strip().casefold()
    hit = classes.get(key) or classes.get(key.split()[-1] if key.split() else "")
    return hit or classes["object"]


def footprint(obj: MapObject, cls: ObjectClass | None = None) -> list[tuple[float, float]]:
    """The object's footprint rectangle, corners counter-clockwise."""
    c = cls or class_of(obj.object_class)
    return _rect(obj.x, obj.y, c.size[0], c.size[1], obj.yaw)


def _rect(x: float, y: float, length: float, depth: float, yaw: float) -> list[tuple[float, float]]:
    cs, sn = math.cos(yaw), math.sin(yaw)
    hl, hd = length / 2.0, depth / 2.0
    return [
        (x + cs * a - sn * b, y + sn * a + cs * b)
        for a, b in ((hl, hd), (-hl, hd), (-hl, -hd), (hl, -hd))
    ]


def place_objects(m: OsmAGMap, *, seed: int = 0) -> Placement:
    """The map's objects with positions, tag-only names placed (see the module docstring).

    Args:
        m: The map.
        seed: Picks the spots; the same map and seed give the same placement.
    """
    key = (
        m.content_hash,
        seed,
        tuple((a.id, a.tagged_objects) for a in m.areas.values() if a.tagged_objects),
        m.objects,
    )
    hit = _CACHE.get(key)
    if hit is None:
        hit = _place(m, seed)
        if len(_CACHE) > 32:
            _CACHE.clear()
        _CACHE[key] = hit
    return hit


_CACHE: dict[object, Placement] = {}


def without_objects(m: OsmAGMap) -> OsmAGMap:
    """``m`` as a map that knows no objects: no object nodes, no ``haltnav:objects`` tags.

    The "unmapped objects" setting: the simulator keeps the objects of the full map while the
    dispatcher plans on this one. The geometry (and so :attr:`OsmAGMap.content_hash`) is the same.
    """
    areas = {
        aid: replace(a, located=(), tags={k: v for k, v in a.tags.items() if k != OBJECTS_TAG})
        for aid, a in m.areas.items()
    }
    nodes = {nid: n for nid, n in m.nodes.items() if OBJECT_TAG not in n.tags}
    return replace(m, areas=areas, nodes=nodes, objects=())


def _place(m: OsmAGMap, seed: int) -> Placement:
    out = list(m.objects)
    unplaced: list[Unplaced] = []
    for area in m.areas.values():
        names = [n for n in area.tagged_objects if n not in area.located]
        if not names:
            continue
        room = _Room(m, area, [o for o in m.objects if o.area == area.id])
        for name in names:
            rng = random.Random(f"{seed}|{area.id}|{name}")
            obj = room.place(name, rng)
            if obj is None:
                unplaced.append(Unplaced(area.id, name, f"no free spot in {area.label}"))
            else:
                out.append(obj)
    return Placement(tuple(out), tuple(unplaced))


class _Room:
    """One room's free space while objects are placed in it."""

    def __init__(self, m: OsmAGMap, area: Area, present: list[MapObject]) -> None:
        poly = Polygon(area.polygon)
        self.area = area
        self.poly = poly if poly.is_valid else poly.buffer(0)
        self.inner = self.poly.buffer(-0.02)
        doors: list[BaseGeometry] = []
        for p in m.passages_of(area.id):
            a, b = p.segment
            doors.append(LineString([a, b]) if math.dist(a, b) > 1e-6 else ShapelyPoint(a))
        self.doors = doors
        self.point = ShapelyPoint(free_point(area))
        self.door_clear, self.aisle = _RELAXED[0]
        self.taken: list[tuple[Polygon, bool]] = [
            (Polygon(footprint(o)), _blocks(class_of(o.object_class))) for o in present
        ]

    def place(self, name: str, rng: random.Random) -> MapObject | None:
        cls = class_of(name)
        if cls.mount == "ceiling":
            x, y = self.point.x, self.point.y
            return MapObject(name, self.area.id, x, y, self.area.level, name, None, 0.0)
        spots: list[tuple[float, float, float]] = []
        for self.door_clear, self.aisle in _RELAXED:
            spots = self._wall_spots(cls) or self._grid_spots(cls)
            if spots:
                break
        if not spots:
            return None
        x, y, yaw = spots[rng.randrange(len(spots))]
        self.taken.append((Polygon(_rect(x, y, cls.size[0], cls.size[1], yaw)), _blocks(cls)))
        return MapObject(name, self.area.id, x, y, self.area.level, name, None, yaw)

    def _free(self, rect: Polygon, blocks: bool) -> bool:
        if not self.inner.contains(rect):
            return False
        if any(rect.distance(d) < self.door_clear for d in self.doors):
            return False
        if blocks and rect.distance(self.point) < POINT_CLEARANCE_M:
            return False
        for other, other_blocks in self.taken:
            gap = self.aisle if blocks and other_blocks else 0.05
            if rect.distance(other) < gap:
                return False
        return True

    def _wall_spots(self, cls: ObjectClass) -> list[tuple[float, float, float]]:
        length, depth = cls.size[0], cls.size[1]
        blocks = _blocks(cls)
        pts = list(self.area.polygon)
        spots = []
        for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1], strict=True):
            edge = math.hypot(x1 - x0, y1 - y0)
            if edge < length:
                continue
            ux, uy = (x1 - x0) / edge, (y1 - y0) / edge
            nx, ny = -uy, ux
            if not self.poly.contains(
                ShapelyPoint((x0 + x1) / 2 + nx * 0.05, (y0 + y1) / 2 + ny * 0.05)
            ):
                nx, ny = -nx, -ny
            yaw = math.atan2(uy, ux)
            off = depth / 2.0 + _WALL_GAP_M
            s = length / 2.0
            while s <= edge - length / 2.0 + 1e-9:
                cx, cy = x0 + ux * s + nx * off, y0 + uy * s + ny * off
                if self._free(Polygon(_rect(cx, cy, length, depth, yaw)), blocks):
                    spots.append((cx, cy, yaw))
                s += _STEP_M
        return spots

    def _grid_spots(self, cls: ObjectClass) -> list[tuple[float, float, float]]:
        min_x, min_y, max_x, max_y = self.area.bounds
        blocks = _blocks(cls)
        spots = []
        y = min_y + _GRID_M / 2
        while y < max_y:
            x = min_x + _GRID_M / 2
            while x < max_x:
                if self._free(Polygon(_rect(x, y, cls.size[0], cls.size[1], 0.0)), blocks):
                    spots.append((x, y, 0.0))
                x += _GRID_M
            y += _GRID_M
        return spots


def _blocks(cls: ObjectClass) -> bool:
    """True for things that stand in the robot's way (not hung high, not driven over)."""
    return cls.solid and cls.mount != "ceiling"
