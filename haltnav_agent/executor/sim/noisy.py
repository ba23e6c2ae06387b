"""A simulator seen through a world profile: noisy motion, sensors and pose, moving people.

:class:`NoisyBackend` is a :class:`~haltnav_agent.protocols.Backend` over a
:class:`~haltnav_agent.executor.sim.simulator.Simulator`. The robot really moves as the profile's
actuation noise says; what it is told (the observation) is what a real robot has: its odometry
estimate of the pose (drifting, re-localised with a residual error when it passes a door), the
area that estimate lies in, noisy depth and RGB. Everything that reads the observation (the
dispatcher's area membership and ``at_goal``, the policy, the monitor's geometry) therefore works
from the estimate; the benchmark's metrics read :attr:`NoisyBackend.true_trajectory` instead.

Walking people go from door to door on the robot's route and stand in doorways for a while; a
walker that would step onto the robot waits (people give way), and one kept waiting for
``_SIDESTEP_AFTER`` steps steps aside, out of the robot's way, as people do when a robot stands
still in front of them (else a robot that waits for the person and a person who waits for the
robot would stand there for ever). A door can be scheduled to close
when the robot first comes near it (a door closing after the plan was made).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from haltnav_agent.executor.sim.obstacles import ObstacleSpec, PeopleSpec
from haltnav_agent.executor.sim.profiles import (
    Profile,
    get_profile,
    noisy_depth,
    noisy_rgb,
    odometry_increment,
    sample_motion,
)
from haltnav_agent.executor.sim.simulator import Simulator
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.types import Action, ActionSpace, Observation, Pose

__all__ = ["NoisyBackend", "Walker"]

_PERSON_R = 0.26
_SIDESTEP_AFTER = 2  # steps a walker gives way before it steps aside
_SIDESTEP_M = 0.8  # how far aside it steps


@dataclass
class Walker:
    """One walking person (private state, public for tests and reports).

    Attributes:
        x: Position.
        y: Position.
        level: Level.
        waypoints: Passage midpoints still to walk to, in order.
        pause: Steps left standing where it is.
        obstacle_id: Its obstacle in the simulator.
        giving_way: Steps in a row it has waited for the robot.
    """

    x: float
    y: float
    level: str | None
    waypoints: list[tuple[float, float]] = field(default_factory=list)
    pause: int = 0
    obstacle_id: str | None = None
    giving_way: int = 0


class NoisyBackend:
    """A simulator with a world profile applied.

    Args:
        sim: The simulator (its obstacles stay; walkers are added and removed here).
        profile: A :class:`Profile` or a packaged profile's name.
        seed: Seeds every draw.
        route_passages: Passages the walkers walk between (the robot's route); none: no walkers.
    """

    def __init__(
        self,
        sim: Simulator,
        profile: Profile | str = "realistic",
        *,
        seed: int = 0,
        route_passages: Sequence[str] = (),
    ) -> None:
        self.sim = sim
        self.profile = get_profile(profile)
        self.rng = np.random.default_rng(seed)
        self.route_passages = tuple(route_passages)
        self.true_trajectory: list[Pose] = []
        self.fixes = 0
        self.walkers: list[Walker] = []
        self._estimate: Pose | None = None
        self._true_area: str | None = None
        self._gain = 1.0
        self._late_doors: dict[str, float] = {}
        self.closed_late: list[str] = []

    # ---- Backend protocol --------------------------------------------------------------------

    @property
    def action_space(self) -> ActionSpace:
        """The simulator's action space."""
        return self.sim.action_space

    @property
    def map(self) -> OsmAGMap:
        """The simulated map."""
        return self.sim.world.map

    def reset(self, pose: Pose) -> Observation:
        """Put the robot at ``pose`` (known exactly at the start, as a mission starts localised)."""
        self._remove_walkers()
        obs = self.sim.reset(pose)
        self._estimate = obs.pose
        self._true_area = _area(obs)
        self.true_trajectory = [obs.pose]
        self.fixes = 0
        self._gain = 1.0
        self.closed_late = []
        self._spawn_walkers(obs.pose)
        if self.walkers:
            obs = self._render_now()  # the walkers are in the first image too
        return self._view(obs)

    def step(self, action: int) -> Observation:
        """One action, with the profile's motion noise; the walkers move first."""
        before = self.sim.pose
        self._move_walkers(before)
        self._close_late_doors(before)
        act = self.profile.actuation
        motion = None
        if act.multiplier > 0.0 and action in (Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT):
            sp = self.sim.action_space
            fwd = sp.forward_m if action == Action.FORWARD else 0.0
            turn = 0.0 if action == Action.FORWARD else (
                sp.turn_rad if action == Action.TURN_LEFT else -sp.turn_rad
            )  # fmt: skip
            motion = sample_motion(act, fwd, turn, self.rng)
        obs = self.sim.step(action, motion=motion)
        self.true_trajectory.append(obs.pose)
        self._update_estimate(before, obs)
        return self._view(obs)

    # ---- extras ------------------------------------------------------------------------------

    @property
    def pose(self) -> Pose:
        """The robot's pose estimate (what it believes)."""
        assert self._estimate is not None, "reset first"
        return self._estimate

    @property
    def true_pose(self) -> Pose:
        """Where the robot really is."""
        return self.sim.pose

    @property
    def obstacles(self) -> Mapping[str, ObstacleSpec]:
        """The simulator's obstacles (walkers included)."""
        return self.sim.obstacles

    def close_passage_when_near(self, passage_id: str, within_m: float = 3.0) -> None:
        """Close ``passage_id`` once the robot first comes within ``within_m`` of it."""
        self.map.passage(passage_id)  # an unknown id fails now, not mid-episode
        self._late_doors[passage_id] = within_m

    def geodesic_distance(self, start: object, goal: object) -> float:
        """The simulator's geodesic distance (walkers excluded: they move on)."""
        return self.sim.geodesic_distance(start, goal)  # type: ignore[arg-type]

    def finish(self) -> None:
        """Remove the walkers (before the metrics measure geodesics on the static world)."""
        self._remove_walkers()

    def close(self) -> None:
        """Remove the walkers; the simulator stays open (it is shared)."""
        self._remove_walkers()

    # ---- pose estimate -----------------------------------------------------------------------

    def _update_estimate(self, before: Pose, obs: Observation) -> None:
        est = self._estimate
        assert est is not None
        after = obs.pose
        odo = self.profile.odometry
        area = _area(obs)
        if not odo.drifts:
            self._estimate = after
        elif after.level != before.level:
            # A lift or stair ride: the robot knows its floor and re-localises on arrival.
            self._estimate = self._fix(after)
        elif area is not None and self._true_area is not None and area != self._true_area:
            # Passing a door: the doorway is a landmark the robot re-localises against.
            self._estimate = self._fix(after)
        else:
            dx, dy = after.x - before.x, after.y - before.y
            dyaw = math.remainder(after.yaw - before.yaw, 2 * math.pi)
            ex, ey, eyaw = odometry_increment(odo, dx, dy, dyaw, before.yaw, self.rng)
            # The increment is measured in the robot's frame, so it turns with the estimate.
            c = math.cos(est.yaw - before.yaw)
            s = math.sin(est.yaw - before.yaw)
            self._estimate = Pose(
                est.x + c * ex - s * ey, est.y + s * ex + c * ey, after.level,
                math.remainder(est.yaw + eyaw, 2 * math.pi),
            )  # fmt: skip
        if area is not None:
            self._true_area = area

    def _fix(self, truth: Pose) -> Pose:
        odo = self.profile.odometry
        self.fixes += 1
        return Pose(
            truth.x + float(self.rng.normal(0.0, odo.fix_sigma_m)),
            truth.y + float(self.rng.normal(0.0, odo.fix_sigma_m)),
            truth.level,
            math.remainder(
                truth.yaw + math.radians(float(self.rng.normal(0.0, odo.fix_sigma_deg))),
                2 * math.pi,
            ),
        )

    # ---- what the robot is told --------------------------------------------------------------

    def _render_now(self) -> Observation:
        pose = self.sim.pose
        frame = self.sim.render(pose)
        area = self.sim.world.area_at(pose.x, pose.y, pose.level)
        return Observation(
            rgb=frame.rgb, depth=frame.depth, pose=pose, collided=False, step=0,
            hfov_deg=self.sim.camera.hfov_deg,
            info={"level_changed": False, "area": area.id if area else None,
                  "camera_height_m": self.sim.camera.height_m},
        )  # fmt: skip

    def _view(self, obs: Observation) -> Observation:
        est = self.pose
        prof = self.profile
        rgb_noise = prof.rgb
        if rgb_noise.exposure_step > 0.0:
            lo, hi = rgb_noise.exposure_range
            self._gain = float(
                np.clip(
                    self._gain * math.exp(self.rng.normal(0.0, rgb_noise.exposure_step)), lo, hi
                )
            )
        cam = self.sim.camera
        focal = cam.width / 2.0 / math.tan(math.radians(cam.hfov_deg) / 2.0)
        depth = noisy_depth(obs.depth, obs.rgb, prof.depth, focal, self.rng)
        rgb = obs.rgb
        if rgb_noise.sigma > 0.0 or self._gain != 1.0:
            rgb = noisy_rgb(obs.rgb, rgb_noise, self._gain, self.rng)
        area = self.sim.world.area_at(est.x, est.y, est.level)
        info = dict(obs.info or {})
        info["area"] = area.id if area is not None else None
        return replace(obs, rgb=rgb, depth=depth, pose=est, info=info)

    # ---- the world's own events --------------------------------------------------------------

    def _route_points(self) -> list[tuple[float, float, str | None]]:
        pts = []
        for pid in self.route_passages:
            p = self.map.passages.get(pid)
            if p is None:
                continue
            lvl = p.level if p.level is not None else self.map.areas[p.areas[0]].level
            pts.append((p.midpoint[0], p.midpoint[1], lvl))
        return pts

    def _spawn_walkers(self, robot: Pose) -> None:
        n = self.profile.world.walking_people
        pts = [p for p in self._route_points() if p[2] == robot.level or robot.level is None]
        if n <= 0 or len(pts) < 1:
            return
        for i in range(n):
            a = pts[int(self.rng.integers(len(pts)))]
            # Start a little off the doorway, walking towards the others along the route.
            order = [(p[0], p[1]) for p in pts if (p[0], p[1]) != (a[0], a[1])]
            if self.rng.random() < 0.5:
                order.reverse()
            w = Walker(a[0], a[1], a[2], waypoints=order or [(a[0], a[1])])
            if self._free_for_person(w.x, w.y, w.level, robot):
                self._place(w, i)
                self.walkers.append(w)

    def _free_for_person(self, x: float, y: float, level: str | None, robot: Pose) -> bool:
        gap = self.sim.robot_radius + _PERSON_R + 0.15
        return robot.level != level or math.hypot(x - robot.x, y - robot.y) > gap

    def _place(self, w: Walker, i: int) -> None:
        if w.obstacle_id is not None:
            self.sim.remove_obstacle(w.obstacle_id)
        spec = PeopleSpec(w.x, w.y, w.level, count=1, spread=0.0, seed=17 + i)
        w.obstacle_id = self.sim.add_obstacle(spec, obstacle_id=f"walker-{i}")

    def _move_walkers(self, robot: Pose) -> None:
        wv = self.profile.world
        stride = wv.walk_speed_m_s * wv.step_seconds
        for i, w in enumerate(self.walkers):
            if w.pause > 0:
                w.pause -= 1
                continue
            if not w.waypoints:
                w.waypoints = self._walk_back(w.level)
                if not w.waypoints:
                    continue
            tx, ty = w.waypoints[0]
            d = math.hypot(tx - w.x, ty - w.y)
            k = 1.0 if d <= stride else stride / d
            nx, ny = w.x + (tx - w.x) * k, w.y + (ty - w.y) * k
            if not self._free_for_person(nx, ny, w.level, robot):
                w.giving_way += 1  # gives way to the robot, then steps aside
                if w.giving_way >= _SIDESTEP_AFTER and self._step_aside(w, i, robot, tx, ty):
                    w.giving_way = 0
                continue
            w.giving_way = 0
            w.x, w.y = nx, ny
            if k == 1.0:
                w.waypoints.pop(0)
                w.pause = wv.doorway_pause_steps  # stands in the doorway for a while
            self._place(w, i)

    def _walk_back(self, level: str | None) -> list[tuple[float, float]]:
        """A walker's next round: the route's doors on its level in reverse order.

        With a single door it walks through it between the centres of the two areas it joins
        (standing in it for ever would be a blockage, not a walker).
        """
        pts = [(p[0], p[1]) for p in self._route_points() if p[2] == level]
        if len(pts) != 1:
            return pts[::-1]
        door = next(
            (self.map.passages[pid] for pid in self.route_passages if pid in self.map.passages
             and (self.map.passages[pid].midpoint == pts[0])),
            None,
        )  # fmt: skip
        if door is None or len(door.areas) < 2:
            return pts
        a, b = (self.map.areas[x].centroid for x in door.areas[:2])
        return [a, pts[0], b, pts[0]]

    def _step_aside(self, w: Walker, i: int, robot: Pose, tx: float, ty: float) -> bool:
        """Move ``w`` sideways off its line to ``(tx, ty)``, to whichever side is free."""
        d = math.hypot(tx - w.x, ty - w.y)
        if d < 1e-6 or w.obstacle_id is None:
            return False
        ux, uy = -(ty - w.y) / d, (tx - w.x) / d  # left of its heading
        self.sim.remove_obstacle(w.obstacle_id)  # so it does not collide with itself
        w.obstacle_id = None
        moved = False
        for side in (1.0, -1.0):
            x, y = w.x + side * _SIDESTEP_M * ux, w.y + side * _SIDESTEP_M * uy
            if self._free_for_person(x, y, w.level, robot) and not self.sim.world.collides(
                x, y, w.level, _PERSON_R
            ):
                w.x, w.y, moved = x, y, True
                break
        self._place(w, i)
        return moved

    def _remove_walkers(self) -> None:
        for w in self.walkers:
            if w.obstacle_id is not None and w.obstacle_id in self.sim.obstacles:
                self.sim.remove_obstacle(w.obstacle_id)
        self.walkers = []

    def _close_late_doors(self, robot: Pose) -> None:
        for pid, within in list(self._late_doors.items()):
            mx, my = self.map.passage(pid).midpoint
            if math.hypot(mx - robot.x, my - robot.y) <= within:
                self.sim.close_passage(pid)
                self.closed_late.append(pid)
                del self._late_doors[pid]


def _area(obs: Observation) -> str | None:
    a = obs.info.get("area") if obs.info else None
    return a if isinstance(a, str) else None


def route_passages(m: OsmAGMap, areas: Iterable[str]) -> list[str]:
    """The passages between consecutive areas of a route (first passage found for each pair)."""
    seq = list(areas)
    out = []
    for a, b in zip(seq, seq[1:], strict=False):
        for p in m.passages_of(a):
            if b in p.areas:
                out.append(p.id)
                break
    return out
