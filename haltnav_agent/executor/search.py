"""Searching one room for an object: look, cover the floor, approach what is found, STOP.

:func:`search_area` runs on an :class:`~haltnav_agent.executor.Executor` (its backend, its
policy for the drives, its monitor and its step callback), with an
:class:`~haltnav_agent.protocols.ObjectDetector` asked about every frame:

1. turn a full circle where the robot stands;
2. drive to each viewpoint of :func:`~haltnav_agent.planning.coverage.room_coverage` (the room's
   whole floor is seen from them) and turn a full circle there;
3. the first detection (confidence at least ``min_confidence``, with a map position, inside the
   room) ends the look: the robot faces the detected point and looks again four times (ahead, a
   turn step either way, ahead); seen twice within 0.6 m of the point it is confirmed, else the
   detection was false: the point is remembered (detections near it are ignored from then on)
   and the search goes on. A confirmed object is approached (to free floor short of its face,
   the position refined by sightings on the way) and the robot STOPs within ``approach_m``
   (``found``);
4. when every viewpoint is done, or the step budget is spent, the search ends ``not_found`` with
   what it did: viewpoints visited, the share of the floor they see, detections, false alarms.

Each drive and turn is one executor run, so the monitor still watches the drives (a halted drive
skips its viewpoint; turning on the spot runs without it) and the step callback sees every step.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from haltnav_agent.executor.executor import Executor
from haltnav_agent.osmag.model import Area
from haltnav_agent.planning.coverage import room_coverage, seen_cells
from haltnav_agent.protocols import ObjectDetector
from haltnav_agent.types import (
    Action,
    ObjectDetection,
    Observation,
    Pose,
    Snippet,
    SnippetResult,
    StepEvent,
    Target,
)

__all__ = ["SearchResult", "search_area"]

SearchStatus = Literal["found", "not_found", "stopped", "failed"]

# Where to look from when confirming (a turn and its steps), and how close sightings agree.
_CONFIRM_MOVES: tuple[tuple[Action | None, int], ...] = (
    (None, 0),
    (Action.TURN_LEFT, 1),
    (Action.TURN_RIGHT, 2),
    (Action.TURN_LEFT, 1),
)
_AGREE_M = 0.6
_WALL_SLACK_M = 0.15
_STAND_OFF_M = 0.55
_FALSE_ALARM_RADIUS_M = 0.8
_MAX_APPROACHES = 3


@dataclass(frozen=True)
class SearchResult:
    """How the search of one room ended.

    Attributes:
        status: ``found`` (the robot stopped within ``approach_m`` of it), ``not_found`` (the
            floor was covered, or the budget spent, without it), ``stopped`` (cancelled) or
            ``failed`` (the backend or policy failed). A drive the monitor halts, or one that
            does not arrive, only skips its viewpoint.
        object: The object searched for.
        area: The room's id.
        detection: The confirmed detection (``found``), else None.
        steps: Backend steps the search took.
        collisions: Collisions in them.
        final_pose: Where the robot ended.
        stop_called: True when the robot STOPped at the object.
        viewpoints: How many viewpoints the room's coverage has.
        viewpoints_visited: How many the robot looked around at.
        coverage: The share of the floor seen from the visited viewpoints (by the plan).
        detections: Detections of the object, confirmed or not.
        false_alarms: Detected points that were not there when the robot looked again.
        message: A short account for the dispatcher.
        trajectory: Every pose, first to last.
        last: The last executor run (its halt, if any).
    """

    status: SearchStatus
    object: str
    area: str
    detection: ObjectDetection | None
    steps: int
    collisions: int
    final_pose: Pose
    stop_called: bool = False
    viewpoints: int = 0
    viewpoints_visited: int = 0
    coverage: float = 0.0
    detections: int = 0
    false_alarms: tuple[tuple[float, float], ...] = ()
    message: str = ""
    trajectory: tuple[Pose, ...] = field(default=(), repr=False)
    last: SnippetResult | None = field(default=None, repr=False)


class _Turner:
    """A policy that turns ``n`` steps one way, then STOPs."""

    def __init__(self, n: int, action: int) -> None:
        self.left, self.action = n, action

    def reset(self, instruction: str) -> None:
        del instruction

    def act(self, observation: Observation, snippet: Snippet) -> Sequence[int]:
        del observation, snippet
        if self.left <= 0:
            return [int(Action.STOP)]
        self.left -= 1
        return [self.action]


@dataclass
class _State:
    steps: int = 0
    collisions: int = 0
    trajectory: list[Pose] = field(default_factory=list)
    detections: int = 0
    false_alarms: list[tuple[float, float]] = field(default_factory=list)
    candidate: ObjectDetection | None = None
    user_cancel: bool = False
    last: SnippetResult | None = None


def search_area(
    executor: Executor,
    detector: ObjectDetector,
    area: Area,
    name: str,
    *,
    max_steps: int = 800,
    approach_m: float = 1.0,
    min_confidence: float = 0.5,
    sight_m: float = 4.0,
    index: int = 0,
    start_observation: Observation | None = None,
) -> SearchResult:
    """Search ``area`` for ``name`` from where the robot stands (see the module docstring).

    Args:
        executor: Runs the drives and turns; its last observation is the start.
        detector: Asked about every frame.
        area: The room to search.
        name: The object.
        max_steps: Step budget of the whole search.
        approach_m: STOP within this distance of the detected point.
        min_confidence: Weaker detections are ignored.
        sight_m: How far the coverage plan counts on the detector seeing.
        index: The snippet index the runs carry.
        start_observation: Where the search starts, when the executor has not run or been
            reset since the robot was placed (a dispatcher that reset the backend itself).
    """
    obs = start_observation or executor.last_observation
    if obs is None:
        raise ValueError("search_area needs an executor with an observation: reset it first")
    st = _State(trajectory=[obs.pose])
    space = executor.backend.action_space
    turns = max(1, round(2 * math.pi / math.radians(space.turn_deg)))
    cov = room_coverage(area, sight_m=sight_m, start=(obs.pose.x, obs.pose.y))
    visited = 0
    seen = 0.0

    def done(
        status: SearchStatus, message: str, det: ObjectDetection | None = None
    ) -> SearchResult:
        last = executor.last_observation or obs
        return SearchResult(
            status=status,
            object=name,
            area=area.id,
            detection=det,
            steps=st.steps,
            collisions=st.collisions,
            final_pose=last.pose,
            stop_called=status == "found",
            viewpoints=len(cov.viewpoints),
            viewpoints_visited=visited,
            coverage=round(seen, 3),
            detections=st.detections,
            false_alarms=tuple(st.false_alarms),
            message=message,
            trajectory=tuple(st.trajectory),
            last=st.last,
        )

    def run(
        snippet: Snippet, policy: object | None = None, *, watch: bool = True, monitor: bool = True
    ) -> str:
        """One executor run; ``seen`` when the detector fired, else the run's status."""
        budget = max_steps - st.steps
        if budget <= 0:
            return "budget"
        cancel = threading.Event()
        outer_cancel, outer_step, outer_policy = executor.cancel, executor.on_step, executor.policy
        outer_monitor = executor.monitor

        def on_step(ev: StepEvent) -> None:
            if outer_step is not None:
                outer_step(ev)
            if outer_cancel is not None and outer_cancel.is_set():
                st.user_cancel = True
                cancel.set()
                return
            if watch and _look(executor, detector, area, name, min_confidence, st):
                cancel.set()

        executor.cancel, executor.on_step = cancel, on_step
        if policy is not None:
            executor.policy = policy  # type: ignore[assignment]
        if not monitor:
            # Turning on the spot cannot run into anything: a view of a wall is no halt.
            executor.monitor = None
        try:
            res = executor.run(
                snippet, max_steps=budget, start_observation=executor.last_observation or obs
            )
        finally:
            executor.cancel, executor.on_step, executor.policy = (
                outer_cancel,
                outer_step,
                outer_policy,
            )
            executor.monitor = outer_monitor
        st.last = res
        st.steps += res.steps
        st.collisions += res.collisions
        st.trajectory.extend(res.trajectory[1:])
        if st.user_cancel:
            return "cancelled"
        if cancel.is_set():
            return "seen"
        if res.status == "budget_exhausted" and st.steps >= max_steps:
            return "budget"
        return res.status

    def snippet_to(x: float, y: float, radius: float, what: str) -> Snippet:
        p = (executor.last_observation or obs).pose
        return Snippet(
            instruction=what,
            target=Target(x, y, p.level),
            from_area=area.id,
            to_area=area.id,
            arrive_radius=radius,
            max_steps=max_steps,
            index=index,
        )

    def look_around(turns_left: int) -> tuple[str, int]:
        """Turn up to ``turns_left`` steps looking; the outcome and the turns still to do."""
        p = (executor.last_observation or obs).pose
        before = st.steps
        # An unreachable target keeps the executor from ending the turn as "arrived".
        far = snippet_to(p.x + 1e6, p.y, 0.0, f"turn round and look for the {name}")
        out = run(far, _Turner(turns_left, int(Action.TURN_LEFT)), monitor=False)
        return out, max(turns_left - (st.steps - before), 0)

    def face(x: float, y: float) -> str:
        p = (executor.last_observation or obs).pose
        return turn_to(math.atan2(y - p.y, x - p.x))

    def turn_to(yaw: float) -> str:
        p = (executor.last_observation or obs).pose
        diff = math.remainder(yaw - p.yaw, 2 * math.pi)
        n = round(abs(diff) / math.radians(space.turn_deg))
        if n == 0:
            return "arrived"
        act = Action.TURN_LEFT if diff > 0 else Action.TURN_RIGHT
        far = snippet_to(p.x + 1e6, p.y, 0.0, f"turn to look for the {name}")
        return run(far, _Turner(n, int(act)), watch=False, monitor=False)

    def ended(outcome: str) -> SearchResult | None:
        # A halted or stuck drive inside the room only costs that viewpoint: the search goes on.
        if outcome == "cancelled":
            return done("stopped", "cancelled")
        if outcome == "failed":
            return done("failed", st.last.message if st.last else "failed")
        if outcome == "budget":
            return done(
                "not_found", _not_found(name, area, st, visited, len(cov.viewpoints), seen, True)
            )
        return None

    def pursue() -> SearchResult | None:
        """Confirm the candidate, then approach it; the result when found, None to go on."""
        cand = st.candidate
        assert cand is not None and cand.x is not None and cand.y is not None
        # Confirm from where it was seen: close up, a tall or high object leaves the view.
        stop = ended(face(cand.x, cand.y))
        if stop is not None:
            return stop
        target = _confirm(executor, detector, name, min_confidence, st, run)
        st.candidate = None
        if target is None:
            st.false_alarms.append((cand.x, cand.y))
            return None
        for _ in range(_MAX_APPROACHES):
            assert target.x is not None and target.y is not None
            p = (executor.last_observation or obs).pose
            gap = math.hypot(target.x - p.x, target.y - p.y)
            if gap <= approach_m:
                msg = f"found the {name} in {area.label}; stopped beside it"
                return done("found", msg, target)
            # Aim short of the detected point (on the object's face) at free floor.
            k = max(gap - _STAND_OFF_M, 0.0) / gap
            ax, ay = p.x + (target.x - p.x) * k, p.y + (target.y - p.y) * k
            stop = ended(run(snippet_to(ax, ay, 0.3, f"go to the {name}"), watch=False))
            if stop is None:
                stop = ended(face(target.x, target.y))
            if stop is not None:
                return stop
            # Nearer sightings place it better; out of view close up, the estimate stands.
            target = _sighting(executor, detector, name, min_confidence, target) or target
        # Seen, but no way to it: leave it be rather than trying again and again.
        assert target.x is not None and target.y is not None
        st.false_alarms.append((target.x, target.y))
        return None

    plan: list[tuple[float, float] | None] = [None, *cov.viewpoints]
    cells = len(cov.cells) or 1
    cell_arr = np.array(cov.cells) if cov.cells else np.zeros((0, 2))
    seen_mask = np.zeros(len(cell_arr), bool)
    for vp in plan:
        while vp is not None:
            out = run(snippet_to(vp[0], vp[1], 0.35, f"walk on and look for the {name}"))
            stop = ended(out)
            if stop is not None:
                return stop
            if out != "seen":
                break
            found = pursue()
            if found is not None:
                return found
        anchor = (executor.last_observation or obs).pose
        left = turns
        while left > 0:
            out, left = look_around(left)
            stop = ended(out)
            if stop is not None:
                return stop
            if out != "seen":
                break
            heading = (executor.last_observation or obs).pose.yaw
            found = pursue()
            if found is not None:
                return found
            # A false alarm drew the robot away: go on looking from where this look began.
            here = (executor.last_observation or obs).pose
            if math.hypot(here.x - anchor.x, here.y - anchor.y) > 0.35:
                out = run(
                    snippet_to(anchor.x, anchor.y, 0.3, f"look on for the {name}"), watch=False
                )
                stop = ended(out)
                if stop is not None:
                    return stop
            stop = ended(turn_to(heading))
            if stop is not None:
                return stop
        visited += 1
        here = (executor.last_observation or obs).pose
        if len(cell_arr):
            seen_mask |= seen_cells(area, [(here.x, here.y)], cell_arr, sight_m)[0]
        seen = float(seen_mask.sum()) / cells
    return done("not_found", _not_found(name, area, st, visited, len(cov.viewpoints), seen, False))


def _inside(area: Area, x: float, y: float) -> bool:
    """True for points in the room, or on its walls (a detection's depth lands on the face)."""
    if area.contains(x, y):
        return True
    pts = area.polygon
    for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1], strict=True):
        dx, dy = x1 - x0, y1 - y0
        t = max(0.0, min(1.0, ((x - x0) * dx + (y - y0) * dy) / (dx * dx + dy * dy or 1.0)))
        if math.hypot(x - x0 - t * dx, y - y0 - t * dy) <= _WALL_SLACK_M:
            return True
    return False


def _look(
    executor: Executor,
    detector: ObjectDetector,
    area: Area,
    name: str,
    min_confidence: float,
    st: _State,
) -> bool:
    """Ask the detector about the latest frame; True when it holds a new candidate."""
    obs = executor.last_observation
    if obs is None:
        return False
    res = detector.detect(obs, [name])
    for d in res.detections:
        if d.confidence < min_confidence or d.x is None or d.y is None:
            continue
        if not _inside(area, d.x, d.y):
            continue  # seen through a door: another room's, searched when its turn comes
        if any(
            math.hypot(d.x - fx, d.y - fy) < _FALSE_ALARM_RADIUS_M for fx, fy in st.false_alarms
        ):
            continue
        st.detections += 1
        st.candidate = d
        return True
    return False


def _confirm(
    executor: Executor,
    detector: ObjectDetector,
    name: str,
    min_confidence: float,
    st: _State,
    run: Callable[..., str],
) -> ObjectDetection | None:
    """Look again: ahead, a step left, a step right, ahead; two agreeing sightings confirm.

    Returns the latest agreeing detection, or None (a false alarm).
    """
    cand = st.candidate
    assert cand is not None and cand.x is not None and cand.y is not None
    hits: list[ObjectDetection] = []
    for move, n in _CONFIRM_MOVES:
        obs = executor.last_observation
        if obs is None:
            return None
        if move is not None:
            p = obs.pose
            far = Snippet(
                instruction=f"look again for the {name}",
                target=Target(p.x + 1e6, p.y, p.level),
                arrive_radius=0.0,
            )
            run(far, _Turner(n, int(move)), watch=False, monitor=False)
            obs = executor.last_observation
            if obs is None:
                return None
        for d in detector.detect(obs, [name]).detections:
            if d.confidence < min_confidence or d.x is None or d.y is None:
                continue
            if math.hypot(d.x - cand.x, d.y - cand.y) <= _AGREE_M:
                hits.append(d)
                break
        if len(hits) >= 2:
            st.detections += len(hits)
            return hits[-1]
    return None


def _sighting(
    executor: Executor,
    detector: ObjectDetector,
    name: str,
    min_confidence: float,
    near: ObjectDetection,
) -> ObjectDetection | None:
    """A detection of ``name`` in the latest frame that agrees with ``near``, if any."""
    obs = executor.last_observation
    if obs is None or near.x is None or near.y is None:
        return None
    for d in detector.detect(obs, [name]).detections:
        if d.confidence < min_confidence or d.x is None or d.y is None:
            continue
        if math.hypot(d.x - near.x, d.y - near.y) <= 2 * _AGREE_M:
            return d
    return None


def _not_found(
    name: str, area: Area, st: _State, visited: int, planned: int, seen: float, budget: bool
) -> str:
    why = (
        "the step budget ran out"
        if budget
        else "the whole floor was seen"
        if seen >= 0.999
        else "every spot to look from was visited"
    )
    alarms = f"; {len(st.false_alarms)} false alarm(s) checked" if st.false_alarms else ""
    return (
        f"no {name} in {area.label}: looked around at {visited} of {planned + 1} spots, "
        f"{seen:.0%} of the floor seen, {why}{alarms}"
    )
