"""The observer that records a navigator's episodes for any number of sinks.

:class:`EpisodeTap` subscribes to a :class:`~haltnav_agent.agent.navigator.Navigator`'s events
and reads the camera frame the executor just produced (``executor.last_observation``) on each
step, so nothing in the loop knows it is recorded. It keeps a simulated clock: every executor step
advances it by ``step_s``; tool calls, halts and belief updates happen between steps and carry the
time of the step before them. The clock runs on across the episodes of one navigator (a chat).

Sinks get a typed timeline: the scene at the start, one frame per step, the planned route on each
replan, the driven path now and then, the map state (closed passages, the goal) when it changes,
and every other event as a JSON-ready note on a channel. A sink that fails is reported in
:attr:`EpisodeTap.outcome` and dropped; the episode goes on (the event bus shields it too).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, Protocol

from haltnav_agent.agent.events import (
    EpisodeFinished,
    Event,
    GoalSet,
    HaltRaised,
    MapUpdated,
    RoutePlanned,
    StepTaken,
    ToolExecuted,
)
from haltnav_agent.errors import HaltnavError, OutputError
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.outputs import WriteOutcome
from haltnav_agent.types import Observation, Pose

if TYPE_CHECKING:
    from haltnav_agent.agent.navigator import Navigator

__all__ = [
    "LEVEL_HEIGHT_M",
    "STEP_S",
    "Channel",
    "EpisodeTap",
    "MapState",
    "Scene",
    "Sink",
    "SinkFactory",
    "combine_outcomes",
    "level_z",
    "pose_from",
]

_log = logging.getLogger(__name__)

STEP_S = 0.5
"""Simulated seconds per executor step: a 0.25 m forward step at 0.5 m/s."""
LEVEL_HEIGHT_M = 3.0
"""Height between the levels of a multi-level map in the 3-D views."""
DRIVEN_EVERY = 10
"""Steps between two messages of the driven path (it is sent whole each time)."""

Channel = Literal["tool_calls", "halts", "belief", "events"]
"""Where a note goes: tool calls, monitor halts, belief updates, everything else."""


def level_z(m: OsmAGMap, level: str | None) -> float:
    """The height at which ``level`` is drawn: its rank among the map's levels."""
    levels = m.levels
    return LEVEL_HEIGHT_M * levels.index(level) if level in levels else 0.0


def pose_from(value: object) -> Pose | None:
    """A pose from a :class:`Pose` or ``[x, y, level, yaw]`` (a backend's ``info`` entry)."""
    if isinstance(value, Pose):
        return value
    if isinstance(value, Sequence) and not isinstance(value, str) and len(value) == 4:
        x, y, level, yaw = value
        return Pose(float(x), float(y), None if level is None else str(level), float(yaw))
    return None


@dataclass(frozen=True, eq=False)
class Scene:
    """What a sink needs before the first frame.

    Attributes:
        name: The episode's file stem (``episode-0001``, a benchmark key ...).
        map: The map.
        start: The first observation.
        t_ns: Simulated time of the start.
    """

    name: str
    map: OsmAGMap
    start: Observation
    t_ns: int


@dataclass(frozen=True)
class MapState:
    """The belief as drawn: closed passages and blocked areas (id -> why), and the goal.

    Attributes:
        closed: Passage id to the reason it is believed closed.
        blocked_areas: Area id to the reason it is believed impassable.
        goal: ``(x, y, level)`` of the goal, once one is set.
        goal_label: The goal's name.
    """

    closed: Mapping[str, str] = field(default_factory=dict)
    blocked_areas: Mapping[str, str] = field(default_factory=dict)
    goal: tuple[float, float, str | None] | None = None
    goal_label: str = ""


class Sink(Protocol):
    """Receives one episode's timeline; ``end`` returns the files it wrote."""

    def begin(self, scene: Scene) -> None:
        """The episode starts (the start frame follows as the first ``frame``)."""
        ...

    def frame(self, t_ns: int, step: int, obs: Observation) -> None:
        """The camera frame and pose after a step (step 0: the start)."""
        ...

    def path(self, t_ns: int, kind: Literal["planned", "driven"], poses: Sequence[Pose]) -> None:
        """The planned route (on each replan) or the path driven so far."""
        ...

    def map_state(self, t_ns: int, state: MapState) -> None:
        """The belief changed (and at the start)."""
        ...

    def note(self, t_ns: int, channel: Channel, payload: Mapping[str, Any]) -> None:
        """A tool call, halt, belief update or other event, JSON-ready."""
        ...

    def end(self, t_ns: int) -> Sequence[Path]:
        """The episode ended; flush and return the files written.

        Raises:
            OutputError: The recording could not be written.
        """
        ...


SinkFactory = Callable[[Scene], Sink]
"""Makes the sink of one episode."""


def combine_outcomes(*outcomes: WriteOutcome) -> WriteOutcome:
    """One outcome for several calls' writes."""
    written = tuple(p for o in outcomes for p in o.written)
    errors = tuple(e for o in outcomes for e in o.errors)
    status: Literal["written", "partial", "failed", "none"] = (
        ("partial" if written else "failed") if errors else ("written" if written else "none")
    )
    return WriteOutcome(status, written, errors)


def _jsonable(event: Event) -> dict[str, Any]:
    return dataclasses.asdict(event)


class EpisodeTap:
    """Records every episode a navigator runs, into the sinks that ``factories`` make.

    Args:
        navigator: The navigator to observe (subscribed at once).
        factories: One sink factory per output (MCAP files, a Rerun view ...).
        step_s: Simulated seconds per executor step.
        name: The episode file stem; ``{n}`` is the episode number (1-based).
    """

    def __init__(
        self,
        navigator: Navigator,
        factories: Sequence[SinkFactory],
        *,
        step_s: float = STEP_S,
        name: str = "episode-{n:04d}",
    ) -> None:
        if not step_s > 0.0:
            raise HaltnavError(f"step_s must be positive, got {step_s}")
        self.navigator = navigator
        self.factories = tuple(factories)
        self.step_ns = int(round(step_s * 1e9))
        self.name = name
        self.t_ns = 0
        self.episodes = 0
        self._sinks: list[Sink] = []
        self._open = False
        self._steps = 0
        self._driven: list[Pose] = []
        self._goal: tuple[float, float, str | None] | None = None
        self._goal_label = ""
        self._written: list[Path] = []
        self._errors: list[OutputError] = []
        navigator.subscribe(self.on_event)

    @property
    def outcome(self) -> WriteOutcome:
        """The files written so far and why others were not."""
        return combine_outcomes(WriteOutcome("none", tuple(self._written), tuple(self._errors)))

    # ---- the event stream ------------------------------------------------------------------

    def on_event(self, event: Event) -> None:
        """Handle one event of the navigator's stream."""
        if not self._open:
            self._begin()
        if isinstance(event, StepTaken):
            self._step()
            return
        t = self.t_ns
        if isinstance(event, GoalSet):
            area = self.navigator.map.areas.get(event.area)
            if area is not None:
                cx, cy = area.centroid
                self._goal, self._goal_label = (cx, cy, area.level), event.name
            self._each(lambda s: s.map_state(t, self._state()))
        elif isinstance(event, RoutePlanned) and event.polyline:
            # The route ends at the goal point, a better place for the marker than the centroid.
            self._goal = event.polyline[-1]
            self._each(lambda s: s.path(t, "planned", _route_poses(event, self._pose())))
            self._each(lambda s: s.map_state(t, self._state()))
        elif isinstance(event, MapUpdated):
            self._each(lambda s: s.map_state(t, self._state()))
        payload = {"t": t / 1e9, "step": self._steps, **_jsonable(event)}
        if isinstance(event, HaltRaised):
            payload["pose"] = self._pose().as_list()
        channel: Channel = (
            "tool_calls"
            if isinstance(event, ToolExecuted)
            else "halts"
            if isinstance(event, HaltRaised)
            else "belief"
            if isinstance(event, MapUpdated)
            else "events"
        )
        self._each(lambda s: s.note(t, channel, payload))
        if isinstance(event, EpisodeFinished):
            self._end()

    def _begin(self) -> None:
        nav = self.navigator
        start = nav.observation or nav.executor.last_observation
        if start is None:
            return
        self.episodes += 1
        self._open = True
        self._steps = 0
        self._driven = [start.pose]
        self._goal, self._goal_label = None, ""
        scene = Scene(self.name.format(n=self.episodes), nav.map, start, self.t_ns)
        self._sinks = []
        for make in self.factories:
            try:
                self._sinks.append(make(scene))
            except OutputError as exc:
                self._errors.append(exc)
        self._each(lambda s: s.begin(scene))
        self._each(lambda s: s.frame(scene.t_ns, 0, start))
        self._each(lambda s: s.map_state(scene.t_ns, self._state()))

    def _step(self) -> None:
        obs = self.navigator.executor.last_observation
        if obs is None:
            return
        self._steps += 1
        self.t_ns += self.step_ns
        self._driven.append(obs.pose)
        t, k = self.t_ns, self._steps
        self._each(lambda s: s.frame(t, k, obs))
        if k % DRIVEN_EVERY == 0:
            self._each(lambda s: s.path(t, "driven", self._driven))

    def _end(self) -> None:
        t = self.t_ns
        self._each(lambda s: s.path(t, "driven", self._driven))
        for sink in self._sinks:
            try:
                self._written.extend(sink.end(t))
            except OutputError as exc:
                self._errors.append(exc)
        self._sinks = []
        self._open = False
        # The next episode starts one step later, so its start frame never shares a stamp.
        self.t_ns += self.step_ns

    # ---- helpers ---------------------------------------------------------------------------

    def _each(self, call: Callable[[Sink], None]) -> None:
        for sink in list(self._sinks):
            try:
                call(sink)
            except OutputError as exc:
                self._errors.append(exc)
                self._sinks.remove(sink)
            except Exception as exc:  # a broken sink must not stop the others
                _log.exception("recording sink %r failed", sink)
                self._errors.append(
                    OutputError(type(sink).__name__, f"{type(exc).__name__}: {exc}")
                )
                self._sinks.remove(sink)

    def _pose(self) -> Pose:
        return self._driven[-1] if self._driven else Pose(0.0, 0.0)

    def _state(self) -> MapState:
        belief = self.navigator.planner.belief
        return MapState(
            closed={pid: b.reason for pid, b in belief.closed.items()},
            blocked_areas={aid: b.reason for aid, b in belief.blocked_areas.items()},
            goal=self._goal,
            goal_label=self._goal_label,
        )


def _route_poses(event: RoutePlanned, here: Pose) -> list[Pose]:
    """The route's points as poses, each facing the next (the last keeps the one before)."""
    pts = event.polyline
    out: list[Pose] = []
    yaw = here.yaw
    for i, (x, y, level) in enumerate(pts):
        if i + 1 < len(pts) and (pts[i + 1][0], pts[i + 1][1]) != (x, y):
            yaw = math.atan2(pts[i + 1][1] - y, pts[i + 1][0] - x)
        out.append(Pose(x, y, level, yaw))
    return out
