"""The built-in simulator: a :class:`~haltnav_agent.protocols.Backend` made from an osmAG map.

Motion and collisions come from :class:`World`; images from a renderer picked by name from
:data:`RENDERERS` (``numpy`` by default, ``pybullet`` with the ``[pybullet]`` extra); geodesic
distances from :class:`GeodesicGrid`. Obstacles injected here exist only in the simulator.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping

from haltnav_agent.errors import ExecutorError, UserError
from haltnav_agent.executor.sim.camera import Camera, Frame, Renderer
from haltnav_agent.executor.sim.geodesic import GeodesicGrid, PointLike
from haltnav_agent.executor.sim.obstacles import ObstacleSpec
from haltnav_agent.executor.sim.profiles import MotionSample
from haltnav_agent.executor.sim.world import World
from haltnav_agent.osmag.model import MapObject, OsmAGMap, level_sort_key
from haltnav_agent.registry import RENDERERS
from haltnav_agent.types import Action, ActionSpace, Observation, Pose

__all__ = ["RENDERERS", "Simulator"]

_SUPPORTED = (Action.STOP, Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT)


def _load_renderer(name: str, world: World, camera: Camera) -> Renderer:
    renderer: Renderer = RENDERERS.build(name, world, camera)
    return renderer


class Simulator:
    """A simulated robot on an osmAG map.

    Args:
        osm_map: The map to build the world from.
        renderer: ``numpy`` or ``pybullet`` (see :data:`RENDERERS`).
        width: Image width.
        height: Image height.
        hfov_deg: Horizontal field of view.
        camera_height: Camera height above the floor, metres.
        action_space: Step sizes and accepted codes (STOP, FORWARD, TURN_LEFT, TURN_RIGHT;
            the camera cannot tilt, so LOOK_UP/LOOK_DOWN are refused).
        robot_radius: The robot is a disc of this radius.
        sliding: Slide along walls on contact instead of stopping.
        max_depth: Depth beyond this reads 0.
        grid_resolution: Cell size of the geodesic grid.
        objects: The objects in the world (see :class:`World`); ``None``: the map's own.
        object_seed: Seed for placing objects the map lists without a position.
    """

    def __init__(
        self,
        osm_map: OsmAGMap,
        *,
        renderer: str = "numpy",
        width: int = 320,
        height: int = 240,
        hfov_deg: float = 79.0,
        camera_height: float = 0.88,
        action_space: ActionSpace | None = None,
        robot_radius: float = 0.2,
        sliding: bool = False,
        max_depth: float = 10.0,
        grid_resolution: float = 0.1,
        objects: tuple[MapObject, ...] | None = None,
        object_seed: int = 0,
    ) -> None:
        space = action_space or ActionSpace()
        unsupported = sorted(set(space.allowed) - {int(a) for a in _SUPPORTED})
        if unsupported:
            raise UserError(
                f"the built-in simulator supports actions 0-3 (STOP, FORWARD, TURN_LEFT, "
                f"TURN_RIGHT); action_space.allowed has {unsupported}"
            )
        if robot_radius <= 0.0:
            raise UserError(f"robot_radius must be positive, got {robot_radius}")
        self._space = space
        self.robot_radius = robot_radius
        self.sliding = sliding
        self.world = World(osm_map, objects=objects, object_seed=object_seed)
        self.camera = Camera(width, height, hfov_deg, camera_height, max_depth)
        self.renderer: Renderer = _load_renderer(renderer, self.world, self.camera)
        self.geodesic = GeodesicGrid(self.world, resolution=grid_resolution, radius=robot_radius)
        self._pose: Pose | None = None
        self._steps = 0
        self._bias = 1
        self._rode: str | None = None

    # ---- Backend protocol --------------------------------------------------------------------

    @property
    def action_space(self) -> ActionSpace:
        """The accepted action codes and step sizes."""
        return self._space

    def reset(self, pose: Pose) -> Observation:
        """Teleport the robot to ``pose``.

        Raises:
            UserError: The level is not in the map, or the robot would stand in a wall or an
                obstacle, or outside every area.
        """
        level = self.world.resolve_level(pose.x, pose.y, pose.level)
        placed = Pose(float(pose.x), float(pose.y), level, float(pose.yaw))
        where = f"({placed.x:.2f}, {placed.y:.2f}) on level {level}"
        if self.world.collides(placed.x, placed.y, level, self.robot_radius):
            raise UserError(
                f"cannot reset at {where}: a robot of radius {self.robot_radius} m there touches "
                f"a wall or an obstacle"
            )
        if self.world.area_at(placed.x, placed.y, level) is None:
            raise UserError(f"cannot reset at {where}: the point is not inside any area")
        self._pose = placed
        self._steps = 0
        self._rode = None
        return self._observe(collided=False, info={"level_changed": False})

    def step(self, action: int, *, motion: MotionSample | None = None) -> Observation:
        """Execute one action.

        Args:
            action: The action code.
            motion: What a FORWARD or turn really does (actuation noise, see
                :func:`~haltnav_agent.executor.sim.profiles.sample_motion`); None: exactly the
                commanded step.

        Raises:
            UserError: ``action`` is not in ``action_space.allowed``.
            ExecutorError: Called before :meth:`reset`.
        """
        pose = self._require_pose()
        try:
            code: int | None = operator.index(action)
        except TypeError:
            code = None
        if code is None or code not in self._space.allowed or isinstance(action, bool):
            raise UserError(
                f"action {action!r} is not allowed; allowed codes are "
                f"{', '.join(map(str, self._space.allowed))}"
            )
        collided = False
        info: dict[str, object] = {"level_changed": False}
        if motion is not None and code in (Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT):
            collided, info = self._noisy_move(pose, motion, is_turn=code != Action.FORWARD)
        elif code == Action.FORWARD:
            res = self.world.move(
                pose,
                self._space.forward_m,
                self.robot_radius,
                sliding=self.sliding,
                bias=self._bias,
                rode=self._rode,
            )
            self._rode = res.rode
            collided = res.collided
            if res.level_changed:
                up = level_sort_key(res.pose.level) > level_sort_key(pose.level)
                self._bias = 1 if up else -1
            info = {"level_changed": res.level_changed, "move": res.status}
            if res.passage_id is not None:
                info["via_passage"] = res.passage_id
            self._pose = res.pose
        elif code in (Action.TURN_LEFT, Action.TURN_RIGHT):
            turn = self._space.turn_rad if code == Action.TURN_LEFT else -self._space.turn_rad
            yaw = math.remainder(pose.yaw + turn, 2.0 * math.pi)
            self._pose = Pose(pose.x, pose.y, pose.level, yaw)
        self._steps += 1
        return self._observe(collided=collided, info=info)

    # ---- extras ------------------------------------------------------------------------------

    @property
    def pose(self) -> Pose:
        """The robot's pose (raises :class:`ExecutorError` before the first reset)."""
        return self._require_pose()

    def render(self, pose: Pose) -> Frame:
        """The view from any pose, without moving the robot (the level is resolved)."""
        level = self.world.resolve_level(pose.x, pose.y, pose.level)
        return self.renderer.render(Pose(pose.x, pose.y, level, pose.yaw))

    @property
    def obstacles(self) -> Mapping[str, ObstacleSpec]:
        """Injected obstacles by id."""
        return self.world.obstacles

    def add_obstacle(self, spec: ObstacleSpec, *, obstacle_id: str | None = None) -> str:
        """Inject an obstacle (see :meth:`World.add_obstacle`); returns its id."""
        return self.world.add_obstacle(spec, obstacle_id=obstacle_id)

    def remove_obstacle(self, obstacle_id: str) -> None:
        """Remove an injected obstacle."""
        self.world.remove_obstacle(obstacle_id)

    def close_passage(self, passage_id: str) -> str:
        """Put a closed door on a passage; returns the obstacle id."""
        return self.world.close_passage(passage_id)

    def geodesic_distance(self, start: PointLike, goal: PointLike) -> float:
        """Shortest path length in metres on the current traversable grid (``inf``: none)."""
        return self.geodesic.distance(start, goal)

    def close(self) -> None:
        """Release the renderer."""
        self.renderer.close()

    def __enter__(self) -> Simulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- internals ---------------------------------------------------------------------------

    def _noisy_move(
        self, pose: Pose, motion: MotionSample, *, is_turn: bool
    ) -> tuple[bool, dict[str, object]]:
        """Translate by ``motion`` in the body frame (walls stop it), then turn by its yaw."""
        info: dict[str, object] = {"level_changed": False}
        dist = math.hypot(motion.along, motion.lateral)
        collided = False
        moved = pose
        if dist > 1e-9:
            heading = pose.yaw + math.atan2(motion.lateral, motion.along)
            res = self.world.move(
                Pose(pose.x, pose.y, pose.level, heading), dist, self.robot_radius,
                sliding=self.sliding, bias=self._bias, rode=self._rode,
            )  # fmt: skip
            if not (is_turn and res.collided):  # a turn's small slip never bumps (habitat)
                self._rode = res.rode
                collided = res.collided
                if res.level_changed:
                    up = level_sort_key(res.pose.level) > level_sort_key(pose.level)
                    self._bias = 1 if up else -1
                    info["level_changed"] = True
                info["move"] = res.status
                if res.passage_id is not None:
                    info["via_passage"] = res.passage_id
                moved = res.pose
        yaw = math.remainder(pose.yaw + motion.yaw, 2.0 * math.pi)
        self._pose = Pose(moved.x, moved.y, moved.level, yaw)
        return collided, info

    def _require_pose(self) -> Pose:
        if self._pose is None:
            raise ExecutorError("the simulator has no robot yet: call reset(pose) first")
        return self._pose

    def _observe(self, *, collided: bool, info: dict[str, object]) -> Observation:
        pose = self._require_pose()
        frame = self.renderer.render(pose)
        area = self.world.area_at(pose.x, pose.y, pose.level)
        info["area"] = area.id if area is not None else None
        # Depth-steered policies need the camera height to tell floor from obstacles.
        info["camera_height_m"] = self.camera.height_m
        return Observation(
            rgb=frame.rgb,
            depth=frame.depth,
            pose=pose,
            collided=collided,
            step=self._steps,
            hfov_deg=self.camera.hfov_deg,
            info=info,
        )
