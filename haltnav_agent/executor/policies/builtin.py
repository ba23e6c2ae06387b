"""The built-in local policy: a localised robot that steers with its depth camera.

It knows what a robot localised on the osmAG map knows about its snippet: where the target
passage is (:attr:`Snippet.passage_segment`) and where the leg ends (:attr:`Snippet.target`),
relative to its pose. It does not know the injected obstacles, nor the walls: everything in its
way it learns from depth images, which it remembers for the rest of the snippet
(:class:`~haltnav_agent.executor.policies.localmap.LocalMap`).

Each step it (1) marks what the depth image shows, (2) picks a goal: a point ``door_pre_m``
before the passage on its normal, then ``door_post_m`` beyond it, then the target, so it goes
through the opening centred and straight, (3) plans A* over its memory (unseen cells free, cells
near obstacles dear), (4) picks the heading among its 15-degree lattice whose next forward step is
collision-free and gets furthest along the plan, and turns towards it or moves. It stops at the
target or when it makes no progress for ``stuck_steps`` steps; with ``give_up_when_blocked`` also
when it sees the target passage closed or no path in what it has seen.

A :class:`NoiseModel` with a seed turns it into a weaker executor: wrong turns, a drifting belief
of where the passage is, early stops. Given the seed the policy is deterministic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from haltnav_agent.executor.policies.localmap import DepthCamera, LocalMap, obstacle_points
from haltnav_agent.executor.policies.noise import NoiseModel, perturb
from haltnav_agent.executor.policies.recovery import Recovery
from haltnav_agent.types import Action, ActionSpace, Observation, Pose, Snippet

__all__ = ["BuiltinPolicy", "NoiseModel"]

Point = tuple[float, float]


@dataclass
class _Leg:
    """What the policy believes about the running snippet (private)."""

    target: Point
    level: str | None
    door: tuple[Point, Point] | None
    mid: Point = (0.0, 0.0)
    normal: Point = (0.0, 0.0)
    tangent: Point = (0.0, 0.0)
    width: float = 0.0
    passed: bool = False
    approached: bool = False
    off_pad: Point | None = None
    stepped_off: bool = False


class BuiltinPolicy:
    """Depth-steered local policy that knows its target passage but no obstacles.

    Args:
        noise: Deviations that emulate a weaker executor (none by default).
        seed: Seeds the noise draws; defaults to ``noise.seed``.
        action_space: The step sizes the backend executes (VLN-CE by default).
        robot_radius: Collision radius in metres.
        camera: Depth-to-points settings; ``hfov_deg`` comes from each observation and the camera
            height from ``observation.info["camera_height_m"]`` where the backend says it.
        map_resolution: Cell size of the obstacle memory.
        clearance_m: Paths keep this far from obstacles where they can (soft).
        door_pre_m: The approach point before the passage, on its normal.
        door_post_m: The point beyond the passage that ends the crossing.
        stop_fraction: STOP within this fraction of the snippet's arrive radius.
        stuck_steps: STOP after this many steps without getting 0.2 m closer to the goal.
        give_up_when_blocked: STOP as soon as the target passage looks closed or no free way
            is seen. Off by default: a VLN executor does not judge traversability, it keeps
            trying (and bumping) until the halting monitor or its step budget stops it.
        push_when_blocked: When no free way is seen, drive straight at the goal and bump, as
            an off-the-shelf VLN policy does; off, it steers along the straight line where its
            forward check allows and turns in place otherwise.
        pad_leave_m: A snippet to another level that starts this close to its target (the
            level link's pad) first moves this far from it, so that stepping back on rides.
        detour_margin_m: The memory first covers the leg's box plus 3 m; when it holds no way
            to the goal, it grows by this much on every side before the policy gives up or
            pushes, because unseen cells are free and the way round (out of a dead-end room,
            round a wing) often leaves the box.
        rescans: Full-circle re-scans per snippet before it pushes where it sees no free way
            (see :mod:`~haltnav_agent.executor.policies.recovery`); 0 pushes at once.
    """

    name = "builtin"

    def __init__(
        self,
        *,
        noise: NoiseModel | None = None,
        seed: int | None = None,
        action_space: ActionSpace | None = None,
        robot_radius: float = 0.2,
        camera: DepthCamera | None = None,
        map_resolution: float = 0.1,
        clearance_m: float = 0.5,
        door_pre_m: float = 0.7,
        door_post_m: float = 0.5,
        stop_fraction: float = 0.8,
        stuck_steps: int = 60,
        give_up_when_blocked: bool = False,
        push_when_blocked: bool = True,
        pad_leave_m: float = 0.8,
        detour_margin_m: float = 12.0,
        rescans: int = 2,
    ) -> None:
        self.noise = noise or NoiseModel()
        self.seed = seed if seed is not None else self.noise.seed
        self.rng = np.random.default_rng(self.seed)
        self.action_space = action_space or ActionSpace()
        self.robot_radius = robot_radius
        self.camera = camera or DepthCamera()
        self.map_resolution = map_resolution
        self.clearance_m = clearance_m
        self.door_pre_m = door_pre_m
        self.door_post_m = door_post_m
        self.stop_fraction = stop_fraction
        self.stuck_steps = stuck_steps
        self.give_up_when_blocked = give_up_when_blocked
        self.push_when_blocked = push_when_blocked
        self.pad_leave_m = pad_leave_m
        self.detour_margin_m = detour_margin_m
        self.recovery = Recovery(
            max_rescans=rescans,
            turns_per_circle=max(1, round(2.0 * math.pi / self.action_space.turn_rad)),
        )
        self.last_reason = ""
        self._snippet: Snippet | None = None
        self.reset("")

    # ---- LocalPolicy -----------------------------------------------------------------------

    def reset(self, instruction: str) -> None:
        """Forget the previous snippet: its memory, plan and progress."""
        self.instruction = instruction
        self._snippet = None
        self._leg: _Leg | None = None
        self._map = LocalMap(self.map_resolution)
        self._map_level: str | None = None
        self._path: np.ndarray | None = None
        self._path_goal: Point | None = None
        self._path_age = 0
        self._best = math.inf
        self._best_left = math.inf
        self._since_best = 0
        self._blocked_seen = 0
        self._last_action: int | None = None
        self.last_reason = ""
        self.recovery.reset()

    def act(self, observation: Observation, snippet: Snippet) -> Sequence[int]:
        """The next action (one per call)."""
        pose = observation.pose
        if self._snippet != snippet or self._leg is None:
            self._start(snippet, pose)
        leg = self._leg
        assert leg is not None
        action, reason = self._decide(observation, leg, snippet)
        action, reason = perturb(action, reason, self.noise, self.rng)
        self._last_action = action
        self.last_reason = reason
        return [action]

    # ---- per snippet -----------------------------------------------------------------------

    def _start(self, snippet: Snippet, pose: Pose) -> None:
        self._snippet = snippet
        t = (snippet.target.x, snippet.target.y)
        door = snippet.passage_segment
        if self.noise.drift_deg > 0.0:
            ang = math.radians(float(self.rng.uniform(-self.noise.drift_deg, self.noise.drift_deg)))
            t = _rotate(t, (pose.x, pose.y), ang)
            if door is not None:
                door = (
                    _rotate(door[0], (pose.x, pose.y), ang),
                    _rotate(door[1], (pose.x, pose.y), ang),
                )
        leg = _Leg(target=t, level=snippet.target.level, door=door)
        if door is not None:
            (ax, ay), (bx, by) = door
            w = math.hypot(bx - ax, by - ay)
            if w > 1e-6:
                leg.width = w
                leg.mid = ((ax + bx) / 2.0, (ay + by) / 2.0)
                leg.tangent = ((bx - ax) / w, (by - ay) / w)
                n = (-leg.tangent[1], leg.tangent[0])
                side = _dot(_sub(t, leg.mid), n)
                if abs(side) < 0.05:  # target on the door line: cross away from where we start
                    side = -_dot(_sub((pose.x, pose.y), leg.mid), n)
                leg.normal = n if side >= 0.0 else (-n[0], -n[1])
                leg.passed = _dot(_sub((pose.x, pose.y), leg.mid), leg.normal) > 0.15
            else:
                leg.door = None
        self._leg = leg

    def _fresh_map(self, leg: _Leg, pose: Pose) -> None:
        self._map = LocalMap(self.map_resolution)
        self._map_level = pose.level
        self._path = None
        self._grown = False
        pts = [(pose.x, pose.y), leg.target]
        if leg.door is not None:
            pts += [leg.door[0], leg.door[1]]
        pad = 3.0
        self._map.ensure(
            min(p[0] for p in pts) - pad,
            min(p[1] for p in pts) - pad,
            max(p[0] for p in pts) + pad,
            max(p[1] for p in pts) + pad,
        )
        if leg.door is not None:
            # A door is an opening in a wall: a localised robot knows the jambs are there.
            (ax, ay), (bx, by) = leg.door
            tx, ty = leg.tangent
            stub = 0.5
            self._map.mark_segment(
                (ax - tx * 0.05, ay - ty * 0.05), (ax - tx * stub, ay - ty * stub)
            )
            self._map.mark_segment(
                (bx + tx * 0.05, by + ty * 0.05), (bx + tx * stub, by + ty * stub)
            )

    # ---- one step --------------------------------------------------------------------------

    def _decide(self, obs: Observation, leg: _Leg, snippet: Snippet) -> tuple[int, str]:
        pose = obs.pose
        if self._map.occ.size == 0 or pose.level != self._map_level:
            self._fresh_map(leg, pose)
        m = self._map
        m.ensure(pose.x - 3.0, pose.y - 3.0, pose.x + 3.0, pose.y + 3.0)
        cam = self._camera(obs)
        m.integrate(obs.depth, pose, cam)
        if obs.collided and self._last_action == Action.FORWARD:
            self._mark_bump(pose)
        here = (pose.x, pose.y)
        dist_t = math.dist(here, leg.target)
        same_level = leg.level is None or pose.level is None or leg.level == pose.level
        if same_level and dist_t <= snippet.arrive_radius * self.stop_fraction:
            return int(Action.STOP), "at the target"
        if self.recovery.active():
            # Outside the progress count: turning in place to look is not being stuck.
            self._path = None
            return self.recovery.next_action()
        if leg.door is None and not same_level and not leg.stepped_off:
            self._off_the_pad(leg, pose, dist_t)
        if leg.door is not None and not leg.passed:
            s = _dot(_sub(here, leg.mid), leg.normal)
            lat = _dot(_sub(here, leg.mid), leg.tangent)
            if s > 0.1 and abs(lat) < leg.width / 2.0 + 0.3:
                leg.passed = True
            elif self._door_blocked(leg):
                self._blocked_seen += 1
                if self.give_up_when_blocked and self._blocked_seen >= 2:
                    return int(Action.STOP), "the target passage is closed"
            else:
                self._blocked_seen = 0
        goal, tol = self._goal(leg, here)
        # Progress towards the current goal, as the crow flies or, on the way to the door,
        # along the plan (a detour round a dead end first leads away from the goal; through the
        # opening a longer plan is a blocked door); a new goal restarts the count.
        d_goal = math.dist(here, goal)
        along = self._path_goal == goal and not _crossing(leg)
        left = self._plan_left(here) if along else math.inf
        if self._path_goal != goal:
            self._best = self._best_left = math.inf
        if d_goal < self._best - 0.2 or left < self._best_left - 0.2:
            self._best = min(self._best, d_goal)
            self._best_left = min(self._best_left, left)
            self._since_best = 0
        else:
            self._since_best += 1
            if self._since_best >= self.stuck_steps:
                return int(Action.STOP), f"no progress in {self.stuck_steps} steps"
        if not self._plan_ok(here, goal):
            hard = self.robot_radius + 0.05
            path = m.plan(here, goal, hard_m=hard, soft_m=self.clearance_m, goal_tolerance_m=tol)
            if path is None and self._grow_for_detour(leg):
                path = m.plan(
                    here, goal, hard_m=hard, soft_m=self.clearance_m, goal_tolerance_m=tol
                )
            self._path_goal = goal
            self._path_age = 0
            if path is None:
                if self.give_up_when_blocked:
                    self._path = None
                    return int(Action.STOP), "no free way to the goal in what it has seen"
                if self.recovery.can_rescan():
                    self.recovery.start_rescan()
                    self._path = None
                    return self.recovery.next_action()
                # Like an off-the-shelf VLN policy it keeps heading for its goal (and bumps):
                # judging that the way is blocked is the monitor's job, not the executor's.
                if self.push_when_blocked:
                    self._path = None
                    return self._push(pose, goal)
                # Otherwise the straight line is sampled like a grid path so that steering
                # follows it to the blockage.
                n = max(2, int(math.dist(here, goal) / self.map_resolution) + 1)
                path = list(
                    zip(
                        np.linspace(here[0], goal[0], n),
                        np.linspace(here[1], goal[1], n),
                        strict=True,
                    )
                )
            self._path = np.asarray(path, dtype=np.float64)
            new_left = self._plan_left(here)
            if not _crossing(leg) and new_left > self._best_left + 1.0:
                # What it saw made the way longer: following the new plan is progress again.
                self._best_left = new_left
        self._path_age += 1
        return self._steer(obs, cam)

    def _camera(self, obs: Observation) -> DepthCamera:
        c = self.camera
        h = obs.info.get("camera_height_m", c.height_m) if obs.info else c.height_m
        return DepthCamera(
            hfov_deg=obs.hfov_deg,
            height_m=float(h),
            floor_tolerance_m=c.floor_tolerance_m,
            max_height_m=c.max_height_m,
            max_range_m=c.max_range_m,
        )

    def _grow_for_detour(self, leg: _Leg) -> bool:
        """Grow the memory by ``detour_margin_m`` once per level; True when it grew.

        Not while crossing the opening: a way through the door that is not there is a blocked
        door, which the policy pushes at (and the monitor judges), not a reason to go round.
        """
        if self._grown or _crossing(leg) or self.detour_margin_m <= 0.0:
            return False
        self._grown = True
        m, g = self._map, self.detour_margin_m
        h, w = m.occ.shape
        m.ensure(m.x0 - g, m.y0 - g, m.x0 + w * m.res + g, m.y0 + h * m.res + g)
        return True

    def _mark_bump(self, pose: Pose) -> None:
        # A bump means something is there even if the camera missed it (too low, too close).
        r = self.robot_radius + 0.05
        angs = pose.yaw + np.radians([-30.0, -15.0, 0.0, 15.0, 30.0])
        self._map.mark(pose.x + r * np.cos(angs), pose.y + r * np.sin(angs), sticky=True)
        self._path = None

    def _off_the_pad(self, leg: _Leg, pose: Pose, dist_t: float) -> None:
        """Step off a level link's pad the robot stands on, so that it can step on again.

        A lift or stair link takes the robot to the target's level when it steps onto the
        link's pad; a snippet that starts on the pad (a run from inside the lift, whose centre
        the link marks) must leave it first.
        """
        if leg.off_pad is None:
            if dist_t >= self.pad_leave_m:
                leg.stepped_off = True  # not on the pad: walking onto it rides
                return
            dx, dy = pose.x - leg.target[0], pose.y - leg.target[1]
            d = math.hypot(dx, dy)
            if d < 0.05:
                dx, dy, d = math.cos(pose.yaw), math.sin(pose.yaw), 1.0
            k = (self.pad_leave_m + 0.2) / d
            leg.off_pad = (leg.target[0] + dx * k, leg.target[1] + dy * k)
        elif dist_t >= self.pad_leave_m:
            leg.off_pad, leg.stepped_off = None, True

    def _goal(self, leg: _Leg, here: Point) -> tuple[Point, float]:
        """The point to plan to now, and how near it counts when its cell is blocked."""
        if leg.off_pad is not None:
            return leg.off_pad, 0.6
        if leg.door is None or leg.passed:
            return leg.target, 0.6
        mx, my = leg.mid
        nx, ny = leg.normal
        post = (mx + nx * self.door_post_m, my + ny * self.door_post_m)
        if leg.approached:
            return post, 0.2
        pre = (mx - nx * self.door_pre_m, my - ny * self.door_pre_m)
        s = _dot(_sub(here, leg.mid), leg.normal)
        lat = abs(_dot(_sub(here, leg.mid), leg.tangent))
        in_funnel = lat < max(leg.width / 2.0 - self.robot_radius - 0.1, 0.05) and s > -(
            self.door_pre_m + 0.3
        )
        if (
            in_funnel
            or math.dist(here, pre) < 0.3
            or self._map.clearance_at(*pre) < self.robot_radius
        ):
            leg.approached = True
            return post, 0.2
        return pre, 0.4

    def _plan_ok(self, here: Point, goal: Point) -> bool:
        """Whether the current plan still holds (same goal, still free, robot still on it)."""
        path = self._path
        if path is None or self._path_goal != goal or self._path_age >= 25:
            return False
        d = np.hypot(path[:, 0] - here[0], path[:, 1] - here[1])
        i = int(np.argmin(d))
        if d[i] > 0.5:
            return False
        ahead = path[i : i + 40]
        clear = self._map.clearance()
        m = self._map
        cols = np.floor((ahead[:, 0] - m.x0) / m.res).astype(np.intp)
        rows = np.floor((ahead[:, 1] - m.y0) / m.res).astype(np.intp)
        ok = (cols >= 0) & (rows >= 0) & (cols < clear.shape[1]) & (rows < clear.shape[0])
        c = clear[rows[ok], cols[ok]]
        # The first cells may sit near a wall the robot already stands by; judge what is ahead.
        return bool(np.all(c[3:] >= self.robot_radius + 0.05))

    def _plan_left(self, here: Point) -> float:
        """Length of the current plan from its point nearest ``here`` (inf without a plan)."""
        path = self._path
        if path is None or len(path) == 0:
            return math.inf
        d = np.hypot(path[:, 0] - here[0], path[:, 1] - here[1])
        i = int(np.argmin(d))
        seg = np.hypot(np.diff(path[i:, 0]), np.diff(path[i:, 1]))
        return float(d[i] + seg.sum())

    def _push(self, pose: Pose, goal: Point) -> tuple[int, str]:
        """Drive straight at the goal, into whatever is in the way (no free way is left)."""
        bearing = _wrap(math.atan2(goal[1] - pose.y, goal[0] - pose.x) - pose.yaw)
        half = self.action_space.turn_rad / 2.0
        if bearing > half:
            return int(Action.TURN_LEFT), "no free way seen: turning to push at the goal"
        if bearing < -half:
            return int(Action.TURN_RIGHT), "no free way seen: turning to push at the goal"
        return int(Action.FORWARD), "no free way seen: pushing at the goal"

    def _steer(self, obs: Observation, cam: DepthCamera) -> tuple[int, str]:
        """Choose the lattice heading that gets furthest along the plan with a safe step."""
        path = self._path
        assert path is not None
        pose = obs.pose
        seg = np.hypot(np.diff(path[:, 0]), np.diff(path[:, 1]))
        remaining = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])
        turn = self.action_space.turn_rad
        n_turns = max(1, round(math.pi / turn))
        ks = np.arange(-n_turns + 1, n_turns + 1)
        headings = pose.yaw + ks * turn
        f = self.action_space.forward_m
        px = pose.x + f * np.cos(headings)
        py = pose.y + f * np.sin(headings)

        def score(x: np.ndarray, y: np.ndarray) -> np.ndarray:
            d = np.hypot(x[:, None] - path[None, :, 0], y[:, None] - path[None, :, 1])
            j = np.argmin(d, axis=1)
            return np.asarray(remaining[j] + 1.5 * d[np.arange(len(x)), j])

        scores = score(px, py) + 0.03 * np.abs(ks)
        safe = np.array([self._step_safe(pose, float(h), obs, cam) for h in headings])
        if not safe.any():
            return int(Action.TURN_LEFT), "boxed in: turning to look for a gap"
        scores[~safe] = np.inf
        stay = float(score(np.array([pose.x]), np.array([pose.y]))[0])
        k = int(ks[int(np.argmin(scores))])
        if scores.min() >= stay and k == 0:
            # Moving forward would not help and no other heading is better: look around.
            return int(Action.TURN_LEFT), "no heading makes progress: turning"
        if k == 0:
            return int(Action.FORWARD), "following the plan"
        return (
            (int(Action.TURN_LEFT), "turning to the plan")
            if k > 0
            else (
                int(Action.TURN_RIGHT),
                "turning to the plan",
            )
        )

    def _step_safe(self, pose: Pose, heading: float, obs: Observation, cam: DepthCamera) -> bool:
        """Whether a forward step along ``heading`` keeps the robot off what it has seen."""
        f = self.action_space.forward_m
        r = self.robot_radius + 0.05
        m = self._map
        for t in (0.1, 0.175, 0.25):
            s = t / 0.25 * f
            x, y = pose.x + s * math.cos(heading), pose.y + s * math.sin(heading)
            if m.clearance_at(x, y) < r and m.clearance_at(x, y) < m.clearance_at(pose.x, pose.y):
                return False
        if abs(_wrap(heading - pose.yaw)) < 1e-6:
            # The live image is exact where the grid is coarse: check it for the current heading.
            fwd, left = obstacle_points(obs.depth, cam, row_step=4, col_step=2)
            near = np.abs(left) < r
            if near.any():
                reach = fwd[near] - np.sqrt(np.maximum(r * r - left[near] ** 2, 0.0))
                if float(reach.min()) < f:
                    return False
        return True

    def _door_blocked(self, leg: _Leg) -> bool:
        """True when what the robot has seen leaves no gap for its width in the opening."""
        assert leg.door is not None
        m = self._map
        (ax, ay), _ = leg.door
        tx, ty = leg.tangent
        nx, ny = leg.normal
        step = 0.05
        n = int(leg.width / step) + 1
        free_run = best = 0.0
        seen = False
        for i in range(n):
            t = i * step
            if t < 0.12 or t > leg.width - 0.12:
                continue
            x, y = ax + tx * t, ay + ty * t
            occ = any(m.occupied_at(x + nx * o, y + ny * o) for o in (-m.res, 0.0, m.res))
            seen = seen or occ
            free_run = 0.0 if occ else free_run + step
            best = max(best, free_run)
        return seen and best < 2.0 * self.robot_radius + 0.1


def _crossing(leg: _Leg) -> bool:
    """Whether the robot is lined up with the opening and now drives through it."""
    return leg.door is not None and leg.approached and not leg.passed


def _dot(a: Point, b: Point) -> float:
    return a[0] * b[0] + a[1] * b[1]


def _sub(a: Point, b: Point) -> Point:
    return (a[0] - b[0], a[1] - b[1])


def _rotate(p: Point, about: Point, ang: float) -> Point:
    c, s = math.cos(ang), math.sin(ang)
    dx, dy = p[0] - about[0], p[1] - about[1]
    return (about[0] + c * dx - s * dy, about[1] + s * dx + c * dy)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi
