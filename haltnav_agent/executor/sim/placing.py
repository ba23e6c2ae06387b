"""Where obstacles go, and where a robot can stand in the simulator.

This is the one placer of the benchmark, the RVH frame sets and the training data.

Placements are made in a :class:`PassageFrame`, a local frame at a passage's midpoint with a
``normal`` (towards the robot, or into the area it approaches from) and a lateral axis. Every
source builds its obstacle specs here: the benchmark's fixed O-setting obstacle with
:func:`block_passage`; the frame sets and the training data with :func:`make_obstacle` and
:func:`row_across` at sizes, counts and offsets they draw from their own seeded generators (so
each keeps its documented distribution). :func:`standing_point` finds where the simulator
itself lets a robot start in an area (the benchmark's start and goal points).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from haltnav_agent.errors import UserError
from haltnav_agent.executor.sim.obstacles import (
    BoxSpec,
    ObstacleSpec,
    PeopleSpec,
    WetFloorSignSpec,
)
from haltnav_agent.osmag.model import Area, OsmAGMap, Passage
from haltnav_agent.osmag.placement import CLEARANCE_M, clear_point

if TYPE_CHECKING:
    from haltnav_agent.executor.sim.simulator import Simulator

__all__ = [
    "MOVABLE_KINDS",
    "PassageFrame",
    "beside_passage",
    "block_passage",
    "make_obstacle",
    "row_across",
    "stands_at",
    "standing_point",
]

MOVABLE_KINDS: tuple[str, ...] = ("box", "people", "wet_floor_sign")
"""Obstacle kinds that stand on the floor (a closed door is the passage's own leaf)."""


@dataclass(frozen=True)
class PassageFrame:
    """A local frame at a passage.

    Attributes:
        mx: Midpoint x.
        my: Midpoint y.
        nx: Unit normal x (``back`` grows along it).
        ny: Unit normal y.
        ex: Unit lateral x (``offset`` grows along it).
        ey: Unit lateral y.
        level: The passage's level.
    """

    mx: float
    my: float
    nx: float
    ny: float
    ex: float
    ey: float
    level: str | None

    @classmethod
    def of(
        cls,
        passage: Passage,
        normal: tuple[float, float] | None = None,
        level: str | None = None,
    ) -> PassageFrame:
        """The frame with the lateral axis along the segment; ``normal`` defaults to its left."""
        (x0, y0), (x1, y1) = passage.segment
        w = max(passage.width, 1e-6)
        ex, ey = (x1 - x0) / w, (y1 - y0) / w
        nx, ny = normal if normal is not None else (-ey, ex)
        mx, my = passage.midpoint
        return cls(mx, my, nx, ny, ex, ey, level)

    def at(self, back: float, offset: float = 0.0, sign: float = 1.0) -> tuple[float, float]:
        """The point ``back`` metres along the normal and ``offset * sign`` along the side."""
        return (
            self.mx + self.nx * back + self.ex * offset * sign,
            self.my + self.ny * back + self.ey * offset * sign,
        )

    @property
    def along_yaw(self) -> float:
        """The heading of the lateral axis (an obstacle lying across the passage)."""
        return math.atan2(self.ey, self.ex)


def make_obstacle(
    kind: str,
    x: float,
    y: float,
    level: str | None,
    *,
    yaw: float = 0.0,
    size: tuple[float, float, float] | None = None,
    count: int | None = None,
    spread: float | None = None,
    seed: int = 0,
) -> ObstacleSpec:
    """One movable obstacle at ``(x, y)``; unset sizes keep the spec's defaults.

    Raises:
        UserError: ``kind`` is not one of :data:`MOVABLE_KINDS`.
    """
    if kind == "box":
        return BoxSpec(x, y, level, yaw=yaw) if size is None else BoxSpec(x, y, level, size, yaw)
    if kind == "people":
        group: dict[str, Any] = {"seed": seed}
        if count is not None:
            group["count"] = count
        if spread is not None:
            group["spread"] = spread
        return PeopleSpec(x, y, level, **group)
    if kind == "wet_floor_sign":
        return WetFloorSignSpec(x, y, level, yaw)
    raise UserError(f"unknown obstacle kind {kind!r}; choose one of {', '.join(MOVABLE_KINDS)}")


def row_across(
    frame: PassageFrame,
    back: float,
    offsets: Iterable[float],
    *,
    sign: float = 1.0,
    yaw: float | None = None,
) -> list[ObstacleSpec]:
    """Wet-floor signs ``back`` metres along the normal, one per lateral offset.

    They face along the passage (``yaw`` defaults to :attr:`PassageFrame.along_yaw`).
    """
    yaw = frame.along_yaw if yaw is None else yaw
    out: list[ObstacleSpec] = []
    for t in offsets:
        x, y = frame.at(back, float(t), sign)
        out.append(WetFloorSignSpec(x, y, frame.level, yaw))
    return out


def block_passage(
    sim: Simulator, m: OsmAGMap, kind: str, passage: str, *, area: str | None = None
) -> None:
    """Block ``passage`` in the simulator: the benchmark's O-setting obstacle.

    A ``door`` closes the passage's leaf. A ``box`` lies across the opening (0.2 m wider than
    it), ``people`` are three standing in it, and ``wet_floor_sign`` is three signs in a row
    (one sign alone leaves room to squeeze by). Floor obstacles stand on ``area``'s level
    (default: the passage's first area).
    """
    p = m.passage(passage)
    if kind == "door":
        sim.close_passage(p.id)
        return
    level = m.areas[area or p.areas[0]].level
    frame = PassageFrame.of(p, level=level)
    x, y = frame.at(0.0)
    (x0, y0), (x1, y1) = p.segment
    yaw = math.atan2(y1 - y0, x1 - x0)
    if kind == "box":
        size = (p.width + 0.2, 0.6, 0.8)
        sim.add_obstacle(make_obstacle("box", x, y, level, size=size, yaw=yaw))
    elif kind == "people":
        spread = max(p.width, 0.8)
        sim.add_obstacle(make_obstacle("people", x, y, level, count=3, spread=spread, seed=1))
    elif kind == "wet_floor_sign":
        signs = row_across(frame, 0.0, (0.0, 0.3), yaw=yaw)
        signs += row_across(frame, 0.0, (0.3,), sign=-1.0, yaw=yaw)
        for spec in signs:
            sim.add_obstacle(spec)
    else:
        raise UserError(
            f"unknown obstacle kind {kind!r}; choose door or {', '.join(MOVABLE_KINDS)}"
        )


def beside_passage(
    sim: Simulator,
    m: OsmAGMap,
    passage: str,
    *,
    side: float = 1.0,
    area: str | None = None,
    keeps: tuple[tuple[float, float, str | None], tuple[float, float, str | None]] | None = None,
    max_detour_m: float = 1.5,
) -> str | None:
    """A box beside ``passage`` that narrows its approach but leaves the way passable.

    The box (0.5 x 0.4 m, 0.7 m tall) stands 0.8 m before the opening in ``area`` (default:
    the passage's first area), its centre on the jamb at the ``side`` (+1 or -1) end, so it
    juts about 0.25 m into the approach: a robot has to steer round it, and halting there is a
    false halt. With ``keeps`` (start, goal) the box stays only if the geodesic between them
    stays finite and grows by at most ``max_detour_m``; else it is removed again.

    Returns:
        The box's obstacle id, or None when it was not placed.
    """
    p = m.passage(passage)
    a_id = area or p.areas[0]
    level = m.areas[a_id].level
    # The normal pointing into ``area``: towards its centroid from the passage midpoint.
    frame = PassageFrame.of(p, level=level)
    cx, cy = m.areas[a_id].centroid
    if (cx - frame.mx) * frame.nx + (cy - frame.my) * frame.ny < 0:
        frame = PassageFrame.of(p, normal=(-frame.nx, -frame.ny), level=level)
    x, y = frame.at(0.8, p.width / 2.0 + 0.05, side)
    before = sim.geodesic_distance(*keeps) if keeps is not None else 0.0
    spec = make_obstacle("box", x, y, level, size=(0.5, 0.4, 0.7), yaw=frame.along_yaw)
    oid = sim.add_obstacle(spec)
    if keeps is not None:
        start, _ = keeps
        after = sim.geodesic_distance(*keeps)
        on_start = sim.world.collides(start[0], start[1], start[2], sim.robot_radius)
        if on_start or not math.isfinite(after) or after - before > max_detour_m:
            sim.remove_obstacle(oid)
            return None
    return oid


def stands_at(sim: Simulator, area: Area, x: float, y: float) -> bool:
    """Whether ``sim.reset`` accepts a robot at ``(x, y)`` and places it in ``area``.

    The same checks as the reset (no wall or obstacle within the robot's radius, inside an
    area), plus that the smallest area there is ``area`` itself and not one drawn inside it.
    """
    world = sim.world
    level = world.resolve_level(x, y, area.level)
    if world.collides(x, y, level, sim.robot_radius):
        return False
    at = world.area_at(x, y, level)
    return at is not None and at.id == area.id


def standing_point(
    sim: Simulator,
    area: Area,
    near: tuple[float, float] | None = None,
    clearance: float = CLEARANCE_M,
) -> tuple[float, float] | None:
    """A point of ``area`` where the simulator lets the robot stand, nearest ``near``.

    The polygon's own clear point (:func:`clear_point`, ``clearance`` inside the outline) comes
    first. Walls the outline does not show (a smaller area drawn inside it, another area's wall
    crossing it, an injected obstacle) can make that point a wall; then the answer is the free
    cell of the simulator's geodesic grid inside ``area`` nearest ``near`` among those with
    the most room up to ``clearance``. ``None`` when the area has no such cell.
    """
    tx, ty = near if near is not None else area.centroid
    x, y = clear_point(area, tx, ty, clearance)
    if stands_at(sim, area, x, y):
        return (x, y)
    level = sim.world.resolve_level(x, y, area.level)
    grid, free = sim.geodesic.free_mask(level)
    inside = np.zeros(grid.shape, np.uint8)
    grid.fill_polygons(inside, [np.asarray(area.polygon, np.float64)], 1)
    ok = free & (inside > 0)
    if not ok.any():
        return None
    # Room around each free cell (to the nearest blocked one), capped so that any cell with
    # ``clearance`` to spare ranks alike and the nearest of them wins.
    room = cv2.distanceTransform(ok.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    room = np.minimum(room * grid.res, clearance)
    ys, xs = np.nonzero(ok)
    cx = grid.x0 + (xs + 0.5) * grid.res
    cy = grid.y0 + (ys + 0.5) * grid.res
    order = np.lexsort((np.hypot(cx - tx, cy - ty), -room[ys, xs]))
    for k in order[:64]:
        px, py = float(cx[k]), float(cy[k])
        if stands_at(sim, area, px, py):
            return (px, py)
    return None
