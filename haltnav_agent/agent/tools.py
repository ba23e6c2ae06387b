"""The navigation tools the dispatcher drives: typed functions over a :class:`NavContext`.

Each tool takes a pydantic argument model and returns a :class:`ToolOutput` with a status and a
compact text. Map ids in arguments are checked against the map; a bad id is an error result
that lists what would be valid, so the model can correct itself.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from haltnav_agent.agent.context import EpisodeGoal, HistoryEntry, NavContext
from haltnav_agent.agent.events import (
    HaltRaised,
    MapUpdated,
    Replanned,
    SnippetDispatched,
    SnippetEnded,
)
from haltnav_agent.agent.goals import resolve_goal
from haltnav_agent.agent.placement import goal_point, snippet_through, snippet_to_point
from haltnav_agent.agent.toolkit import Tool, ToolBox, ToolOutput
from haltnav_agent.errors import NoRoute, ToolRetry
from haltnav_agent.osmag.text import render_subgraph

__all__ = ["NAV_TOOLS", "make_toolbox", "set_goal"]


class _Args(BaseModel):
    model_config = ConfigDict(extra="forbid")


# ---- query_osmag_subgraph ---------------------------------------------------------------------


class SubgraphArgs(_Args):
    """Arguments of query_osmag_subgraph."""

    center: str = Field("robot", description='An area name or id, or "robot".')
    hops: int = Field(2, ge=0, le=4, description="Passage hops around the center (0-4).")


class SubgraphOutput(ToolOutput):
    """The areas and passages around a place."""

    center: str = ""
    text: str = ""
    areas: list[str] = Field(default_factory=list)
    passages: list[str] = Field(default_factory=list)

    def to_text(self) -> str:
        """The rendered neighbourhood."""
        return self.text


def _closed(ctx: NavContext) -> set[str]:
    return set(ctx.planner.belief.closed)


def query_osmag_subgraph(ctx: NavContext, args: SubgraphArgs) -> SubgraphOutput:
    """Show the areas, passages (ids, state, cost from the robot) and objects around a place.

    Use it first to see where the robot is and which doors lead on.
    """
    robot_area = ctx.robot_area()
    center = robot_area if args.center.strip().lower() == "robot" else None
    if center is None:
        center = ctx.map.find_area(args.center).id
    if center is None:
        raise ToolRetry("the robot's area is unknown; give an area name as center")
    p = ctx.pose
    costs_from = getattr(ctx.planner, "passage_costs_from", None)
    costs = costs_from((p.x, p.y, p.level)) if costs_from is not None else None
    view = render_subgraph(
        ctx.map,
        center,
        args.hops,
        robot_area=robot_area,
        closed_passages=_closed(ctx),
        blocked_areas=set(ctx.planner.belief.blocked_areas),
        passage_costs=costs,
        goal_area=ctx.goal.area_id if ctx.goal else None,
    )
    return SubgraphOutput(
        status="ok",
        center=center,
        text=view.text,
        areas=list(view.area_ids),
        passages=list(view.passage_ids),
    )


# ---- get_route / replan -----------------------------------------------------------------------


class RouteArgs(_Args):
    """Arguments of get_route."""

    goal: str = Field(description="An area name or id, an object name, or 'x,y[,level]'.")


class RouteOutput(ToolOutput):
    """A route from the robot, or why there is none."""

    status: Literal["ok", "no_route", "error"]
    goal: str = ""
    areas: list[str] = Field(default_factory=list)
    area_names: list[str] = Field(default_factory=list)
    passages: list[str] = Field(default_factory=list)
    cost_m: float | None = None
    next_passage: str | None = None
    next_area: str | None = None
    goal_object: str | None = None
    message: str = ""

    def to_text(self) -> str:
        """One line: the areas with the passage ids between them, the cost, the next step."""
        if self.status != "ok":
            return f"NO ROUTE to {self.goal}: {self.message}"
        parts = [self.area_names[0]] if self.area_names else []
        for pid, name in zip(self.passages, self.area_names[1:], strict=False):
            parts.append(f"-[{pid}]-> {name}")
        nxt = (
            f"next: dispatch through passage {self.next_passage} to {self.next_area}"
            if self.next_passage
            else "next: the goal is in this area; dispatch with goal"
        )
        return f"route to {self.goal}: {' '.join(parts)}; {self.cost_m:.1f} m; {nxt}"


def set_goal(ctx: NavContext, query: str) -> EpisodeGoal:
    """Resolve ``query`` and make it the episode goal.

    Raises:
        ToolRetry: The goal is unknown or ambiguous (the message says how to fix it).
    """
    res = resolve_goal(ctx.map, query)
    if res.status != "resolved" or res.area_id is None:
        raise ToolRetry(f"goal {query!r}: {res.message}")
    point = res.point or goal_point(ctx.planner, res.area_id, res.object_name)
    goal = EpisodeGoal(query=query, area_id=res.area_id, point=point, object_name=res.object_name)
    ctx.goal = goal
    return goal


def _route_to(ctx: NavContext, goal: EpisodeGoal) -> RouteOutput:
    try:
        p = ctx.pose
        route = ctx.planner.route((p.x, p.y, p.level), goal.point)
    except NoRoute as exc:
        ctx.last_route = None
        ctx.no_route_message = exc.message
        return RouteOutput(status="no_route", goal=goal.query, message=exc.message)
    ctx.last_route = route
    ctx.no_route_message = ""
    names = [ctx.map.areas[a].label for a in route.areas]
    return RouteOutput(
        status="ok",
        goal=goal.query,
        areas=list(route.areas),
        area_names=names,
        passages=list(route.passages),
        cost_m=round(route.cost_m, 2),
        next_passage=route.passages[0] if route.passages else None,
        next_area=names[1] if len(names) > 1 else None,
        goal_object=goal.object_name,
    )


def get_route(ctx: NavContext, args: RouteArgs) -> RouteOutput:
    """Get the current best route from the robot to a goal; it also sets the episode goal.

    The route lists the areas and the passage ids between them, with its cost in metres.
    """
    goal = ctx.goal if ctx.goal is not None and ctx.goal.query == args.goal else None
    if goal is None:
        goal = set_goal(ctx, args.goal)
    return _route_to(ctx, goal)


class NoArgs(_Args):
    """No arguments."""


def replan(ctx: NavContext, args: NoArgs) -> RouteOutput:
    """Compute a fresh route to the episode goal over the updated map, or say there is none."""
    del args
    if ctx.goal is None:
        raise ToolRetry("no goal yet: call get_route with the goal first")
    ctx.replans += 1
    out = _route_to(ctx, ctx.goal)
    ctx.events.emit(Replanned(out.status, tuple(out.areas), tuple(out.passages), out.cost_m))
    return out


# ---- dispatch_snippet -------------------------------------------------------------------------


class DispatchArgs(_Args):
    """Arguments of dispatch_snippet."""

    # "Exactly one of": constrained decoders honour it; the wire codecs strip it for APIs
    # that reject a top-level oneOf.
    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"oneOf": [{"required": ["target_passage"]}, {"required": ["goal"]}]},
    )

    instruction: str = Field(min_length=1, max_length=400, description="What the robot should do.")
    target_passage: str | None = Field(
        None, description="Id of a passage of the robot's current area to go through."
    )
    goal: str | None = Field(
        None, description='"goal" (the episode goal) or a place in the current area.'
    )


class DispatchOutput(ToolOutput):
    """How a snippet ended and where the robot is now."""

    status: Literal["arrived", "halted", "stopped", "budget_exhausted", "failed", "error"]
    steps: int = 0
    area: str | None = None
    area_name: str | None = None
    pose: list[float | str | None] = Field(default_factory=list)
    passage: str | None = None
    halt_kind: str | None = None
    reason: str = ""
    evidence: dict[str, float | str | bool | None] = Field(default_factory=dict)
    at_goal: bool = False

    def to_text(self) -> str:
        """One line for the model."""
        where = f"now in {self.area_name} ({self.area})"
        if self.status == "halted":
            return (
                f"HALTED ({self.halt_kind}) before passage {self.passage}: {self.reason}; {where}"
                f"; consider invalidate_passage then replan"
            )
        goal = "; AT GOAL" if self.at_goal else ""
        why = f": {self.reason}" if self.reason else ""
        return f"{self.status.upper()} after {self.steps} steps{why}; {where}{goal}"


def _scalar_evidence(ev: object) -> dict[str, float | str | bool | None]:
    out: dict[str, float | str | bool | None] = {}
    if isinstance(ev, dict):
        for k, v in ev.items():
            if isinstance(v, bool | str) or v is None:
                out[str(k)] = v
            elif isinstance(v, int | float):
                out[str(k)] = round(float(v), 3)
    return out


def dispatch_snippet(ctx: NavContext, args: DispatchArgs) -> DispatchOutput:
    """Hand one door-to-door snippet to the executor and wait until it ends.

    Give target_passage (a passage of the robot's current area) or goal; the result says
    arrived, halted (with the reason and the passage concerned), stopped or failed.
    """
    if (args.target_passage is None) == (args.goal is None):
        raise ToolRetry("give exactly one of target_passage or goal")
    if ctx.total_steps >= ctx.max_total_steps:
        raise ToolRetry(f"the episode's step budget ({ctx.max_total_steps}) is spent; call finish")
    area = ctx.robot_area()
    index = len(ctx.snippet_results)
    if args.target_passage is not None:
        passage = ctx.map.passage(args.target_passage)
        if area not in passage.areas:
            options = ", ".join(p.id for p in ctx.map.passages_of(area or ""))
            raise ToolRetry(
                f"passage {passage.id} does not touch the robot's area {area}; "
                f"its passages are: {options or 'none'}"
            )
        if passage.id in ctx.planner.belief.closed:
            raise ToolRetry(f"passage {passage.id} is invalidated in the map; replan first")
        budget = ctx.snippet_steps(passage.id, passage.midpoint)
        snippet = snippet_through(
            ctx.map, passage, area or passage.areas[0], args.instruction, index, budget
        )
    else:
        goal_text = args.goal or "goal"
        if goal_text.strip().lower() == "goal":
            if ctx.goal is None:
                raise ToolRetry("no episode goal yet: call get_route with the goal first")
            target = ctx.goal.point
        else:
            res = resolve_goal(ctx.map, goal_text)
            if res.status != "resolved" or res.area_id is None:
                raise ToolRetry(f"goal {goal_text!r}: {res.message}")
            target = res.point or goal_point(ctx.planner, res.area_id, res.object_name)
        budget = ctx.snippet_steps(None, (target[0], target[1]))
        snippet = snippet_to_point(ctx.map, target, area, args.instruction, index, budget)

    ctx.events.emit(
        SnippetDispatched(
            index, snippet.instruction, snippet.target_passage, snippet.from_area, snippet.to_area
        )
    )
    result = ctx.executor.run(snippet, start_observation=ctx.observation)
    ctx.observation = ctx.executor.last_observation or ctx.observation
    ctx.snippet_results.append(result)
    ctx.total_steps += result.steps
    now = ctx.robot_area()
    note = ""
    out = DispatchOutput(
        status=result.status,
        steps=result.steps,
        area=now,
        area_name=ctx.map.areas[now].label if now is not None and now in ctx.map.areas else None,
        pose=list(result.final_pose.as_list()),
        passage=snippet.target_passage,
        reason=result.message,
        at_goal=ctx.at_goal(),
    )
    if result.halt is not None:
        h = result.halt
        ctx.halts.append(h)
        ctx.events.emit(HaltRaised(h.halt_kind, h.reason, h.passage, h.score))
        note = f"{h.halt_kind} halt: {h.reason}"
        out = out.model_copy(
            update={
                "halt_kind": h.halt_kind,
                "reason": h.reason,
                "passage": h.passage or snippet.target_passage,
                "evidence": _scalar_evidence(dict(h.evidence)),
            }
        )
    ctx.history.append(
        HistoryEntry(index, snippet.instruction, snippet.target_passage, result.status, now, note)
    )
    ctx.events.emit(SnippetEnded(index, result.status, result.steps, now, result.message))
    return out


# ---- belief updates ---------------------------------------------------------------------------


class InvalidateArgs(_Args):
    """Arguments of invalidate_passage."""

    passage_id: str = Field(description="The passage to mark blocked (cost infinity).")
    reason: str = Field("blocked", max_length=200)


class BlockAreaArgs(_Args):
    """Arguments of block_area."""

    area_id: str = Field(description="The area (name or id) to mark impassable.")
    reason: str = Field("blocked", max_length=200)


class BlockPairArgs(_Args):
    """Arguments of block_passage_pair."""

    area_id: str = Field(description="The area (name or id) the two passages belong to.")
    from_passage: str = Field(description="Passage where the blocked stretch starts.")
    to_passage: str = Field(description="Passage where the blocked stretch ends.")
    reason: str = Field("blocked", max_length=200)


class BeliefOutput(ToolOutput):
    """The belief after an update."""

    change: str = ""
    target: str = ""
    closed_passages: list[str] = Field(default_factory=list)
    blocked_areas: list[str] = Field(default_factory=list)

    def to_text(self) -> str:
        """One line for the model."""
        return (
            f"{self.change} {self.target}; closed passages: {', '.join(self.closed_passages)}"
            f"; blocked areas: {', '.join(self.blocked_areas) or 'none'}; now call replan"
        )


def _belief_output(ctx: NavContext, change: str, target: str, reason: str) -> BeliefOutput:
    ctx.events.emit(MapUpdated(change, target, reason))
    b = ctx.planner.belief
    return BeliefOutput(
        status="ok",
        change=change,
        target=target,
        closed_passages=sorted(b.closed),
        blocked_areas=sorted(b.blocked_areas),
    )


def invalidate_passage(ctx: NavContext, args: InvalidateArgs) -> BeliefOutput:
    """Mark a passage as blocked in the map (its cost becomes infinity) so routes avoid it."""
    p = ctx.map.passage(args.passage_id)
    ctx.planner.invalidate_passage(p.id, args.reason)
    if p.id not in ctx.invalidated:
        ctx.invalidated.append(p.id)
    return _belief_output(ctx, "invalidated passage", p.id, args.reason)


def block_area(ctx: NavContext, args: BlockAreaArgs) -> BeliefOutput:
    """Mark a whole area as impassable so routes go around it."""
    a = ctx.map.find_area(args.area_id)
    ctx.planner.block_area(a.id, args.reason)
    return _belief_output(ctx, "blocked area", a.id, args.reason)


def block_passage_pair(ctx: NavContext, args: BlockPairArgs) -> BeliefOutput:
    """Mark the way between two passages inside one area as blocked (e.g. a corridor stretch)."""
    a = ctx.map.find_area(args.area_id)
    for pid in (args.from_passage, args.to_passage):
        if a.id not in ctx.map.passage(pid).areas:
            raise ToolRetry(f"passage {pid} is not a passage of area {a.label}")
    ctx.planner.block_pair(a.id, args.from_passage, args.to_passage, args.reason)
    target = f"{a.id}:{args.from_passage}~{args.to_passage}"
    if target not in ctx.invalidated:
        ctx.invalidated.append(target)
    return _belief_output(ctx, "blocked passage pair", target, args.reason)


# ---- finish -----------------------------------------------------------------------------------


class FinishArgs(_Args):
    """Arguments of finish."""

    success: bool = Field(description="True when the robot reached the goal.")
    message: str = Field("", max_length=400, description="A short report for the user.")


class FinishOutput(ToolOutput):
    """The episode's end."""

    success: bool = False
    message: str = ""

    def to_text(self) -> str:
        """One line for the model."""
        return f"episode finished: {'success' if self.success else 'failure'}. {self.message}"


def finish(ctx: NavContext, args: FinishArgs) -> FinishOutput:
    """End the episode, saying whether the goal was reached."""
    if args.success and not ctx.at_goal():
        raise ToolRetry(
            f"the robot is not at the goal yet ({ctx.distance_to_goal():.1f} m away, in "
            f"{ctx.robot_area()}); keep navigating, or finish with success=false"
        )
    ctx.finished = "succeeded" if args.success else "failed"
    ctx.finish_message = args.message
    return FinishOutput(status="ok", success=args.success, message=args.message)


NAV_TOOLS: tuple[Tool[NavContext], ...] = tuple(
    Tool.from_function(f)
    for f in (
        query_osmag_subgraph,
        get_route,
        dispatch_snippet,
        invalidate_passage,
        block_area,
        block_passage_pair,
        replan,
        finish,
    )
)


def make_toolbox() -> ToolBox[NavContext]:
    """The navigation tools as one ToolBox."""
    return ToolBox(NAV_TOOLS)
