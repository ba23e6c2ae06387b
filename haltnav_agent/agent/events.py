"""Typed events of a navigation episode, and the bus that hands them to subscribers.

The CLI's live account, embedding apps and telemetry all subscribe to the same stream. A
subscriber that raises is dropped from that event only and never breaks the episode.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

__all__ = [
    "EpisodeFinished",
    "Event",
    "EventBus",
    "GoalSet",
    "HaltRaised",
    "LLMCalled",
    "MapUpdated",
    "PROGRESS_EVENTS",
    "Replanned",
    "RoomSearched",
    "RoutePlanned",
    "SnippetDispatched",
    "SnippetEnded",
    "StepTaken",
    "ToolExecuted",
]

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SnippetDispatched:
    """A snippet was handed to the executor."""

    index: int
    instruction: str
    target_passage: str | None
    from_area: str | None
    to_area: str | None
    kind: Literal["snippet_dispatched"] = "snippet_dispatched"


@dataclass(frozen=True)
class StepTaken:
    """The executor took one action."""

    step: int
    action: int
    pose: tuple[float, float, str | None, float]
    collided: bool
    kind: Literal["step"] = "step"


@dataclass(frozen=True)
class SnippetEnded:
    """A snippet ended with a status."""

    index: int
    status: str
    steps: int
    area: str | None
    message: str
    kind: Literal["snippet_ended"] = "snippet_ended"


@dataclass(frozen=True)
class HaltRaised:
    """The monitor halted a snippet."""

    halt_kind: str
    reason: str
    passage: str | None
    score: float
    kind: Literal["halt"] = "halt"


@dataclass(frozen=True)
class MapUpdated:
    """The belief changed: a passage, a passage pair or an area was blocked or restored."""

    change: str
    target: str
    reason: str
    kind: Literal["map_updated"] = "map_updated"


@dataclass(frozen=True)
class Replanned:
    """A fresh route was computed (or none exists)."""

    status: str
    areas: tuple[str, ...]
    passages: tuple[str, ...]
    cost_m: float | None
    kind: Literal["replanned"] = "replanned"


@dataclass(frozen=True)
class RoutePlanned:
    """The planner answered a route request (``get_route`` or ``replan``).

    Attributes:
        status: ``ok``, ``no_route`` or ``unmet``.
        passages: Passage ids crossed, in order (empty without a route).
        polyline: The route's points ``(x, y, level)``, start to goal (empty without a route).
    """

    status: str
    passages: tuple[str, ...]
    polyline: tuple[tuple[float, float, str | None], ...]
    kind: Literal["route_planned"] = "route_planned"


@dataclass(frozen=True)
class ToolExecuted:
    """A tool call was answered."""

    name: str
    arguments: dict[str, Any] | None
    is_error: bool
    summary: str
    kind: Literal["tool"] = "tool"


@dataclass(frozen=True)
class LLMCalled:
    """The dispatcher model was called once."""

    iteration: int
    prompt_tokens: int
    completion_tokens: int
    tool_calls: tuple[str, ...]
    kind: Literal["llm_call"] = "llm_call"


@dataclass(frozen=True)
class GoalSet:
    """The dispatcher committed a goal: the grounding it chose for the user's words.

    Attributes:
        instruction: The user's words.
        query: What the dispatcher set (a candidate reference, a place name...).
        area: The goal area id.
        name: The goal area's name.
        level: Its level.
        object: The object the goal is, if any.
        cost_m: The route cost from the robot when ``find_places`` measured it.
        alternatives: Names of the candidates to try after it, in order.
        search: The goal is a room to search for ``object`` (the map does not place it).
    """

    instruction: str
    query: str
    area: str
    name: str
    level: str | None
    object: str | None = None
    cost_m: float | None = None
    alternatives: tuple[str, ...] = ()
    search: bool = False
    kind: Literal["goal_set"] = "goal_set"

    def describe(self) -> str:
        """One line for people: the words, what they grounded to, and the alternatives."""
        what = f"the {self.object} in {self.name}" if self.object else self.name
        if self.search:
            what = f"search {self.name} for the {self.object}"
        cost = f", {self.cost_m:.0f} m away" if self.cost_m is not None else ""
        also = f"; then {', '.join(self.alternatives)}" if self.alternatives else ""
        return f"goal {self.instruction!r} -> {what} (level {self.level}{cost}){also}"


@dataclass(frozen=True)
class RoomSearched:
    """A room was searched for the goal object.

    Attributes:
        area: The room's id.
        name: The room's name.
        object: The object searched for.
        status: ``found``, ``not_found``, ``stopped`` or ``failed``.
        message: What the search did (viewpoints, floor seen, false alarms).
        next_name: The next room to try after a ``not_found``, if one is left.
    """

    area: str
    name: str
    object: str
    status: str
    message: str = ""
    next_name: str | None = None
    kind: Literal["room_searched"] = "room_searched"

    def describe(self) -> str:
        """One line for people: "not in the kitchen, trying the living room"."""
        if self.status == "found":
            return f"found the {self.object} in {self.name}"
        if self.status != "not_found":
            return f"the search of {self.name} {self.status}: {self.message}"
        then = f", trying {self.next_name}" if self.next_name else "; no room is left to try"
        return f"not in {self.name}{then}"


@dataclass(frozen=True)
class EpisodeFinished:
    """The episode ended."""

    status: str
    success: bool
    message: str
    kind: Literal["finished"] = "finished"


Event = (
    GoalSet
    | SnippetDispatched
    | StepTaken
    | SnippetEnded
    | HaltRaised
    | MapUpdated
    | Replanned
    | RoutePlanned
    | RoomSearched
    | ToolExecuted
    | LLMCalled
    | EpisodeFinished
)

PROGRESS_EVENTS = (
    SnippetDispatched,
    SnippetEnded,
    Replanned,
    MapUpdated,
    RoomSearched,
    EpisodeFinished,
)
"""The events that mark an episode's progress: not steps, tool or model calls, nor halts."""


@dataclass
class EventBus:
    """Delivers events to subscribers in subscription order and keeps a log of them.

    Attributes:
        keep_steps: Whether ``StepTaken`` events go into the log (they are many).
    """

    keep_steps: bool = False
    log: list[Event] = field(default_factory=list)
    _subscribers: list[Callable[[Event], None]] = field(default_factory=list)

    def subscribe(self, fn: Callable[[Event], None]) -> Callable[[], None]:
        """Add a subscriber; returns a function that removes it."""
        self._subscribers.append(fn)
        return lambda: self._subscribers.remove(fn) if fn in self._subscribers else None

    def emit(self, event: Event) -> None:
        """Log the event and hand it to every subscriber."""
        if self.keep_steps or not isinstance(event, StepTaken):
            self.log.append(event)
        for fn in list(self._subscribers):
            try:
                fn(event)
            except Exception:  # a broken subscriber must not break the robot's episode
                _log.exception("event subscriber %r failed on %s", fn, event.kind)
