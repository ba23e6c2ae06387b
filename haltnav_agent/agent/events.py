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
    "HaltRaised",
    "LLMCalled",
    "MapUpdated",
    "PROGRESS_EVENTS",
    "Replanned",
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
class EpisodeFinished:
    """The episode ended."""

    status: str
    success: bool
    message: str
    kind: Literal["finished"] = "finished"


Event = (
    SnippetDispatched
    | StepTaken
    | SnippetEnded
    | HaltRaised
    | MapUpdated
    | Replanned
    | ToolExecuted
    | LLMCalled
    | EpisodeFinished
)

PROGRESS_EVENTS = (SnippetDispatched, SnippetEnded, Replanned, MapUpdated, EpisodeFinished)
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
