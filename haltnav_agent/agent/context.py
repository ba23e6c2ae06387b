"""The state a navigation episode's tools share: map belief, robot, goal, history, counters.

Tools receive this context explicitly (never through globals), the way pydantic-ai passes
``RunContext``. It reaches the simulator only through the executor and the Backend protocol.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

from haltnav_agent.agent.events import EventBus
from haltnav_agent.grounding import Place
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.planning.budget import StepBudget, polyline_length
from haltnav_agent.protocols import ObjectDetector
from haltnav_agent.types import Observation, Pose, SnippetResult

if TYPE_CHECKING:
    from haltnav_agent.executor.executor import Executor
    from haltnav_agent.executor.search import SearchResult
    from haltnav_agent.planning.planner import Planner
    from haltnav_agent.planning.route import Route
    from haltnav_agent.types import Halt

__all__ = [
    "EPISODE_MAX_STEPS",
    "GOAL_RADIUS_M",
    "SNIPPET_STEP_BUDGET",
    "EpisodeGoal",
    "HistoryEntry",
    "NavContext",
    "RouteRequest",
]

# The dispatcher's budgets: NavigatorConfig's defaults, and NavContext's for a context built by
# hand. A dispatched snippet gets at least SNIPPET_STEP_BUDGET steps, more on a long leg (see
# haltnav_agent.planning.budget), capped by what the episode has left.
SNIPPET_STEP_BUDGET = 250
EPISODE_MAX_STEPS = 3000
GOAL_RADIUS_M = 1.5


@dataclass(frozen=True)
class EpisodeGoal:
    """Where the episode must end: the grounded place, carried as such through the episode.

    Attributes:
        query: The goal as the user gave it.
        place: The grounded goal (the planner routes to it as it is).
        point: The goal point ``(x, y, level)`` (an object's or the area's free point).
        alternatives: Candidates to try in turn after this one (``set_goal(candidates=...)``),
            best first; a route that finds none of the goal moves on to the next.
        search_object: The object to search the goal room for, when the map does not say
            where it is (``find_places`` listed rooms to search); ``None`` for a place goal.
    """

    query: str
    place: Place
    point: tuple[float, float, str | None]
    alternatives: tuple[Place, ...] = ()
    search_object: str | None = None

    @property
    def area_id(self) -> str:
        """The goal area."""
        return self.place.area_id

    @property
    def object_name(self) -> str | None:
        """The object named, if any."""
        return self.place.object_name


@dataclass(frozen=True)
class HistoryEntry:
    """One line of the trajectory history H_i: a snippet and how it ended."""

    index: int
    instruction: str
    target_passage: str | None
    status: str
    area_after: str | None
    note: str = ""
    area_name: str | None = None

    def summary(self) -> str:
        """One compact line for the prompt; the area by its name (ids mean little to a model)."""
        via = f" via {self.target_passage}" if self.target_passage else ""
        note = f" ({self.note})" if self.note else ""
        head = f"{self.index}. {self.instruction}{via}"
        return f"{head} -> {self.status}, now in {self.area_name or self.area_after}{note}"


@dataclass(frozen=True)
class RouteRequest:
    """The constraints routes of this episode follow until a call asks for others.

    Attributes:
        via: Places to pass, grounded, in order.
        avoid: Area names, ids or kinds to avoid.
        since: The history length when ``via`` was asked for: areas entered from then on
            count as passing them.
    """

    via: tuple[Place, ...] = ()
    avoid: tuple[str, ...] = ()
    since: int = 0

    def via_left(self, entered: list[str | None]) -> tuple[Place, ...]:
        """The places still to pass after entering ``entered`` (area ids, in order)."""
        left = list(self.via)
        for aid in entered:
            if left and aid in left[0].area_ids:
                left.pop(0)
        return tuple(left)


FinishStatus = Literal["succeeded", "failed"]


@dataclass
class NavContext:
    """Mutable state of one episode, shared by the tools.

    Attributes:
        map: The map (geometry never changes; the belief lives in the planner).
        planner: Route queries and belief updates.
        executor: Runs snippets on the backend with the local policy and the monitor.
        events: The episode's event stream.
        observation: The latest observation.
        goal: The episode goal, once the dispatcher set it (``set_goal``).
        instruction: The user's instruction, verbatim (the dispatcher grounds it).
        candidates: The places the last ``find_places`` listed, by the reference it gave
            each (``set_goal`` takes them as listed, without grounding again).
        searched: ``find_places`` calls so far.
        goal_radius_m: How close to the goal point counts as there for ``finish``.
        snippet_max_steps: One step budget for every snippet (``None``: ``snippet_budget``).
        snippet_budget: Scales a snippet's budget with its leg's planned length.
        max_total_steps: Step budget for the whole episode.
        cancel: Set by the host app to stop the episode cooperatively.
        route_request: The constraints routes follow (the episode's, then the last
            ``get_route`` call's).
        clock: The time belief ages in the model's text are counted to (fixed in snapshots).
        detector: Looks for objects in a search (``dispatch_snippet(mode="search")``).
        search_object: The object the last ``find_places`` listed rooms to search for.
        search_unlisted: Rooms to search for it beyond those that listing held.
        searches: Each room search of the episode, in order.
        object_position: Where the goal object was found ``(x, y, level)``, once found.
    """

    map: OsmAGMap
    planner: Planner
    executor: Executor
    events: EventBus
    observation: Observation
    goal: EpisodeGoal | None = None
    instruction: str = ""
    candidates: dict[str, Place] = field(default_factory=dict)
    searched: int = 0
    goal_radius_m: float = GOAL_RADIUS_M
    snippet_max_steps: int | None = None
    snippet_budget: StepBudget = field(
        default_factory=lambda: StepBudget(min_steps=SNIPPET_STEP_BUDGET)
    )
    max_total_steps: int = EPISODE_MAX_STEPS
    cancel: threading.Event = field(default_factory=threading.Event)
    route_request: RouteRequest = field(default_factory=RouteRequest)
    clock: Callable[[], float] = time.time
    detector: ObjectDetector | None = None
    search_object: str | None = None
    search_unlisted: int = 0
    searches: list[SearchResult] = field(default_factory=list)
    object_position: tuple[float, float, str | None] | None = None
    history: list[HistoryEntry] = field(default_factory=list)
    snippet_results: list[SnippetResult] = field(default_factory=list)
    halts: list[Halt] = field(default_factory=list)
    invalidated: list[str] = field(default_factory=list)
    replans: int = 0
    total_steps: int = 0
    last_route: Route | None = None
    no_route_message: str = ""
    finished: FinishStatus | None = None
    finish_message: str = ""
    _last_area: str | None = None

    @property
    def pose(self) -> Pose:
        """The robot's latest pose."""
        return self.observation.pose

    def robot_area(self) -> str | None:
        """The leaf area the robot is in (the last known one while it stands in a doorway)."""
        p = self.pose
        a = self.map.area_at(p.x, p.y, p.level)
        if a is not None:
            self._last_area = a.id
            return a.id
        if self._last_area is not None:
            return self._last_area
        # Outside every polygon (a doorway at start): take the area with the nearest centroid.
        best: tuple[float, str] | None = None
        for area in self.map.leaf_areas():
            if p.level is not None and area.level not in (None, p.level):
                continue
            cx, cy = area.centroid
            d = math.hypot(cx - p.x, cy - p.y)
            if best is None or d < best[0]:
                best = (d, area.id)
        return best[1] if best else None

    def snippet_steps(self, passage_id: str | None, target: tuple[float, float]) -> int:
        """A snippet's step budget through ``passage_id`` (or to ``target``), episode-capped.

        The leg's length is the planned one where the last route crosses that passage (or ends
        at the goal) from the robot's area; otherwise, for a snippet the model chose off the
        route, 1.5 times the straight distance (corridors seldom bend more).
        """
        left = self.max_total_steps - self.total_steps
        if self.snippet_max_steps is not None:
            return min(self.snippet_max_steps, left)
        p = self.pose
        length = 1.5 * math.hypot(target[0] - p.x, target[1] - p.y)
        route = self.last_route
        if route is not None:
            area = self.robot_area()
            for leg in route.legs:
                if leg.area == area and leg.exit_passage == passage_id:
                    length = polyline_length(leg.polyline)
                    break
        forward_m = self.executor.backend.action_space.forward_m
        return min(self.snippet_budget.steps(length, forward_m), left)

    def distance_to_goal(self) -> float:
        """Planar distance from the robot to the goal point (inf without a goal or off-level)."""
        if self.goal is None:
            return math.inf
        gx, gy, gl = self.goal.point
        p = self.pose
        if gl is not None and p.level is not None and gl != p.level:
            return math.inf
        return math.hypot(gx - p.x, gy - p.y)

    def at_goal(self) -> bool:
        """True when the robot is in the goal area or within the goal radius."""
        if self.goal is None:
            return False
        return (
            self.robot_area() == self.goal.area_id or self.distance_to_goal() <= self.goal_radius_m
        )

    def areas_entered(self, since: int = 0) -> list[str | None]:
        """The areas the snippets from history entry ``since`` on ended in, and the robot's."""
        return [h.area_after for h in self.history[since:]] + [self.robot_area()]

    def backend_failures(self) -> int:
        """Snippets at the end of the episode that a backend failed, in a row."""
        n = 0
        for r in reversed(self.snippet_results):
            if r.backend_error is None:
                break
            n += 1
        return n

    def history_text(self, last: int = 8) -> str:
        """The trajectory history H_i, summarised for the prompt."""
        if not self.history:
            return "no snippets yet"
        lines = [h.summary() for h in self.history[-last:]]
        skipped = len(self.history) - len(lines)
        if skipped > 0:
            lines.insert(0, f"({skipped} earlier snippets omitted)")
        return "\n".join(lines)
