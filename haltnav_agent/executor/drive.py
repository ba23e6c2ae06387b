"""Drive given snippets one after another with a local policy, no monitor and no LLM.

The executor never plans: the baseline drive of ``haltnav sim drive`` (plan once, then run the
route's snippets, see :func:`haltnav_agent.agent.compose.drive_route`) plans in the composition
layer and hands the snippets here. The drive ends at the first snippet that does not arrive (a
closed door makes the policy stop, exhaust its budget or bump), with no halt, no invalidation
and no replanning.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

from haltnav_agent.executor.executor import Executor
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.osmag.placement import clear_point as free_point_near
from haltnav_agent.protocols import Backend, LocalPolicy
from haltnav_agent.types import Pose, Snippet, SnippetResult, StepEvent

if TYPE_CHECKING:
    from haltnav_agent.planning.route import Route

__all__ = [
    "DriveRun",
    "DriveStatus",
    "drive_snippets",
    "free_point_near",
    "route_start_pose",
    "trajectory_crosses",
]

DriveStatus = Literal["arrived", "halted", "stopped", "budget_exhausted", "failed"]


@dataclass(frozen=True)
class DriveRun:
    """How a drive over fixed snippets ended.

    Attributes:
        status: ``arrived`` when every snippet arrived, else the status of the first that did
            not.
        steps: Backend steps over all snippets.
        collisions: Blocked steps over all snippets.
        start_pose: Where the robot started.
        final_pose: Where it ended.
        snippets: The result of each snippet that ran, in order.
        message: A short account.
    """

    status: DriveStatus
    steps: int
    collisions: int
    start_pose: Pose
    final_pose: Pose
    snippets: tuple[SnippetResult, ...]
    message: str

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


def drive_snippets(
    backend: Backend,
    policy: LocalPolicy,
    start: Pose,
    snippets: Sequence[Snippet],
    *,
    max_steps: int | None = None,
    on_step: Callable[[StepEvent], None] | None = None,
) -> DriveRun:
    """Run ``snippets`` in order from ``start`` until one does not arrive.

    Args:
        backend: The robot or simulator.
        policy: The local policy.
        start: Where the robot is placed first.
        snippets: The legs to drive.
        max_steps: Step budget per snippet, overriding each snippet's.
        on_step: Receives every executor step.
    """
    ex = Executor(backend, policy, on_step=on_step)
    ex.reset(start)
    results: list[SnippetResult] = []
    for snippet in snippets:
        r = ex.run(snippet, max_steps=max_steps)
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
    return DriveRun(
        status=status,
        steps=sum(r.steps for r in results),
        collisions=sum(r.collisions for r in results),
        start_pose=start,
        final_pose=last.final_pose if last else start,
        snippets=tuple(results),
        message=msg,
    )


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


# Old names that moved to the composition layer, which sits above the executor: resolved by
# name on first use (a plugin-style reference, not an import), for code written against them.
_MOVED = {
    "DriveResult": "haltnav_agent.agent.compose:DriveResult",
    "drive_route": "haltnav_agent.agent.compose:drive_route",
    "make_policy": "haltnav_agent.agent.compose:build_policy",
}


def __getattr__(name: str) -> Any:
    if name in _MOVED:
        module, _, attr = _MOVED[name].partition(":")
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
