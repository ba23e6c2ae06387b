"""The baseline drive: plan once, run the route's snippets with no monitor and no LLM.

This is what HaltNav improves on. The planner sees the map without the injected obstacles; the
executor runs the route's snippets one after another and the drive ends at the first snippet that
does not arrive (a closed door makes the policy stop, exhaust its budget or bump), with no halt,
no invalidation and no replanning.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

from haltnav_agent.errors import UserError
from haltnav_agent.executor.executor import Executor
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.osmag.placement import clear_point as free_point_near
from haltnav_agent.protocols import Backend, LocalPolicy
from haltnav_agent.types import Pose, SnippetResult, StepEvent

if TYPE_CHECKING:
    from haltnav_agent.planning import Planner
    from haltnav_agent.planning.budget import StepBudget
    from haltnav_agent.planning.route import Route

__all__ = [
    "DriveResult",
    "DriveStatus",
    "drive_route",
    "free_point_near",
    "make_policy",
    "route_start_pose",
    "trajectory_crosses",
]

DriveStatus = Literal["arrived", "halted", "stopped", "budget_exhausted", "failed"]


@dataclass(frozen=True)
class DriveResult:
    """How a baseline drive ended.

    Attributes:
        status: ``arrived`` when every snippet arrived, else the status of the first that did
            not.
        steps: Backend steps over all snippets.
        collisions: Blocked steps over all snippets.
        start_pose: Where the robot started.
        final_pose: Where it ended.
        snippets: The result of each snippet that ran, in order.
        route: The planned route.
        obstacles: Passages closed in the simulator (unknown to the planner).
        message: A short account.
    """

    status: DriveStatus
    steps: int
    collisions: int
    start_pose: Pose
    final_pose: Pose
    snippets: tuple[SnippetResult, ...]
    route: Route
    obstacles: tuple[str, ...] = ()
    message: str = ""

    def passed(self, passage_id: str, m: OsmAGMap) -> bool:
        """True when the trajectory crossed ``passage_id``'s segment."""
        return trajectory_crosses(self.trajectory, m.passage(passage_id).segment)

    @property
    def trajectory(self) -> tuple[Pose, ...]:
        """Every pose of the drive, start included."""
        out: list[Pose] = [self.start_pose]
        for r in self.snippets:
            out.extend(r.trajectory[1:])
        return tuple(out)

    def summary(self, m: OsmAGMap) -> str:
        """A few lines for people: the outcome, then one line per snippet."""
        fp = self.final_pose
        lines = [
            f"{self.status}: {self.message} ({self.steps} steps, {self.collisions} collisions, "
            f"final pose {fp.x:.2f}, {fp.y:.2f} on level {fp.level})"
        ]
        for r in self.snippets:
            to_area = m.areas.get(r.snippet.to_area or "")
            to = to_area.label if to_area is not None else "?"
            lines.append(
                f"  {r.snippet.index}: {r.status:<16} {r.steps:>4} steps {r.collisions:>3} "
                f"coll.  -> {to}: {r.snippet.instruction}"
            )
        if self.obstacles:
            lines.append(f"  closed in the simulator: {', '.join(self.obstacles)}")
        return "\n".join(lines)

    def to_json(self) -> dict[str, Any]:
        """The summary ``haltnav sim drive --json`` prints."""
        return {
            "status": self.status,
            "steps": self.steps,
            "collisions": self.collisions,
            "start_pose": self.start_pose.as_list(),
            "final_pose": self.final_pose.as_list(),
            "message": self.message,
            "obstacles": list(self.obstacles),
            "route": self.route.to_json() | {"areas": list(self.route.areas)},
            "snippets": [
                {
                    "index": r.snippet.index,
                    "status": r.status,
                    "steps": r.steps,
                    "collisions": r.collisions,
                    "target_passage": r.snippet.target_passage,
                    "from_area": r.snippet.from_area,
                    "to_area": r.snippet.to_area,
                    "stop_called": r.stop_called,
                    "final_pose": r.final_pose.as_list(),
                    "message": r.message,
                }
                for r in self.snippets
            ],
        }


def make_policy(spec: str | LocalPolicy | None, *, seed: int | None = 0) -> LocalPolicy:
    """``builtin`` (default), an ``http://`` / ``https://`` policy server URL, or a policy.

    Raises:
        UserError: ``spec`` is neither.
    """
    if spec is None or spec == "builtin":
        from haltnav_agent.executor.policies.builtin import BuiltinPolicy

        return BuiltinPolicy(seed=seed)
    if isinstance(spec, str):
        if spec.startswith(("http://", "https://")):
            from haltnav_agent.executor.policies.http_client import HttpPolicy

            return HttpPolicy(spec)
        raise UserError(f"unknown policy {spec!r}: use 'builtin' or the http:// URL of a server")
    return spec


def route_start_pose(m: OsmAGMap, route: Route) -> Pose:
    """The route's first point (the planner's point of the start area), facing the route.

    The point moves to the nearest one at least 0.45 m from the area's walls when the planner's
    point is closer (representative points of L-shaped corridors can hug a corner). The robot
    faces the first passage's midpoint, or the next route point on one-area routes.
    """
    x, y, level = route.polyline[0]
    area = m.areas.get(route.areas[0]) if route.areas else None
    if area is not None:
        x, y = free_point_near(area, x, y)
    if route.passages:
        fx, fy = m.passage(route.passages[0]).midpoint
    elif len(route.polyline) > 1:
        fx, fy = route.polyline[1][0], route.polyline[1][1]
    else:
        fx, fy = x + 1.0, y
    return Pose(x, y, level, math.atan2(fy - y, fx - x))


def drive_route(
    m: OsmAGMap,
    start: str | Pose,
    goal: str | Pose,
    obstacles: Sequence[str] = (),
    policy: str | LocalPolicy | None = None,
    *,
    backend: Backend | None = None,
    planner: Planner | None = None,
    seed: int | None = 0,
    max_steps: int | None = None,
    budget: StepBudget | None = None,
    on_step: Callable[[StepEvent], None] | None = None,
) -> DriveResult:
    """Plan from ``start`` to ``goal`` and drive the route snippet by snippet (the baseline).

    Args:
        m: The map.
        start: An area id or name, an object, ``x,y[,level]`` (as the planner reads them), or a
            pose (then the robot starts exactly there).
        goal: The same, for the goal.
        obstacles: Passage ids to close with a door in the simulator; the planner does not know.
        policy: ``builtin`` (default), a policy server URL, or a :class:`LocalPolicy`.
        backend: A backend to drive instead of a new built-in simulator (``obstacles`` must then
            be empty: inject them yourself).
        planner: A planner to reuse.
        seed: Seed of the built-in policy.
        max_steps: One step budget for every snippet, overriding ``budget``.
        budget: How each snippet's budget scales with its leg's length (default
            :class:`~haltnav_agent.planning.budget.StepBudget`).
        on_step: Receives every executor step.

    Raises:
        MapError: A start, goal or obstacle is not on the map.
        NoRoute: The planner finds no route.
        UserError: ``obstacles`` given with a foreign backend, or a bad policy spec.
    """
    from haltnav_agent.planning import Planner, snippets_from_route

    for pid in obstacles:
        m.passage(pid)  # an unknown id fails here, naming it, before anything runs
    if backend is None:
        from haltnav_agent.executor.sim import Simulator

        sim = Simulator(m)
        for pid in obstacles:
            sim.close_passage(pid)
        backend = sim
    elif obstacles:
        raise UserError("obstacles can only be injected into the built-in simulator")
    pl = planner or Planner(m)
    route = pl.route(_endpoint(start), _endpoint(goal))
    pose = start if isinstance(start, Pose) else route_start_pose(m, route)
    forward_m = backend.action_space.forward_m
    snippets = snippets_from_route(
        m, route, max_steps=max_steps, budget=budget, forward_m=forward_m
    )
    ex = Executor(backend, make_policy(policy, seed=seed), on_step=on_step)
    ex.reset(pose)
    results: list[SnippetResult] = []
    for snippet in snippets:
        r = ex.run(snippet)
        results.append(r)
        if r.status != "arrived":
            break
    last = results[-1] if results else None
    status: DriveStatus = "arrived" if last is None or last.status == "arrived" else last.status
    if status == "arrived":
        msg = f"arrived after {len(results)} snippet(s)"
    else:
        assert last is not None
        where = f" at passage {last.snippet.target_passage}" if last.snippet.target_passage else ""
        msg = f"snippet {last.snippet.index}{where} ended {last.status}: {last.message}"
    return DriveResult(
        status=status,
        steps=sum(r.steps for r in results),
        collisions=sum(r.collisions for r in results),
        start_pose=pose,
        final_pose=last.final_pose if last else pose,
        snippets=tuple(results),
        route=route,
        obstacles=tuple(obstacles),
        message=msg,
    )


def _endpoint(ref: str | Pose) -> str | tuple[float, float, str | None]:
    # Text goes to the planner as is: it resolves ids, names, objects and "x,y[,level]".
    return (ref.x, ref.y, ref.level) if isinstance(ref, Pose) else ref


def trajectory_crosses(
    trajectory: Sequence[Pose], segment: tuple[tuple[float, float], tuple[float, float]]
) -> bool:
    """True when consecutive poses of ``trajectory`` cross ``segment`` (a passage)."""
    (ax, ay), (bx, by) = segment
    for p, q in zip(trajectory, trajectory[1:], strict=False):
        d1 = (bx - ax) * (p.y - ay) - (by - ay) * (p.x - ax)
        d2 = (bx - ax) * (q.y - ay) - (by - ay) * (q.x - ax)
        d3 = (q.x - p.x) * (ay - p.y) - (q.y - p.y) * (ax - p.x)
        d4 = (q.x - p.x) * (by - p.y) - (q.y - p.y) * (bx - p.x)
        if d1 * d2 < 0.0 and d3 * d4 < 0.0:
            return True
    return False
