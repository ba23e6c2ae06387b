"""The typed record of one navigation episode."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, get_args

from haltnav_agent.agent.events import Event
from haltnav_agent.messages import Message
from haltnav_agent.types import Pose, SnippetResult

if TYPE_CHECKING:
    from haltnav_agent.agent.context import NavContext

__all__ = ["EPISODE_STATUSES", "Episode", "EpisodeStatus", "object_outcome"]

EpisodeStatus = Literal[
    "succeeded",
    "failed",
    "no_route",
    "unresolved_goal",
    "step_budget",
    "token_budget",
    "env_step_budget",
    "no_finish",
    "malformed_calls",
    "llm_error",
    "backend_error",
    "cancelled",
]
EPISODE_STATUSES: tuple[str, ...] = get_args(EpisodeStatus)


@dataclass(frozen=True)
class Episode:
    """What happened in one episode.

    Attributes:
        status: How it ended. ``succeeded`` needs ``finish(success=true)`` at the goal;
            ``step_budget`` and ``token_budget`` mean the dispatcher ran out of iterations
            (the paper's I_max) or tokens; ``env_step_budget`` that the robot's step budget
            ran out; ``no_finish`` that the model stopped calling tools; ``backend_error`` that
            the robot, simulator or remote policy failed several snippets in a row (the message
            names it).
        success: True only for ``succeeded``.
        goal: The goal as given.
        goal_area: The goal area id the dispatcher set, if it set one.
        message: A closing sentence.
        steps: Executor steps over all snippets.
        snippets: Snippets dispatched.
        halts: Monitor halts.
        replans: ``replan`` calls.
        invalidated: Passages (or ``area:p1~p2`` pairs) invalidated, in order.
        llm_calls: Dispatcher model calls.
        prompt_tokens: Prompt tokens over all calls.
        completion_tokens: Completion tokens over all calls.
        path_length_m: Euclidean path length driven.
        collisions: Steps whose action was blocked.
        start_pose: Where the episode started.
        final_pose: Where the robot is at the end.
        stop_called: Whether the last snippet ended with the policy's STOP.
        trajectory: Every pose, start to end.
        snippet_results: Each snippet's result.
        transcript: Every message exchanged with the model, in order.
        events: The event log.
        belief: The map belief at the end (closed passages, blocked areas and pairs, history).
        goal_name: The goal area's name, if a goal was set.
        goal_object: The object the goal is, if any (mapped, or searched for).
        rooms_searched: Rooms searched for the goal object, in order (``None``: not an object
            goal; empty: it was mapped, no search).
        object_found: The robot found the object and stopped beside it (``None``: not an
            object goal).
        object_position: Where the robot knows the object is ``(x, y, level)``: the map's node,
            or where the detector placed it.
        distance_to_object_m: From the final pose to ``object_position``.
        search_steps: Steps spent searching rooms.
        detections: Detections of the object during the searches, confirmed or not.
    """

    status: EpisodeStatus
    success: bool
    goal: str
    goal_area: str | None
    message: str
    steps: int
    snippets: int
    halts: int
    replans: int
    invalidated: tuple[str, ...]
    llm_calls: int
    prompt_tokens: int
    completion_tokens: int
    path_length_m: float
    collisions: int
    start_pose: Pose
    final_pose: Pose
    stop_called: bool = False
    trajectory: tuple[Pose, ...] = ()
    snippet_results: tuple[SnippetResult, ...] = ()
    transcript: tuple[Message, ...] = ()
    events: tuple[Event, ...] = ()
    belief: Mapping[str, Any] = field(default_factory=dict)
    goal_name: str | None = None
    goal_object: str | None = None
    rooms_searched: tuple[str, ...] | None = None
    object_found: bool | None = None
    object_position: tuple[float, float, str | None] | None = None
    distance_to_object_m: float | None = None
    search_steps: int = 0
    detections: int = 0

    @property
    def tokens(self) -> int:
        """Prompt plus completion tokens."""
        return self.prompt_tokens + self.completion_tokens

    def summary(self) -> dict[str, Any]:
        """The JSON summary that ``haltnav run --json`` prints."""
        return {
            "success": self.success,
            "status": self.status,
            "goal": self.goal,
            "goal_area": self.goal_area,
            "goal_name": self.goal_name,
            "goal_object": self.goal_object,
            "message": self.message,
            "steps": self.steps,
            "snippets": self.snippets,
            "halts": self.halts,
            "replans": self.replans,
            "invalidated": list(self.invalidated),
            "llm_calls": self.llm_calls,
            "tokens": self.tokens,
            "prompt_tokens": self.prompt_tokens,
            "completion_tokens": self.completion_tokens,
            "collisions": self.collisions,
            "path_length_m": round(self.path_length_m, 3),
            "start_pose": self.start_pose.as_list(),
            "final_pose": self.final_pose.as_list(),
            "rooms_searched": None if self.rooms_searched is None else list(self.rooms_searched),
            "object_found": self.object_found,
            "object_position": None if self.object_position is None else list(self.object_position),
            "distance_to_object_m": self.distance_to_object_m,
        }


def object_outcome(ctx: NavContext) -> dict[str, Any]:
    """The object fields of an episode's record (all ``None`` for a place goal).

    A searched object is where the detector placed it; a mapped one where its node stands.
    """
    g = ctx.goal
    if g is None or not (g.search_object or g.object_name):
        return {}
    p = ctx.pose
    pos = ctx.object_position
    if g.search_object is None:
        name = (g.object_name or "").casefold()
        nodes = [o for o in ctx.map.objects if o.area == g.area_id and o.name.casefold() == name]
        near = min(nodes, key=lambda o: math.hypot(o.x - p.x, o.y - p.y), default=None)
        pos = (near.x, near.y, near.level or g.place.level) if near is not None else None
    # finish(success=true) is the dispatcher's STOP; a search goal's needs the find.
    found = ctx.finished == "succeeded" and pos is not None
    return {
        "goal_object": g.object_name or g.search_object,
        "rooms_searched": tuple(s.area for s in ctx.searches),
        "object_found": found,
        "object_position": pos,
        "distance_to_object_m": (
            None if pos is None else round(math.hypot(pos[0] - p.x, pos[1] - p.y), 3)
        ),
        "search_steps": sum(s.steps for s in ctx.searches),
        "detections": sum(s.detections for s in ctx.searches),
    }
