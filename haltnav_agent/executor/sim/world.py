"""The simulated 2.5-D world: static levels from an osmAG map plus injected obstacles.

How the robot passes between levels is described in
:mod:`haltnav_agent.executor.sim.links`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Literal

import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import UserError
from haltnav_agent.executor.sim.links import LevelLink, build_links, level_after
from haltnav_agent.executor.sim.motion import Prims, move_disc, overlaps
from haltnav_agent.executor.sim.obstacles import (
    BoxSpec,
    DoorSpec,
    ObstacleShape,
    ObstacleSpec,
    PeopleSpec,
    box_shape,
    door_shape,
    object_shape,
    people_shape,
    sign_shape,
)
from haltnav_agent.executor.sim.palette import DOOR, MaterialTable
from haltnav_agent.executor.sim.walls import LevelGeometry, build_levels, wall_areas
from haltnav_agent.osmag.model import Area, MapObject, OsmAGMap
from haltnav_agent.osmag.objects import class_of, place_objects
from haltnav_agent.types import Pose

__all__ = ["LevelLink", "LevelPrims", "MoveResult", "World"]

Level = str | None

# Things above this height do not stop the robot (door heads).
ROBOT_HEIGHT = 1.2


@dataclass(frozen=True)
class MoveResult:
    """What one forward motion did.

    Attributes:
        status: ``moved`` (the whole way), ``slid`` (deflected along a wall) or ``blocked``
            (did not move).
        pose: The pose after the motion.
        collided: True unless the motion was free.
        level_changed: True when the robot passed to another level.
        passage_id: The passage that changed the level, if any.
        rode: The boundary link the robot last rode through (either way), to pass to the
            next move: leaving that area the same way then keeps the level (an elevator ride
            continues to the floor below instead of going back up).
    """

    status: Literal["moved", "slid", "blocked"]
    pose: Pose
    collided: bool
    level_changed: bool = False
    passage_id: str | None = None
    rode: str | None = None


@dataclass(frozen=True, eq=False)
class LevelPrims:
    """Everything on one level, static and injected, as flat arrays for rendering.

    ``segs``/``seg_z``/``mat_left``/``mat_right``/``full`` hold walls, door frames and heads
    first, then obstacle faces; ``cap`` marks faces of closed footprints, whose left (inner)
    side stands for the top surface; ``circles``/``circ_z``/``circ_mat`` hold people.
    """

    level: Level
    ceiling: float
    segs: npt.NDArray[np.float64]
    seg_z: npt.NDArray[np.float64]
    mat_left: npt.NDArray[np.int32]
    mat_right: npt.NDArray[np.int32]
    full: npt.NDArray[np.bool_]
    cap: npt.NDArray[np.bool_]
    circles: npt.NDArray[np.float64]
    circ_z: npt.NDArray[np.float64]
    circ_mat: npt.NDArray[np.int32]
    collision: Prims


class World:
    """Walls, floors and level links of an osmAG map, plus run-time obstacles.

    Args:
        osm_map: The map.
        door_height: Clear height of framed doors.
        default_height: Ceiling height where no area of a level has a ``height`` tag.
        vertical_radius: Radius of the trigger disc of vertical passages.
        objects: The objects standing in the world; ``None`` places the map's own
            (:func:`~haltnav_agent.osmag.objects.place_objects`, seed ``object_seed``), ``()``
            leaves the world empty.
        object_seed: The seed for placing objects that the map lists without a position.
    """

    def __init__(
        self,
        osm_map: OsmAGMap,
        *,
        door_height: float = 2.1,
        default_height: float = 3.0,
        vertical_radius: float = 0.6,
        objects: tuple[MapObject, ...] | None = None,
        object_seed: int = 0,
    ) -> None:
        self.map = osm_map
        self.materials = MaterialTable()
        self.levels: Mapping[Level, LevelGeometry] = MappingProxyType(
            build_levels(
                osm_map, self.materials, door_height=door_height, default_height=default_height
            )
        )
        self.vertical_radius = vertical_radius
        self.version = 0
        self._door_mat = self.materials.add(DOOR)
        self._obstacles: dict[str, tuple[ObstacleSpec, ObstacleShape]] = {}
        self._counter = itertools.count(1)
        self._prims: dict[Level, tuple[int, LevelPrims]] = {}
        self._areas = {lvl: wall_areas(osm_map, lvl) for lvl in self.levels}
        self.links: tuple[LevelLink, ...] = build_links(osm_map, self.levels)
        placed = place_objects(osm_map, seed=object_seed).objects if objects is None else objects
        self.objects: tuple[MapObject, ...] = tuple(placed)
        self._object_shapes: dict[str, tuple[ObstacleShape, bool]] = {}
        for i, o in enumerate(self.objects):
            level = self._object_level(o)
            if level is None and self.map.levels:
                continue
            cls = class_of(o.object_class)
            # Hung above the robot (a ceiling lamp) or driven over (a rug): seen, not hit.
            blocks = cls.solid and cls.z < ROBOT_HEIGHT
            shape = object_shape(o, level, self.materials)
            self._object_shapes[f"object:{i}:{o.name}"] = (shape, blocks)

    # ---- levels and areas ------------------------------------------------------------------

    def resolve_level(self, x: float, y: float, level: Level) -> Level:
        """The level a point is on.

        That is ``level`` if given (checked against the map), else the lowest level with an area
        containing the point, else the first level.
        """
        keys = tuple(self.levels)
        if level is not None:
            if level not in self.levels:
                raise UserError(
                    f"level {level!r} is not in the map (levels: {', '.join(map(str, keys))})"
                )
            return level
        if len(keys) == 1:
            return keys[0]
        for k in keys:
            if self.area_at(x, y, k) is not None:
                return k
        return keys[0]

    def area_at(self, x: float, y: float, level: Level) -> Area | None:
        """The smallest wall-bearing area on ``level`` containing the point.

        Unlike :meth:`OsmAGMap.area_at`, areas without a level (a building outline) count only
        on maps without levels.
        """
        best: Area | None = None
        for a in self._areas[level]:
            if a.contains(x, y) and (best is None or a.area_m2 < best.area_m2):
                best = a
        return best

    # ---- obstacles ---------------------------------------------------------------------------

    @property
    def obstacles(self) -> Mapping[str, ObstacleSpec]:
        """The injected obstacles by id (read-only)."""
        return MappingProxyType({k: v[0] for k, v in self._obstacles.items()})

    def obstacle_shapes(self) -> Mapping[str, ObstacleShape]:
        """The injected obstacles' geometry by id (read-only)."""
        return MappingProxyType({k: v[1] for k, v in self._obstacles.items()})

    def add_obstacle(self, spec: ObstacleSpec, *, obstacle_id: str | None = None) -> str:
        """Inject an obstacle; returns its id (``obstacle_id`` or ``<kind>-<n>``).

        Raises:
            UserError: A bad spec, a level not in the map, or an id already used.
            UnknownPassage: A door on a passage the map does not have.
        """
        shape = self._shape(spec)
        oid = obstacle_id if obstacle_id is not None else f"{spec.kind}-{next(self._counter)}"
        if oid in self._obstacles:
            raise UserError(f"obstacle id {oid!r} is already used")
        self._obstacles[oid] = (spec, shape)
        self.version += 1
        return oid

    def remove_obstacle(self, obstacle_id: str) -> None:
        """Remove an injected obstacle; raises :class:`UserError` for an unknown id."""
        if obstacle_id not in self._obstacles:
            known = ", ".join(self._obstacles) or "none"
            raise UserError(f"no obstacle with id {obstacle_id!r} (present: {known})")
        del self._obstacles[obstacle_id]
        self.version += 1

    def object_shapes(self) -> Mapping[str, ObstacleShape]:
        """The objects' geometry by id (``object:<index>:<name>``, index into :attr:`objects`)."""
        return MappingProxyType({k: v[0] for k, v in self._object_shapes.items()})

    def _object_level(self, o: MapObject) -> Level:
        if o.level in self.levels:
            return o.level
        area = self.map.areas.get(o.area)
        if area is not None and area.level in self.levels:
            return area.level
        return next(iter(self.levels)) if len(self.levels) == 1 else None

    def close_passage(self, passage_id: str) -> str:
        """Put a closed door on a passage; returns the obstacle id."""
        return self.add_obstacle(DoorSpec(passage_id))

    def closed_passages(self) -> frozenset[str]:
        """Passages that a door obstacle currently closes."""
        return frozenset(
            s.passage_id for s, _ in self._obstacles.values() if isinstance(s, DoorSpec)
        )

    def _shape(self, spec: ObstacleSpec) -> ObstacleShape:
        if isinstance(spec, DoorSpec):
            p = self.map.passage(spec.passage_id)
            wanted = {p.level, *(self.map.areas[a].level for a in p.areas)}
            levels = tuple(k for k in self.levels if k in wanted or not self.map.levels)
            if not levels:
                raise UserError(f"passage {p.id} lies on no level of the simulated world")
            if any(link.passage_id == p.id and link.kind == "vertical" for link in self.links):
                # A stairs/elevator link has no doorway to fill: closing it only disables it.
                return ObstacleShape(levels=levels, passage_id=p.id)
            geo = self.levels[levels[0]]
            opening = geo.openings.get(p.id)
            framed = opening is not None and opening.framed
            height = opening.door_height if framed and opening is not None else geo.ceiling
            return door_shape(p.id, p.segment, levels, height, not framed, self._door_mat)
        level = self.resolve_level(spec.x, spec.y, spec.level)
        if isinstance(spec, BoxSpec):
            return box_shape(replace(spec, level=level), self.materials)
        if isinstance(spec, PeopleSpec):
            return people_shape(replace(spec, level=level), self.materials)
        return sign_shape(replace(spec, level=level), self.materials)

    # ---- primitives --------------------------------------------------------------------------

    def prims(self, level: Level) -> LevelPrims:
        """All primitives of ``level`` (cached until the obstacles change)."""
        hit = self._prims.get(level)
        if hit is not None and hit[0] == self.version:
            return hit[1]
        geo = self.levels[level]
        things = [(s, True) for _, s in self._obstacles.values() if level in s.levels]
        things += [(s, b) for s, b in self._object_shapes.values() if level in s.levels]
        shapes = [s for s, _ in things]
        solid = np.concatenate(
            [np.ones(len(geo.segs), bool), *(np.full(len(s.segs), b) for s, b in things)]
        )
        segs = np.concatenate([geo.segs, *(s.segs for s in shapes)]).reshape(-1, 4)
        seg_z = np.concatenate([geo.seg_z, *(s.seg_z for s in shapes)]).reshape(-1, 2)
        # Closed footprints are counter-clockwise: their inside (the top) is on the left.
        obst_l = [np.where(s.seg_cap >= 0, s.seg_cap, s.seg_mat) for s in shapes]
        mat_l = np.concatenate([geo.mat_left, *obst_l]).astype(np.int32)
        mat_r = np.concatenate([geo.mat_right, *(s.seg_mat for s in shapes)]).astype(np.int32)
        cap = np.concatenate([np.zeros(len(geo.segs), bool), *(s.seg_cap >= 0 for s in shapes)])
        full = np.concatenate([geo.full, *(s.seg_full for s in shapes)]).astype(bool)
        circles = np.concatenate([np.zeros((0, 3)), *(s.circles for s in shapes)])
        circ_z = np.concatenate([np.zeros((0, 2)), *(s.circ_z for s in shapes)])
        circ_mat = np.concatenate([np.zeros(0, np.int32), *(s.circ_mat for s in shapes)])
        low = (seg_z[:, 0] < ROBOT_HEIGHT) & solid
        feet = tuple(f for s, b in things if b for f in s.footprints)
        prims = LevelPrims(
            level=level,
            ceiling=geo.ceiling,
            segs=segs,
            seg_z=seg_z,
            mat_left=mat_l,
            mat_right=mat_r,
            full=full,
            cap=cap.astype(bool),
            circles=circles,
            circ_z=circ_z,
            circ_mat=circ_mat.astype(np.int32),
            collision=Prims(segs[low], circles, feet),
        )
        self._prims[level] = (self.version, prims)
        return prims

    # ---- motion ------------------------------------------------------------------------------

    def collides(self, x: float, y: float, level: Level, radius: float) -> bool:
        """True when a disc of ``radius`` at ``(x, y)`` touches a wall or an obstacle."""
        return overlaps(self.prims(level).collision, (x, y), radius)

    def move(
        self,
        pose: Pose,
        distance: float,
        radius: float,
        *,
        sliding: bool,
        bias: int = 1,
        rode: str | None = None,
    ) -> MoveResult:
        """Drive the robot ``distance`` metres along its heading.

        Args:
            pose: The start pose (its level must be resolved).
            distance: How far to go.
            radius: The robot's radius.
            sliding: Slide along walls instead of stopping.
            bias: ``+1`` or ``-1``: which way to go where several vertical links trigger at once.
            rode: The boundary link the robot last came through from its first area's level
                (see :attr:`MoveResult.rode`); pass back what the previous move returned.
        """
        level = pose.level
        p0 = (pose.x, pose.y)
        dx, dy = math.cos(pose.yaw) * distance, math.sin(pose.yaw) * distance
        end, hit = move_disc(self.prims(level).collision, p0, (dx, dy), radius, sliding)
        moved = math.hypot(end[0] - p0[0], end[1] - p0[1]) > 1e-9
        if not moved:
            return MoveResult("blocked", pose, collided=True, rode=rode)
        new_level, via, rode_after = level_after(
            self.links,
            self.closed_passages(),
            lambda x, y, lvl: self.area_at(x, y, lvl) is not None,
            self.vertical_radius,
            level,
            p0,
            end,
            bias,
            rode,
        )
        if via is not None and self.collides(end[0], end[1], new_level, radius):
            return MoveResult("blocked", pose, collided=True, rode=rode)
        out = Pose(end[0], end[1], new_level, pose.yaw)
        status: Literal["moved", "slid"] = "slid" if hit else "moved"
        return MoveResult(status, out, hit, via is not None, via, rode_after)
