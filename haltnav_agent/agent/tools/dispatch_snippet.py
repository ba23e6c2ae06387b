"""Tool ``dispatch_snippet``: hand one door-to-door snippet to the executor and wait for its end."""

from __future__ import annotations

import time

from pydantic import ConfigDict, Field

from haltnav_agent.agent.context import HistoryEntry, NavContext
from haltnav_agent.agent.events import HaltRaised, MapUpdated, SnippetDispatched, SnippetEnded
from haltnav_agent.agent.placement import snippet_through, snippet_to_point
from haltnav_agent.agent.toolkit import Offer, Tool, ToolArgs, ToolOutput
from haltnav_agent.agent.tools.goal import GOAL_KEYWORD, place_point
from haltnav_agent.agent.tools.halt_rule import HALT_RULE
from haltnav_agent.agent.tools.ids import GoalRef, ObjectRef, PassageId
from haltnav_agent.agent.tools.results import DispatchOutput, RouteOutput
from haltnav_agent.agent.tools.room_search import search_room
from haltnav_agent.errors import ToolRetry
from haltnav_agent.grounding import ground
from haltnav_agent.types import Halt

__all__ = ["TOOL", "DispatchArgs", "dispatch_snippet"]


class DispatchArgs(ToolArgs):
    """Arguments of dispatch_snippet."""

    # "Exactly one of": constrained decoders honour it; the wire codecs strip it for APIs
    # that reject a top-level oneOf.
    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"oneOf": [{"required": ["target_passage"]}, {"required": ["goal"]}]},
    )

    instruction: str = Field(min_length=1, max_length=400, description="What the robot should do.")
    target_passage: PassageId | None = Field(
        None, description="Id of a passage of the robot's current area to go through."
    )
    goal: GoalRef | None = Field(
        None, description='"goal" (the episode goal) or a place in the current area.'
    )
    # A pattern, not an enum: unguided schemas carry no enums (guided turns narrow it).
    mode: str = Field(
        "drive",
        pattern="^(drive|search)$",
        description='"drive" or "search": look for object in the robot\'s room, stop at it.',
    )
    object: ObjectRef | None = Field(None, description="The object to search for (mode=search).")


def _scalar_evidence(ev: object) -> dict[str, float | str | bool | None]:
    out: dict[str, float | str | bool | None] = {}
    if isinstance(ev, dict):
        for k, v in ev.items():
            if isinstance(v, bool | str) or v is None:
                out[str(k)] = v
            elif isinstance(v, int | float):
                out[str(k)] = round(float(v), 3)
    return out


def _trusted_closed(ctx: NavContext, pid: str) -> bool:
    # An expired (uncertain) closure may be re-probed: that is what the route is doing.
    check = getattr(ctx.planner, "trusted_closed", None)
    return check(pid) if check is not None else pid in ctx.planner.belief.closed


def _passed(ctx: NavContext, pid: str, index: int) -> None:
    """The monitor's verdict on arrival: the robot went through ``pid``, so it is open."""
    if pid in ctx.planner.belief.closed:
        ctx.planner.restore_passage(pid, f"passed without a halt on snippet {index}", source="halt")
        ctx.events.emit(MapUpdated("reopened passage", pid, "passed without a halt"))


def _glance(ctx: NavContext, target: str | None, index: int) -> None:
    """Opportunistic re-probing: score the doors believed closed that the robot now sees.

    Each closed door of the robot's area other than the snippet's own target is scored on the
    snippet's last frame (when in range and view); a free way reopens it, a blocked one
    refreshes an expired entry. Monitors without a ``look_at`` (no scorer) skip this.
    """
    look = getattr(ctx.executor.monitor, "look_at", None)
    obs, area = ctx.observation, ctx.robot_area()
    if look is None or obs is None or area is None:
        return
    tau = float(getattr(ctx.executor.monitor, "score_threshold_tau_s", 0.5))
    for p in ctx.map.passages_of(area):
        ev = ctx.planner.belief.closed.get(p.id)
        if p.id == target or ev is None or ev.source == "map":
            continue
        score = look(obs, snippet_through(ctx.map, p, area, "look at the door", index))
        if score is None:
            continue
        why = f"seen from the robot after snippet {index}: {score.explanation}"
        if score.score >= tau:
            ctx.planner.restore_passage(p.id, why, source="halt", confidence=float(score.score))
            ctx.events.emit(MapUpdated("reopened passage", p.id, why))
        elif ev.uncertain(time.time()):
            conf = min(max(1.0 - float(score.score), 0.0), 1.0)
            ctx.planner.invalidate_passage(p.id, why, source="halt", confidence=conf)
            ctx.events.emit(MapUpdated("invalidated passage", p.id, why))


def _strayed(ctx: NavContext, halt: Halt, passage_id: str | None, area: str | None) -> str | None:
    """Why a visual halt says nothing about its passage, or None when it does.

    The policy may turn into a neighbouring room on the way to a door; judged from there, the
    way to the door is blocked by a wall, and invalidating the door would cut off the goal for
    nothing. Such a halt ends the snippet as ``stopped``: the dispatcher plans again from where
    the robot is.
    """
    if halt.halt_kind != "visual" or passage_id is None or area is None:
        return None
    p = ctx.map.passages.get(passage_id)
    if p is None or area in p.areas or area not in ctx.map.areas:
        return None
    return (
        f"the robot turned into {ctx.map.areas[area].label}, which passage {passage_id} does "
        "not touch: the visual check from there says nothing about it; plan again from here"
    )


def dispatch_snippet(ctx: NavContext, args: DispatchArgs) -> DispatchOutput:
    """Hand one door-to-door snippet to the executor and wait until it ends.

    Give target_passage (a passage of the robot's current area) or goal; the result says
    arrived, halted (with the reason and the passage concerned), stopped or failed. With
    mode="search", goal and object, the robot searches its room for the object: found (where,
    how far) or not found (what it saw; the goal moves on to the next candidate room).
    """
    if (args.target_passage is None) == (args.goal is None):
        raise ToolRetry("give exactly one of target_passage or goal")
    if ctx.total_steps >= ctx.max_total_steps:
        raise ToolRetry(f"the episode's step budget ({ctx.max_total_steps}) is spent; call finish")
    if args.mode == "search":
        sought = ctx.goal.search_object if ctx.goal is not None else None
        obj = (args.object or sought or "").strip()
        if args.goal is None or not obj:
            raise ToolRetry("mode='search' needs goal='goal' and the object to search for")
        is_goal = sought is not None and obj.casefold() == sought.casefold()
        return search_room(ctx, obj, args.instruction, is_goal)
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
        if _trusted_closed(ctx, passage.id):
            raise ToolRetry(f"passage {passage.id} is invalidated in the map; replan first")
        budget = ctx.snippet_steps(passage.id, passage.midpoint)
        snippet = snippet_through(
            ctx.map, passage, area or passage.areas[0], args.instruction, index, budget
        )
    else:
        goal_text = args.goal or GOAL_KEYWORD
        if goal_text.strip().lower() == GOAL_KEYWORD:
            if ctx.goal is None:
                raise ToolRetry("no episode goal yet: call get_route with the goal first")
            target, to_area = ctx.goal.point, ctx.goal.area_id
        else:
            res = ground(ctx.map, goal_text)
            if res.place is None:
                raise ToolRetry(f"goal {goal_text!r}: {res.message}")
            target, to_area = place_point(ctx, res.place), res.place.area_id
        budget = ctx.snippet_steps(None, (target[0], target[1]))
        snippet = snippet_to_point(target, area, args.instruction, index, budget, to_area=to_area)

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
        strayed = _strayed(ctx, h, snippet.target_passage, now)
        if strayed is not None:
            note = f"{h.halt_kind} halt not acted on: {strayed}"
            out = out.model_copy(update={"status": "stopped", "reason": f"{strayed} ({h.reason})"})
        else:
            note = f"{h.halt_kind} halt: {h.reason}"
            out = out.model_copy(
                update={
                    "halt_kind": h.halt_kind,
                    "reason": h.reason,
                    "passage": h.passage or snippet.target_passage,
                    "evidence": _scalar_evidence(dict(h.evidence)),
                }
            )
    if result.status == "arrived" and snippet.target_passage is not None:
        _passed(ctx, snippet.target_passage, index)
    _glance(ctx, snippet.target_passage, index)
    ctx.history.append(
        HistoryEntry(
            index,
            snippet.instruction,
            snippet.target_passage,
            result.status,
            now,
            note,
            area_name=out.area_name,
        )
    )
    ctx.events.emit(SnippetEnded(index, result.status, result.steps, now, result.message))
    return out


def prepare(ctx: NavContext, last: ToolOutput | None) -> Offer | None:
    """Offered after a route, and after a halt at P (the halt rule's retry).

    After a route it goes through the route's next passage, or to the goal in the goal area
    (a search of it when the goal is a room to search); after a halt at P, through P again.
    """
    searching = isinstance(last, RouteOutput) and last.status == "ok" and last.search_object
    if searching and isinstance(last, RouteOutput) and not last.next_passage:
        # In the room to search: search it for the goal's object.
        obj = (last.search_object or "",)
        values = {"goal": (GOAL_KEYWORD,), "mode": ("search",), "object": obj}
        return Offer(values, drop=("target_passage",))
    if isinstance(last, RouteOutput) and last.status == "ok":
        if last.next_passage:
            closed = {p for p in ctx.planner.belief.closed if _trusted_closed(ctx, p)}
            doors = [p.id for p in ctx.map.passages_of(ctx.robot_area() or "")]
            # The route's next door first: small models copy the first allowed value readily.
            ordered = (
                last.next_passage,
                *(p for p in doors if p not in closed and p != last.next_passage),
            )
            return Offer({"target_passage": ordered}, drop=("goal", "mode", "object"))
        return Offer({"goal": (GOAL_KEYWORD,)}, drop=("target_passage", "mode", "object"))
    if isinstance(last, DispatchOutput) and last.halted_at is not None:
        rank = HALT_RULE.rank("dispatch_snippet", last)
        if rank is not None:
            return Offer(
                {"target_passage": (last.halted_at,)}, drop=("goal", "mode", "object"), rank=rank
            )
    return None


TOOL: Tool[NavContext] = Tool.from_function(dispatch_snippet, prepare=prepare)
