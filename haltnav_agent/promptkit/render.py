"""Renders every prompt the dispatcher would see for a fixed map and state, for snapshots.

The texts come from the same code the loop uses (the system prompt, the task message, the
subgraph rendering, the snippet phrasing and the tool declarations), so a changed template, a
changed renderer or a changed tool schema all show up as a changed snapshot.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from haltnav_agent.agent.codecs.openai import tools_to_openai
from haltnav_agent.agent.context import EpisodeGoal, HistoryEntry, NavContext
from haltnav_agent.agent.events import EventBus
from haltnav_agent.agent.loop import task_message
from haltnav_agent.agent.prompts import PromptSet
from haltnav_agent.agent.tools import make_toolbox
from haltnav_agent.errors import UserError
from haltnav_agent.grounding import ground
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.osmag.phrasing import phrase_snippet
from haltnav_agent.osmag.placement import free_point, start_pose
from haltnav_agent.osmag.text import area_kind, neighbourhood, render_subgraph
from haltnav_agent.planning.belief import BeliefState
from haltnav_agent.types import Observation

SNAPSHOT_TIME = 1_800_000_000.0
"""The clock of rendered prompts: belief entries are made and read at this time."""

__all__ = ["PROMPT_FILES", "PromptState", "default_states", "render_map_prompts", "render_prompts"]

PROMPT_FILES = ("system.md", "task.md", "subgraph.txt", "snippets.txt", "tools.json")
"""The names :func:`render_prompts` returns, in order."""


@dataclass(frozen=True)
class PromptState:
    """A fixed situation to render the prompts in.

    Attributes:
        name: The state's name (a folder in the snapshot tree).
        robot_area: The robot's area (name or id); the robot stands at its free point.
        goal: The goal as a user would give it.
        closed_passages: Passages the belief holds closed.
        blocked_areas: Areas the belief holds blocked.
        history: Snippets already run (the history H_i of the task message).
        task_hops: Hops of the neighbourhood in the task message (the loop's default).
        subgraph_hops: Hops of ``query_osmag_subgraph``'s default answer.
    """

    name: str
    robot_area: str
    goal: str
    closed_passages: tuple[str, ...] = ()
    blocked_areas: tuple[str, ...] = ()
    history: tuple[HistoryEntry, ...] = ()
    task_hops: int = 1
    subgraph_hops: int = 2


@dataclass(frozen=True)
class _BeliefOnly:
    """Stands in for the planner: the task message reads only the belief."""

    belief: BeliefState


def _context(m: OsmAGMap, state: PromptState, area_id: str) -> NavContext:
    belief = BeliefState()
    for pid in state.closed_passages:
        belief.close_passage(m.passage(pid).id, "snapshot", at=SNAPSHOT_TIME, source="halt")
    for aid in state.blocked_areas:
        belief.block_area(m.find_area(aid).id, "snapshot", at=SNAPSHOT_TIME)
    ps = m.passages_of(area_id)
    pose = start_pose(m, area_id, ps[0].midpoint if ps else None)
    obs = Observation(np.zeros((1, 1, 3), np.uint8), np.zeros((1, 1), np.float32), pose)
    ctx = NavContext(
        map=m,
        planner=cast(Any, _BeliefOnly(belief)),
        executor=cast(Any, None),
        events=EventBus(),
        observation=obs,
    )
    ctx.history.extend(state.history)
    ctx.clock = lambda: SNAPSHOT_TIME
    ctx.instruction = state.goal
    place = ground(m, state.goal).place
    if place is not None:
        x, y = place.point or free_point(m.areas[place.area_id])
        ctx.goal = EpisodeGoal(state.goal, place, (x, y, place.level))
    return ctx


def _snippets(m: OsmAGMap, area_id: str, goal_area: str | None, directory: Path | None) -> str:
    lines = [f"# snippets out of {m.areas[area_id].label}"]
    for p in sorted(m.passages_of(area_id), key=lambda p: p.id):
        to = m.areas[p.other(area_id)].label
        lines.append(f"{p.id} -> {to}: {phrase_snippet(m, area_id, p, directory=directory)}")
    if goal_area is not None:
        g = m.areas[goal_area]
        lines.append(f"# last leg in {g.label}")
        last = phrase_snippet(m, goal_area, None, to_area=goal_area, directory=directory)
        lines.append(f"to_area: {last}")
        if g.objects:
            obj = phrase_snippet(
                m, goal_area, None, to_area=goal_area, target=g.objects[0], directory=directory
            )
            lines.append(f"to_object: {obj}")
    return "\n".join(lines) + "\n"


def render_prompts(
    m: OsmAGMap, state: PromptState, *, prompts_dir: Path | None = None
) -> dict[str, str]:
    """The prompts of one state, by file name (see :data:`PROMPT_FILES`).

    Args:
        m: The map.
        state: The situation.
        prompts_dir: Another prompts folder (to see what an edited template changes).

    Raises:
        UserError: The state names an area or passage the map does not have.
        MapError: Likewise, from the map lookups.
    """
    prompts = PromptSet(prompts_dir)
    area_id = m.find_area(state.robot_area).id
    ctx = _context(m, state, area_id)
    goal_area = ctx.goal.area_id if ctx.goal else None
    sub = render_subgraph(
        m,
        area_id,
        state.subgraph_hops,
        robot_area=area_id,
        goal_area=goal_area,
        belief=ctx.planner.belief.entries(),
        now=SNAPSHOT_TIME,
    )
    tools = tools_to_openai(make_toolbox().specs)
    return {
        "system.md": prompts.system,
        "task.md": task_message(ctx, prompts, state.goal, state.task_hops).content + "\n",
        "subgraph.txt": sub.text + "\n",
        "snippets.txt": _snippets(m, area_id, goal_area, prompts_dir),
        "tools.json": json.dumps(tools, indent=2, sort_keys=True) + "\n",
    }


def default_states(m: OsmAGMap) -> tuple[PromptState, ...]:
    """Two fixed states of a map: an episode's start, and the turn after a halt.

    The robot starts in the first room with passages; the goal is the room farthest from it in
    passage hops. After the halt, the first passage out of the start is closed and the history
    holds the halted snippet.
    """
    rooms = [a for a in m.leaf_areas() if area_kind(a) == "room" and m.passages_of(a.id)]
    if not rooms:
        raise UserError("the map has no room with passages to render prompts for")
    start = rooms[0]
    room_ids = {a.id for a in rooms}
    far = [a for a in neighbourhood(m, start.id, 99) if a in room_ids and a != start.id]
    goal = m.areas[far[-1]] if far else start
    first = sorted(m.passages_of(start.id), key=lambda p: p.id)[0]
    halted = HistoryEntry(
        0,
        phrase_snippet(m, start.id, first),
        first.id,
        "halted",
        start.id,
        "visual halt: a person blocks the doorway",
        area_name=start.label,
    )
    return (
        PromptState("start", start.id, goal.label),
        PromptState("after_halt", start.id, goal.label, (first.id,), history=(halted,)),
    )


def render_map_prompts(
    m: OsmAGMap,
    states: Sequence[PromptState] | None = None,
    *,
    prompts_dir: Path | None = None,
) -> dict[str, str]:
    """Every state's prompts, keyed ``<state>/<file>`` (the layout of a snapshot folder)."""
    out: dict[str, str] = {}
    for st in states if states is not None else default_states(m):
        rendered: Mapping[str, str] = render_prompts(m, st, prompts_dir=prompts_dir)
        out.update({f"{st.name}/{k}": v for k, v in rendered.items()})
    return out
