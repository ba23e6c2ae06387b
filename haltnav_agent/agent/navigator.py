"""The ``Navigator`` facade: map + backend + policy + LLM + monitor -> ``run(goal) -> Episode``.

A Navigator is one robot on one map: the belief (closed passages, blocked areas) and the robot's
last observation carry over from one ``run`` to the next, so an app can keep it across turns.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from haltnav_agent.agent.context import (
    EPISODE_MAX_STEPS,
    GOAL_RADIUS_M,
    SNIPPET_STEP_BUDGET,
    NavContext,
    RouteRequest,
)
from haltnav_agent.agent.episode import Episode, EpisodeStatus, object_outcome
from haltnav_agent.agent.events import EpisodeFinished, Event, EventBus, StepTaken
from haltnav_agent.agent.loop import LoopConfig, LoopResult, run_loop
from haltnav_agent.agent.prompts import PromptSet
from haltnav_agent.agent.toolkit import ToolBox
from haltnav_agent.agent.tools import make_toolbox
from haltnav_agent.agent.tools.goal import goal_from
from haltnav_agent.errors import ExecutorError
from haltnav_agent.grounding import Grounding, Place, ground
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.osmag.placement import start_pose
from haltnav_agent.planning.budget import StepBudget
from haltnav_agent.planning.constraints import RouteConstraints, area_kind
from haltnav_agent.protocols import Backend, LLMBackend, LocalPolicy, Monitor, ObjectDetector
from haltnav_agent.types import Observation, Pose

if TYPE_CHECKING:
    from haltnav_agent.planning.planner import Planner

__all__ = ["Navigator", "NavigatorConfig"]


@dataclass(frozen=True)
class NavigatorConfig:
    """Episode-level settings.

    Attributes:
        loop: The dispatcher loop's budgets.
        snippet_max_steps: One step budget for every snippet; ``None`` (default) scales each
            with its leg's planned length by ``snippet_budget``.
        snippet_budget: The scaling rule.
        max_total_steps: Step budget per episode (VLN-CE uses 500 per instruction; door-to-door
            episodes over a building need more).
        goal_radius_m: How close to the goal point counts as arrived for ``finish``.
        prompts_dir: Another prompts folder, for prompt experiments.
        keep_step_events: Keep every step in the episode's event log.
        route: Places every episode's routes pass and areas they avoid, until the dispatcher
            asks for others (``get_route``'s ``via`` and ``avoid``).
    """

    loop: LoopConfig = field(default_factory=LoopConfig)
    snippet_max_steps: int | None = None
    snippet_budget: StepBudget = field(
        default_factory=lambda: StepBudget(min_steps=SNIPPET_STEP_BUDGET)
    )
    max_total_steps: int = EPISODE_MAX_STEPS
    goal_radius_m: float = GOAL_RADIUS_M
    prompts_dir: Path | None = None
    keep_step_events: bool = False
    route: RouteConstraints = field(default_factory=RouteConstraints)


class Navigator:
    """Runs goal-directed episodes with the GGTD loop over a map.

    Args:
        map: The osmAG map.
        backend: The simulator or robot.
        policy: The local policy.
        llm: The dispatcher model (``RouteFollowingLLM`` works with no model at all).
        monitor: The RVH monitor (``None`` disables halting).
        planner: A planner over ``map``; built (with its disk cache) when not given.
        config: Episode settings.
        detector: Looks for objects when the dispatcher searches a room for one the map does
            not place (``None``: no searches).
    """

    def __init__(
        self,
        map: OsmAGMap,
        backend: Backend,
        policy: LocalPolicy,
        llm: LLMBackend,
        monitor: Monitor | None = None,
        *,
        planner: Planner | None = None,
        config: NavigatorConfig | None = None,
        detector: ObjectDetector | None = None,
    ) -> None:
        from haltnav_agent.executor.executor import Executor
        from haltnav_agent.planning.planner import Planner

        self.map = map
        self.backend = backend
        self.policy = policy
        self.llm = llm
        self.monitor = monitor
        self.detector = detector
        self.config = config or NavigatorConfig()
        self.planner = planner or Planner(map)
        self.prompts = PromptSet(self.config.prompts_dir)
        self.toolbox: ToolBox[NavContext] = make_toolbox()
        self.cancel_event = threading.Event()
        self.executor = Executor(backend, policy, monitor=monitor, cancel=self.cancel_event)
        self.observation: Observation | None = None
        self._subscribers: list[Callable[[Event], None]] = []

    def subscribe(self, fn: Callable[[Event], None]) -> None:
        """Receive every event of later episodes."""
        self._subscribers.append(fn)

    def cancel(self) -> None:
        """Ask the running episode to stop (cooperatively, at the next step)."""
        self.cancel_event.set()

    def watch_cancel(self, ctx: NavContext, cancel: threading.Event) -> None:
        """Make ``cancel`` the event that stops ``ctx``'s episode from now on.

        A host serving several requests gives each its own event (``run(cancel=...)`` does so
        for a whole episode), so cancelling one request stops only the work done for it.
        """
        self.cancel_event = ctx.cancel = self.executor.cancel = cancel

    def start_at(self, start: Pose | Place | str) -> Observation:
        """Reset the backend at a pose, a grounded place, or a place given as text.

        A point place starts there facing east; an area (or an object's area) at its free point,
        facing its first passage.

        Raises:
            UnknownArea, AmbiguousArea, UserError: Text that does not ground to one place.
        """
        if isinstance(start, str):
            start = ground(self.map, start).require()
        if isinstance(start, Place):
            if start.point is not None:
                start = Pose(start.point[0], start.point[1], start.level, 0.0)
            else:
                ps = self.map.passages_of(start.area_id)
                start = start_pose(self.map, start.area_id, ps[0].midpoint if ps else None)
        self.observation = self.backend.reset(start)
        return self.observation

    def run(
        self,
        goal: str | Grounding,
        *,
        start: Pose | Place | str | None = None,
        on_event: Callable[[Event], None] | None = None,
        cancel: threading.Event | None = None,
        route: RouteConstraints | None = None,
    ) -> Episode:
        """Navigate to ``goal`` and return the episode; the dispatcher grounds the words.

        Words go to the dispatcher verbatim: grounding is its first job (``find_places``,
        ``set_goal``), so a goal the map does not name is a tool result the model answers (it
        may ask back), not an episode end. The episode ends ``unresolved_goal`` when the model
        searched (``find_places``) and finished with ``success=false`` without setting a goal.

        Args:
            goal: The user's words, or a grounding someone already chose (a person picking
                among candidates): its place is set as the goal and the dispatcher sees its
                words. An unresolved grounding counts as its words.
            start: Where to start; by default the robot stays where the last run left it.
            on_event: Receives this episode's events as they happen.
            cancel: Set it to stop this episode (default: a fresh event :meth:`cancel` sets).
            route: Places to pass and areas to avoid (default: the config's).

        Raises:
            ExecutorError: No start was given and the robot has never been placed.
            UnknownArea, AmbiguousArea, UserError: A place to pass or an area to avoid is not
                in the map.
        """
        ctx = self.open_context(start=start, on_event=on_event, cancel=cancel, route=route)
        start_pose_ = ctx.pose
        words = goal if isinstance(goal, str) else goal.query
        ctx.instruction = words
        if isinstance(goal, Grounding) and goal.place is not None:
            goal_from(ctx, goal)
        loop = run_loop(self.llm, ctx, self.toolbox, self.prompts, words, self.config.loop)
        status = loop.status
        if status == "failed" and ctx.goal is None and ctx.searched:
            # finish(success=false) after find_places and before any goal was set: the model
            # could not ground the words (its message says why, or asks what the user means).
            status = "unresolved_goal"
        elif status == "failed" and ctx.no_route_message:
            # finish(success=false) right after the planner said no route is left.
            status = "no_route"
        return self.close_context(ctx, start_pose_, words, status, loop.message, loop)

    def open_context(
        self,
        *,
        start: Pose | Place | str | None = None,
        on_event: Callable[[Event], None] | None = None,
        cancel: threading.Event | None = None,
        route: RouteConstraints | None = None,
    ) -> NavContext:
        """A fresh episode context at the robot's pose, its event stream wired to subscribers.

        ``run`` uses it; apps whose own model drives the tools (MCP, OpenAI tool calls) use it
        too and then end the episode with :meth:`close_context`. ``cancel`` stops the episode
        when set; by default it gets a fresh event, which :meth:`cancel` sets. ``route``
        (default: the config's) is what the episode's routes pass and avoid.

        Raises:
            ExecutorError: No start was given and the robot has never been placed.
            UnknownArea, AmbiguousArea, UserError: A place to pass or an area to avoid is not
                in the map.
        """
        request = self.route_request(self.config.route if route is None else route)
        if start is not None:
            self.start_at(start)
        if self.observation is None:
            raise ExecutorError("the robot has no pose yet: pass start= (a Pose or an area name)")
        # A fresh event per episode: a cancel meant for an earlier one cannot stop this one.
        self.cancel_event = self.executor.cancel = (
            cancel if cancel is not None else threading.Event()
        )
        bus = EventBus(keep_steps=self.config.keep_step_events)
        for fn in (*self._subscribers, *((on_event,) if on_event else ())):
            bus.subscribe(fn)
        self.executor.on_step = lambda ev: bus.emit(
            StepTaken(ev.step, ev.action, tuple(ev.pose.as_list()), ev.collided)
        )
        return NavContext(
            map=self.map,
            planner=self.planner,
            executor=self.executor,
            events=bus,
            observation=self.observation,
            goal_radius_m=self.config.goal_radius_m,
            snippet_max_steps=self.config.snippet_max_steps,
            snippet_budget=self.config.snippet_budget,
            max_total_steps=self.config.max_total_steps,
            cancel=self.cancel_event,
            route_request=request,
            detector=self.detector,
        )

    def route_request(self, route: RouteConstraints) -> RouteRequest:
        """The grounded request an episode starts with.

        Raises:
            UnknownArea, AmbiguousArea, UserError: A place to pass or an area to avoid is not
                in the map.
        """
        for word in route.avoid:
            if area_kind(word) is None:
                self.planner.avoided_areas(word)
        return RouteRequest(tuple(self.planner.place(v) for v in route.via), route.avoid)

    def close_context(
        self,
        ctx: NavContext,
        start: Pose,
        goal: str,
        status: EpisodeStatus,
        message: str,
        loop: LoopResult | None = None,
    ) -> Episode:
        """End an episode opened with :meth:`open_context`: keep the pose, build the Episode."""
        self.observation = ctx.observation
        lr = loop
        trajectory: list[Pose] = [start]
        for r in ctx.snippet_results:
            trajectory.extend(r.trajectory[1:])
        ep = Episode(
            status=status,
            success=status == "succeeded",
            goal=goal,
            goal_area=ctx.goal.area_id if ctx.goal else None,
            goal_name=ctx.goal.place.name if ctx.goal else None,
            message=message,
            steps=ctx.total_steps,
            snippets=len(ctx.snippet_results),
            halts=len(ctx.halts),
            replans=ctx.replans,
            invalidated=tuple(ctx.invalidated),
            llm_calls=lr.llm_calls if lr else 0,
            prompt_tokens=lr.prompt_tokens if lr else 0,
            completion_tokens=lr.completion_tokens if lr else 0,
            path_length_m=sum(r.path_length_m for r in ctx.snippet_results),
            collisions=sum(r.collisions for r in ctx.snippet_results),
            start_pose=start,
            final_pose=ctx.pose,
            stop_called=bool(ctx.snippet_results and ctx.snippet_results[-1].stop_called),
            trajectory=tuple(trajectory),
            snippet_results=tuple(ctx.snippet_results),
            transcript=lr.transcript if lr else (),
            events=tuple(ctx.events.log),
            belief=self.planner.belief.to_dict(),
            **object_outcome(ctx),
        )
        ctx.events.emit(EpisodeFinished(ep.status, ep.success, ep.message))
        return ep
