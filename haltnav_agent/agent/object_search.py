"""Object goals without a model: go straight to a known object, else search room after room.

:func:`find_object` is the reference behaviour for "find the <object>":

- the object is on the dispatcher's map (an object node) or in the belief (found before): plan to
  its room, drive to it and STOP within ``approach_m`` (no search);
- otherwise :func:`search_candidates` orders the rooms (the commonsense prior's candidates for the
  object first, nearest first among equals, then every other room by route cost), and the robot
  drives to each in turn and searches it (:func:`~haltnav_agent.executor.search.search_area`)
  until the detector has the object; each "not there" is a line of :attr:`ObjectEpisode.notes`
  ("not in the kitchen, trying the living_room").

A found object goes into the planner's belief (:meth:`BeliefState.see_object`), so the next
episode on the same navigator goes straight there.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

from haltnav_agent.agent.object_goal import (
    distance_to_object,
    level_number,
    record_found,
    search_candidates,
)
from haltnav_agent.agent.placement import object_stand_point
from haltnav_agent.errors import HaltnavError
from haltnav_agent.executor.executor import Executor
from haltnav_agent.executor.search import SearchResult, search_area
from haltnav_agent.osmag.model import MapObject, OsmAGMap
from haltnav_agent.planning.snippets import snippets_from_route
from haltnav_agent.protocols import ObjectDetector
from haltnav_agent.types import Pose, Snippet, Target

if TYPE_CHECKING:
    from haltnav_agent.planning.planner import Planner

__all__ = [
    "ObjectEpisode",
    "find_object",
    "level_number",
    "search_candidates",
]

SUCCESS_RADIUS_M = 3.0
"""An object goal is reached when the robot STOPs this close to the object (the paper's rule)."""


@dataclass(frozen=True)
class ObjectEpisode:
    """How an object goal ended.

    Attributes:
        status: ``found`` (stopped beside it), ``not_found`` (every candidate searched, or the
            budget spent), ``failed`` (no route, a backend failure).
        object: The object.
        mapped: True when the map or the belief said where it was (no search).
        candidates: The rooms in the order they were to be searched.
        rooms_searched: The rooms actually searched, in order.
        object_position: Where the robot found it (map frame, from the detector), if found.
        final_pose: Where the robot stopped.
        stop_called: The robot STOPped at the object.
        steps: All backend steps.
        search_steps: The steps spent searching inside rooms.
        detections: Detections of the object, confirmed or not.
        searches: Each room's search result.
        notes: What it told the person, one line per room.
        message: A short account.
    """

    status: Literal["found", "not_found", "failed"]
    object: str
    mapped: bool
    candidates: tuple[str, ...]
    rooms_searched: tuple[str, ...]
    object_position: tuple[float, float, str | None] | None
    final_pose: Pose
    stop_called: bool
    steps: int
    search_steps: int = 0
    detections: int = 0
    searches: tuple[SearchResult, ...] = field(default=(), repr=False)
    notes: tuple[str, ...] = ()
    message: str = ""

    @property
    def object_found(self) -> bool:
        """True when the robot found the object and stopped beside it."""
        return self.status == "found"

    def distance_to(self, objects: Sequence[MapObject]) -> float | None:
        """Distance from the final pose to the nearest of ``objects`` named like the goal."""
        return distance_to_object(objects, self.object, self.final_pose)


def _known(
    m: OsmAGMap, planner: Planner, name: str
) -> list[tuple[str, float, float, float, float, float]]:
    """``(area, x, y, stand_x, stand_y, radius)`` of each known ``name``.

    A mapped object's centre is inside it: the robot aims at free floor in front of it (and
    arrives within 0.3 of the approach distance). A found one was placed on its face, where the
    depth camera saw it: the robot aims at that point and stops short of it.
    """
    key = name.casefold()
    out = [
        (o.area, o.x, o.y, *object_stand_point(m, o), 0.3)
        for o in m.objects
        if o.name.casefold() == key
    ]
    for target, ev in planner.belief.objects.items():
        area, seen = target.split("|", 1)
        if seen.casefold() == key and ev.where is not None:
            x, y, _level = ev.where
            out.append((area, x, y, x, y, 0.85))
    return out


def find_object(
    m: OsmAGMap,
    planner: Planner,
    executor: Executor,
    detector: ObjectDetector,
    name: str,
    *,
    max_steps: int = 4000,
    room_steps: int = 900,
    approach_m: float = 1.0,
) -> ObjectEpisode:
    """Reach ``name``: straight there when known, else search the candidate rooms in turn.

    Args:
        m: The dispatcher's map (what it knows: with ``--hide-objects`` no objects).
        planner: Plans the drives; its belief receives the found object.
        executor: Runs the drives and searches; its last observation is the start.
        detector: Looks for the object in every frame of a search.
        name: The object.
        max_steps: Step budget of the whole episode.
        room_steps: Step budget of one room's search.
        approach_m: STOP within this distance of the object.
    """
    obs = executor.last_observation
    if obs is None:
        raise ValueError("find_object needs an executor with an observation: reset it first")
    steps = 0
    searched: list[str] = []
    results: list[SearchResult] = []
    notes: list[str] = []
    forward = executor.backend.action_space.forward_m

    def pose() -> Pose:
        return (executor.last_observation or obs).pose

    def drive(snippets: Sequence[Snippet]) -> bool:
        nonlocal steps
        for sn in snippets:
            r = executor.run(sn, max_steps=max(min(sn.max_steps, max_steps - steps), 0))
            steps += r.steps
            if r.status != "arrived":
                return False
        return True

    def episode(
        status: Literal["found", "not_found", "failed"], message: str, **kw: object
    ) -> ObjectEpisode:
        return ObjectEpisode(
            status=status,
            object=name,
            mapped=bool(kw.get("mapped", False)),
            candidates=tuple(kw.get("candidates", ())),  # type: ignore[arg-type]
            rooms_searched=tuple(searched),
            object_position=kw.get("position"),  # type: ignore[arg-type]
            final_pose=pose(),
            stop_called=status == "found",
            steps=steps,
            search_steps=sum(r.steps for r in results),
            detections=sum(r.detections for r in results),
            searches=tuple(results),
            notes=tuple(notes),
            message=message,
        )

    known = _known(m, planner, name)
    if known:
        p = pose()
        aid, x, y, sx, sy, radius = min(known, key=lambda k: math.hypot(k[3] - p.x, k[4] - p.y))
        level = m.areas[aid].level if aid in m.areas else p.level
        try:
            route = planner.route((p.x, p.y, p.level), (sx, sy, level))
        except HaltnavError as e:
            return episode("failed", f"no route to the {name}: {e}", mapped=True)
        legs = snippets_from_route(m, route, forward_m=forward)
        # The last leg ends in front of the object: within reach of it, not on it.
        legs[-1] = Snippet(
            instruction=f"go to the {name}",
            target=Target(sx, sy, level),
            from_area=legs[-1].from_area,
            to_area=aid,
            arrive_radius=radius * approach_m,
            max_steps=legs[-1].max_steps,
            index=legs[-1].index,
        )
        arrived = drive(legs)
        end = pose()
        # The stand point is the nearest free floor: arriving there is reaching a big object.
        if arrived or math.hypot(end.x - x, end.y - y) <= approach_m:
            msg = f"went straight to the {name} (known) and stopped beside it"
            return episode("found", msg, mapped=True, position=(x, y, level))
        return episode("not_found", f"could not reach the known {name}", mapped=True)

    order = search_candidates(m, planner, pose(), name)
    for i, aid in enumerate(order):
        if steps >= max_steps:
            break
        area = m.areas[aid]
        if not area.contains(pose().x, pose().y):
            p = pose()
            try:
                route = planner.route((p.x, p.y, p.level), aid)
            except HaltnavError:
                notes.append(f"cannot get to {area.label}; skipping it")
                continue
            if not drive(snippets_from_route(m, route, forward_m=forward)):
                notes.append(f"could not get into {area.label}; skipping it")
                continue
        searched.append(aid)
        budget = min(room_steps, max_steps - steps)
        res = search_area(executor, detector, area, name, max_steps=budget, approach_m=approach_m)
        results.append(res)
        steps += res.steps
        found = record_found(planner, name, area, res)
        if found is not None:
            return episode("found", res.message, candidates=order, position=found)
        if res.status in ("failed", "stopped"):
            return episode("failed", res.message, candidates=order)
        nxt = next((m.areas[a].label for a in order[i + 1 :]), None)
        notes.append(
            f"not in {area.label}" + (f", trying {nxt}" if nxt else "; no room is left to try")
        )
    return episode(
        "not_found",
        f"searched {len(searched)} room(s) without finding the {name}",
        candidates=order,
    )
