"""What a halt was caused by, judged from the simulator's truth at the moment it fired.

The benchmark wraps an episode's monitor in a :class:`CauseTagger`: each :class:`Halt` it passes
on is tagged with what really stood on the way from the robot's true pose to the halted passage
at that step (:func:`halt_cause`): ``blocked`` (the task's blocked passage: a detection, not a
false halt), ``walker`` (a walking person), ``clutter`` (the profile's passable box),
``obstacle`` (the task's obstacle, seen from another passage) or ``none`` (nothing: depth noise,
drift or the scorer's own error). The methods never see the tags; the report counts false
halts by cause, which says where patience or a better scorer would help.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from haltnav_agent.protocols import Monitor
from haltnav_agent.types import Decision, Halt, Observation, Pose, Snippet

__all__ = ["HALT_CAUSES", "CauseTagger", "HaltCause", "Scene", "false_by_cause", "halt_cause"]

HaltCause = Literal["blocked", "walker", "clutter", "obstacle", "none"]
HALT_CAUSES: tuple[HaltCause, ...] = ("blocked", "walker", "clutter", "obstacle", "none")

# A thing counts as on the way when it stands this close to the segment from the robot to the
# passage midpoint, or to the midpoint itself (a person in the doorway, a box by the jamb).
_NEAR_WAY_M = 0.9


@dataclass(frozen=True)
class Scene:
    """What stood where at one step (true positions, map frame).

    Attributes:
        robot: The robot's true pose.
        walkers: Walking people.
        clutter: The profile's passable boxes.
        obstacles: The task's injected obstacles (a closed door is its passage, not here).
    """

    robot: Pose
    walkers: tuple[tuple[float, float], ...] = ()
    clutter: tuple[tuple[float, float], ...] = ()
    obstacles: tuple[tuple[float, float], ...] = ()


def _to_segment(p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    n2 = dx * dx + dy * dy
    t = 0.0 if n2 <= 0.0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / n2))
    return math.hypot(p[0] - (ax + t * dx), p[1] - (ay + t * dy))


def halt_cause(
    scene: Scene,
    passage: str | None,
    midpoint: tuple[float, float] | None,
    blocked_passage: str | None,
) -> HaltCause:
    """The cause of a halt at ``passage`` (midpoint ``midpoint``) in ``scene``.

    The blocked passage wins; then the nearest walker, clutter box or obstacle on the way.
    """
    if passage is not None and passage == blocked_passage:
        return "blocked"
    if midpoint is None:
        return "none"
    robot = (scene.robot.x, scene.robot.y)
    best: tuple[float, HaltCause] = (math.inf, "none")
    groups: tuple[tuple[HaltCause, Iterable[tuple[float, float]]], ...] = (
        ("walker", scene.walkers), ("clutter", scene.clutter), ("obstacle", scene.obstacles),
    )  # fmt: skip
    for cause, points in groups:
        for p in points:
            to_door = math.hypot(p[0] - midpoint[0], p[1] - midpoint[1])
            d = min(_to_segment(p, robot, midpoint), to_door)
            if d <= _NEAR_WAY_M and d < best[0]:
                best = (d, cause)
    return best[1]


class CauseTagger:
    """A monitor that passes every decision of ``inner`` on and tags each halt's cause.

    Args:
        inner: The episode's monitor.
        scene: Returns the true scene now (called only when a halt fires).
        midpoint: A passage's midpoint by id (None: unknown).
        blocked_passage: The task's blocked passage in the O setting.
    """

    def __init__(
        self,
        inner: Monitor,
        scene: Callable[[], Scene],
        midpoint: Callable[[str], tuple[float, float] | None],
        blocked_passage: str | None = None,
    ) -> None:
        self.inner = inner
        self._scene = scene
        self._midpoint = midpoint
        self.blocked_passage = blocked_passage
        self.causes: list[HaltCause] = []
        self.passages: list[str | None] = []  # each tagged halt's passage, beside its cause

    def __getattr__(self, name: str) -> Any:
        # look_at, stats and the like come from the wrapped monitor.
        return getattr(self.inner, name)

    def reset(self, snippet: Snippet) -> None:
        """Reset the wrapped monitor."""
        self.inner.reset(snippet)

    def check(self, observation: Observation, snippet: Snippet) -> Decision:
        """The wrapped monitor's decision; a halt's cause is recorded."""
        decision = self.inner.check(observation, snippet)
        if isinstance(decision, Halt):
            pid = decision.passage
            mid = self._midpoint(pid) if pid is not None else None
            self.causes.append(halt_cause(self._scene(), pid, mid, self.blocked_passage))
            self.passages.append(pid)
        return decision


def false_by_cause(causes: Sequence[str]) -> dict[str, int]:
    """Counts of the false halts (every cause but ``blocked``) by cause."""
    out: dict[str, int] = {c: 0 for c in HALT_CAUSES if c != "blocked"}
    for c in causes:
        if c in out:
            out[c] += 1
    return out
