"""Dynamic obstacles: what can be injected into the simulated world, and their 2.5-D shapes.

Obstacles exist only in the simulator; the map the planner sees never contains them. Each spec
is a frozen dataclass with a ``kind`` discriminator; :func:`obstacle_from_dict` reads the JSON
form (``{"kind": "box", "x": 1, "y": 2, ...}``) used by the CLI and task files.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import UserError
from haltnav_agent.executor.sim.palette import (
    BOX_TOP_RGB,
    SIGN_TOP_RGB,
    Material,
    MaterialTable,
    box_material,
    person_material,
    sign_material,
)
from haltnav_agent.osmag.model import MapObject
from haltnav_agent.osmag.objects import COUNTER_HEIGHT_M, ObjectClass, class_of

__all__ = [
    "BoxSpec",
    "DoorSpec",
    "ObstacleShape",
    "ObstacleSpec",
    "PeopleSpec",
    "WetFloorSignSpec",
    "box_shape",
    "door_shape",
    "object_shape",
    "obstacle_from_dict",
    "people_shape",
    "sign_shape",
]

Level = str | None


@dataclass(frozen=True)
class DoorSpec:
    """A closed door panel filling a passage's segment.

    Attributes:
        passage_id: The passage it closes.
    """

    passage_id: str
    kind: Literal["door"] = "door"


@dataclass(frozen=True)
class BoxSpec:
    """A cuboid standing on the floor.

    Attributes:
        x: Centre, metres east.
        y: Centre, metres north.
        level: Level it stands on (``None``: the robot's level when the map has one level).
        size: ``(length, width, height)`` in metres; length runs along ``yaw``.
        yaw: Orientation in radians.
    """

    x: float
    y: float
    level: Level = None
    size: tuple[float, float, float] = (0.6, 0.6, 0.6)
    yaw: float = 0.0
    kind: Literal["box"] = "box"


@dataclass(frozen=True)
class PeopleSpec:
    """A group of 1 to 4 standing people (cylinders) around a point.

    Attributes:
        x: Group centre, metres east.
        y: Group centre, metres north.
        level: Level.
        count: Number of people, 1 to 4.
        spread: Diameter of the circle the people stand on, metres.
        seed: Picks clothes, heights and the group's rotation.
    """

    x: float
    y: float
    level: Level = None
    count: int = 2
    spread: float = 0.7
    seed: int = 0
    kind: Literal["people"] = "people"


@dataclass(frozen=True)
class WetFloorSignSpec:
    """A small yellow A-frame wet-floor sign (rendered as a low prism).

    Attributes:
        x: Centre, metres east.
        y: Centre, metres north.
        level: Level.
        yaw: Orientation in radians.
    """

    x: float
    y: float
    level: Level = None
    yaw: float = 0.0
    kind: Literal["wet_floor_sign"] = "wet_floor_sign"


ObstacleSpec = DoorSpec | BoxSpec | PeopleSpec | WetFloorSignSpec

_SPECS: dict[str, type[Any]] = {
    "door": DoorSpec,
    "box": BoxSpec,
    "people": PeopleSpec,
    "wet_floor_sign": WetFloorSignSpec,
}


def obstacle_from_dict(data: Mapping[str, Any]) -> ObstacleSpec:
    """Build a spec from its JSON form; raises :class:`UserError` naming the bad field."""
    kind = data.get("kind")
    cls = _SPECS.get(str(kind))
    if cls is None:
        raise UserError(f"obstacle kind {kind!r} is not one of {', '.join(_SPECS)}")
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise UserError(f"{kind} obstacle has unknown field(s) {', '.join(unknown)}")
    args = {k: v for k, v in data.items() if k != "kind"}
    if "size" in args:
        args["size"] = tuple(float(v) for v in args["size"])
    try:
        spec: ObstacleSpec = cls(**args)
    except TypeError as exc:
        raise UserError(f"{kind} obstacle: {exc}") from None
    return spec


@dataclass(frozen=True, eq=False)
class ObstacleShape:
    """An obstacle's geometry on the levels it occupies.

    Attributes:
        levels: The levels it is on.
        segs: ``(n, 4)`` segments ``ax, ay, bx, by``.
        seg_z: ``(n, 2)`` bottom and top height of each segment.
        seg_mat: ``(n,)`` material id of the outer face.
        seg_cap: ``(n,)`` material id of the top, for faces of a closed footprint (the renderer
            draws a face seen from inside as the top surface); -1 for open faces.
        seg_full: ``(n,)`` True where the segment reaches the ceiling (hides what is behind).
        circles: ``(m, 3)`` circles ``cx, cy, r``.
        circ_z: ``(m, 2)`` bottom and top height.
        circ_mat: ``(m,)`` material id.
        footprints: Convex footprint polygons (for "is a point inside" tests).
        passage_id: The passage a door closes.
    """

    levels: tuple[Level, ...]
    segs: npt.NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 4)))
    seg_z: npt.NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    seg_mat: npt.NDArray[np.int32] = field(default_factory=lambda: np.zeros(0, np.int32))
    seg_cap: npt.NDArray[np.int32] = field(default_factory=lambda: np.zeros(0, np.int32))
    seg_full: npt.NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, bool))
    circles: npt.NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    circ_z: npt.NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    circ_mat: npt.NDArray[np.int32] = field(default_factory=lambda: np.zeros(0, np.int32))
    footprints: tuple[npt.NDArray[np.float64], ...] = ()
    passage_id: str | None = None


def _rect(x: float, y: float, length: float, width: float, yaw: float) -> npt.NDArray[np.float64]:
    """Corners counter-clockwise, so the inside is on the left of every edge."""
    c, s = math.cos(yaw), math.sin(yaw)
    hl, hw = length / 2.0, width / 2.0
    corners = [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
    return np.array([(x + c * a - s * b, y + s * a + c * b) for a, b in corners])


def _poly_shape(
    poly: npt.NDArray[np.float64], level: Level, height: float, mat: int, cap: int
) -> ObstacleShape:
    segs = np.hstack([poly, np.roll(poly, -1, axis=0)])
    n = len(segs)
    return ObstacleShape(
        levels=(level,),
        segs=segs,
        seg_z=np.tile([0.0, height], (n, 1)),
        seg_mat=np.full(n, mat, np.int32),
        seg_cap=np.full(n, cap, np.int32),
        seg_full=np.zeros(n, bool),
        footprints=(poly,),
    )


def box_shape(spec: BoxSpec, table: MaterialTable) -> ObstacleShape:
    """The four faces of a box."""
    length, width, height = spec.size
    if min(length, width, height) <= 0.0:
        raise UserError(f"box size must be positive, got {spec.size}")
    mat = table.add(box_material(height))
    cap = table.add(Material(BOX_TOP_RGB, edge=0.03))
    rect = _rect(spec.x, spec.y, length, width, spec.yaw)
    return _poly_shape(rect, spec.level, height, mat, cap)


def sign_shape(spec: WetFloorSignSpec, table: MaterialTable) -> ObstacleShape:
    """A 0.3 x 0.22 m footprint, 0.62 m high."""
    height = 0.62
    mat = table.add(sign_material(height))
    cap = table.add(Material(SIGN_TOP_RGB, edge=0.02))
    rect = _rect(spec.x, spec.y, 0.3, 0.22, spec.yaw)
    return _poly_shape(rect, spec.level, height, mat, cap)


COUNTER_RGB = (176, 168, 156)


def object_shape(obj: MapObject, level: Level, table: MaterialTable) -> ObstacleShape:
    """A map object as a box of its class's size and colour (on a counter box where it sits on one).

    Footprints come in the renderer's order, four faces each: the counter (if any), then the
    object, so a renderer that builds one cuboid per footprint draws both.
    """
    cls: ObjectClass = class_of(obj.object_class)
    length, depth, height = cls.size
    rect = _rect(obj.x, obj.y, length, depth, obj.yaw)
    side = table.add(Material(cls.rgb, edge=0.02))
    top = table.add(Material(_lighter(cls.rgb), edge=0.02))
    parts = []
    if cls.mount == "counter":
        counter = table.add(Material(COUNTER_RGB, edge=0.02))
        base = _rect(obj.x, obj.y, max(length, 0.6), max(depth, 0.6), obj.yaw)
        parts.append(_poly_shape(base, level, COUNTER_HEIGHT_M, counter, counter))
    body = _poly_shape(rect, level, height, side, top)
    if cls.z > 0.0:
        body = ObstacleShape(
            levels=body.levels,
            segs=body.segs,
            seg_z=body.seg_z + cls.z,
            seg_mat=body.seg_mat,
            seg_cap=body.seg_cap,
            seg_full=body.seg_full,
            footprints=body.footprints,
        )
    parts.append(body)
    return ObstacleShape(
        levels=(level,),
        segs=np.concatenate([p.segs for p in parts]),
        seg_z=np.concatenate([p.seg_z for p in parts]),
        seg_mat=np.concatenate([p.seg_mat for p in parts]),
        seg_cap=np.concatenate([p.seg_cap for p in parts]),
        seg_full=np.concatenate([p.seg_full for p in parts]),
        footprints=tuple(f for p in parts for f in p.footprints),
    )


def _lighter(rgb: tuple[int, int, int]) -> tuple[int, int, int]:
    return (min(255, rgb[0] + 30), min(255, rgb[1] + 30), min(255, rgb[2] + 30))


def people_shape(spec: PeopleSpec, table: MaterialTable) -> ObstacleShape:
    """``count`` cylinders (radius 0.22-0.26 m, 1.6-1.9 m tall) on a circle of ``spread``."""
    if not 1 <= spec.count <= 4:
        raise UserError(f"a people group has 1 to 4 people, got count={spec.count}")
    if spec.spread < 0.0:
        raise UserError(f"people spread must be >= 0, got {spec.spread}")
    rng = random.Random(spec.seed)
    turn = rng.uniform(0.0, 2.0 * math.pi)
    # Keep neighbours from overlapping however small the requested spread is.
    ring = 0.0 if spec.count == 1 else max(spec.spread / 2.0, 0.3 / math.sin(math.pi / spec.count))
    circles, zs, mats = [], [], []
    look = rng.randrange(1000)
    for i in range(spec.count):
        a = turn + 2.0 * math.pi * i / spec.count
        r = rng.uniform(0.22, 0.26)
        h = rng.uniform(1.6, 1.9)
        circles.append((spec.x + ring * math.cos(a), spec.y + ring * math.sin(a), r))
        zs.append((0.0, h))
        # Consecutive looks differ in shirt colour, so a group does not read as one blob.
        mats.append(table.add(person_material(look + i, h)))
    return ObstacleShape(
        levels=(spec.level,),
        circles=np.array(circles),
        circ_z=np.array(zs),
        circ_mat=np.array(mats, np.int32),
    )


def door_shape(
    passage_id: str,
    segment: tuple[tuple[float, float], tuple[float, float]],
    levels: tuple[Level, ...],
    height: float,
    full: bool,
    mat: int,
) -> ObstacleShape:
    """A door leaf across a passage segment, ``height`` tall (to the ceiling when ``full``)."""
    (ax, ay), (bx, by) = segment
    return ObstacleShape(
        levels=levels,
        segs=np.array([[ax, ay, bx, by]], np.float64),
        seg_z=np.array([[0.0, height]]),
        seg_mat=np.array([mat], np.int32),
        seg_cap=np.array([-1], np.int32),
        seg_full=np.array([full]),
        passage_id=passage_id,
    )
