"""``dispatch_snippet(mode="search", object=X)``: search the robot's room for an object.

The robot's room is searched with :func:`~haltnav_agent.executor.search.search_area` and the
episode's detector (look round, cover the floor, approach to 1.0 m, STOP). A search of the goal
object is the episode's: a find goes into the belief
(:func:`~haltnav_agent.agent.object_goal.record_found`, as the model-free episode records it)
and ends the search; "not found" moves the goal on to the next room ``set_goal`` listed, and
the result says which, so the dispatcher routes there next.
"""

from __future__ import annotations

import math

from haltnav_agent.agent.context import HistoryEntry, NavContext
from haltnav_agent.agent.events import MapUpdated, RoomSearched, SnippetDispatched, SnippetEnded
from haltnav_agent.agent.object_goal import record_found
from haltnav_agent.agent.tools.goal import next_alternative
from haltnav_agent.agent.tools.results import DispatchOutput
from haltnav_agent.errors import ToolRetry
from haltnav_agent.executor.search import SearchResult, search_area
from haltnav_agent.types import Snippet, SnippetResult, SnippetStatus, Target

__all__ = ["ROOM_SEARCH_STEPS", "search_room"]

ROOM_SEARCH_STEPS = 900
"""The most steps one room's search takes (the model-free episode's budget too)."""

_STATUS: dict[str, SnippetStatus] = {
    "found": "arrived",
    "not_found": "arrived",
    "stopped": "stopped",
    "failed": "failed",
}


def _as_snippet(res: SearchResult, instruction: str, index: int) -> SnippetResult:
    """The search as one snippet of the episode (its steps, path and last STOP)."""
    p = res.final_pose
    snippet = Snippet(
        instruction=instruction,
        target=Target(p.x, p.y, p.level),
        from_area=res.area,
        to_area=res.area,
        max_steps=max(res.steps, 1),
        index=index,
    )
    return SnippetResult(
        status=_STATUS[res.status],
        snippet=snippet,
        steps=res.steps,
        collisions=res.collisions,
        trajectory=res.trajectory,
        final_pose=p,
        message=res.message,
        stop_called=res.stop_called,
        backend_error=res.last.backend_error if res.last is not None else None,
    )


def search_room(ctx: NavContext, obj: str, instruction: str, for_goal: bool) -> DispatchOutput:
    """Search the robot's room for ``obj``; ``for_goal``: the search is the episode goal's.

    Raises:
        ToolRetry: No detector, no room, the step budget is spent, or the goal's search was
            asked outside the goal room.
    """
    if ctx.detector is None:
        raise ToolRetry("this robot has no object detector: it cannot search; finish instead")
    aid = ctx.robot_area()
    if aid is None or aid not in ctx.map.areas:
        raise ToolRetry("the robot is in no known area: get_route to a room first")
    goal = ctx.goal
    if for_goal and goal is not None and goal.area_id != aid:
        raise ToolRetry(
            f"the robot is in {ctx.map.areas[aid].label}, not in the room to search "
            f"({goal.place.name}): get_route with goal='goal' first"
        )
    budget = min(ROOM_SEARCH_STEPS, ctx.max_total_steps - ctx.total_steps)
    if budget <= 0:
        raise ToolRetry(f"the episode's step budget ({ctx.max_total_steps}) is spent; call finish")
    area = ctx.map.areas[aid]
    index = len(ctx.snippet_results)
    ctx.events.emit(SnippetDispatched(index, instruction, None, aid, aid))
    res = search_area(
        ctx.executor,
        ctx.detector,
        area,
        obj,
        max_steps=budget,
        index=index,
        start_observation=ctx.observation,
    )
    ctx.observation = ctx.executor.last_observation or ctx.observation
    result = _as_snippet(res, instruction, index)
    ctx.snippet_results.append(result)
    ctx.searches.append(res)
    ctx.total_steps += res.steps
    p = res.final_pose
    out = DispatchOutput(
        status=result.status,
        steps=res.steps,
        area=aid,
        area_name=area.label,
        pose=list(p.as_list()),
        reason=res.message,
        object=obj,
    )
    nxt_name: str | None = None
    if res.status in ("found", "not_found"):
        found = record_found(ctx.planner, obj, area, res)
        if found is not None:
            if for_goal:
                ctx.object_position = found
            why = f"seen searching {area.label}"
            ctx.events.emit(MapUpdated("object seen", f"{aid}|{obj}", why))
            out = out.model_copy(
                update={
                    "search": "found",
                    "at_goal": True,
                    "object_position": [round(found[0], 2), round(found[1], 2), found[2]],
                    "distance_m": round(math.hypot(found[0] - p.x, found[1] - p.y), 2),
                }
            )
        else:
            left = goal.alternatives if for_goal and goal is not None else ()
            nxt_name = left[0].name if left else None
            more = ctx.search_unlisted if for_goal and not left else 0
            out = out.model_copy(
                update={"search": "not_found", "next_candidate": nxt_name, "rooms_left": more}
            )
    ctx.events.emit(RoomSearched(aid, area.label, obj, res.status, res.message, nxt_name))
    if out.search == "not_found" and for_goal:
        next_alternative(ctx)  # the goal moves on to the next room (or stays: none is left)
    note = f"search for the {obj}: {res.status}"
    ctx.history.append(
        HistoryEntry(index, instruction, None, result.status, aid, note, area_name=area.label)
    )
    ctx.events.emit(SnippetEnded(index, result.status, res.steps, aid, res.message))
    return out
