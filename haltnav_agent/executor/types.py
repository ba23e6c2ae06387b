"""Value types shared by backends, local policies, the executor and monitors.

Poses are ``(x, y, level, yaw)`` in the map's local metres; ``yaw`` is in radians, 0 pointing east
(+x) and growing counter-clockwise, so ``yaw = pi/2`` faces north.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import IntEnum
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from haltnav_agent.rvh.types import Halt

__all__ = [
    "Action",
    "ActionSpace",
    "Observation",
    "Pose",
    "Snippet",
    "SnippetResult",
    "SnippetStatus",
    "StepEvent",
    "Target",
]


class Action(IntEnum):
    """Discrete actions with the integer codes shared by VLN-CE, StreamVLN and InternNav."""

    STOP = 0
    FORWARD = 1
    TURN_LEFT = 2
    TURN_RIGHT = 3
    LOOK_UP = 4
    LOOK_DOWN = 5


@dataclass(frozen=True)
class ActionSpace:
    """Step sizes of the discrete action space (VLN-CE R2R by default).

    Attributes:
        forward_m: Metres per FORWARD.
        turn_deg: Degrees per TURN_LEFT / TURN_RIGHT.
        allowed: The action codes a backend accepts.
    """

    forward_m: float = 0.25
    turn_deg: float = 15.0
    allowed: tuple[int, ...] = (0, 1, 2, 3)

    @property
    def turn_rad(self) -> float:
        """Turn step in radians."""
        return math.radians(self.turn_deg)


@dataclass(frozen=True)
class Pose:
    """A robot pose on the map.

    Attributes:
        x: Metres east of the map root.
        y: Metres north of the map root.
        level: The map level the robot is on.
        yaw: Heading in radians (0 east, counter-clockwise).
    """

    x: float
    y: float
    level: str | None = None
    yaw: float = 0.0

    def distance_to(self, x: float, y: float) -> float:
        """Planar distance to a point."""
        return math.hypot(x - self.x, y - self.y)

    def as_list(self) -> list[Any]:
        """``[x, y, level, yaw]`` for JSON."""
        return [round(self.x, 4), round(self.y, 4), self.level, round(self.yaw, 4)]


@dataclass(frozen=True)
class Target:
    """A point to reach: ``(x, y)`` on ``level``."""

    x: float
    y: float
    level: str | None = None


@dataclass(frozen=True, eq=False)
class Observation:
    """What a backend returns after a reset or a step.

    Attributes:
        rgb: ``uint8`` image of shape ``(H, W, 3)``.
        depth: ``float32`` metres of shape ``(H, W)``; 0 where nothing is in range.
        pose: The robot pose after the step.
        collided: True when the last action was blocked (fully or partly) by an obstacle.
        step: Steps taken since the last reset.
        hfov_deg: Horizontal field of view of the camera.
        info: Backend-specific extras (never needed by the core).
    """

    rgb: npt.NDArray[np.uint8]
    depth: npt.NDArray[np.float32]
    pose: Pose
    collided: bool = False
    step: int = 0
    hfov_deg: float = 79.0
    info: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Snippet:
    """One door-to-door leg handed to the local policy.

    Attributes:
        instruction: The natural-language instruction for the leg.
        target: Where the leg ends (just past the target passage, or the goal point).
        target_passage: The passage the leg goes through, if it ends at a door.
        passage_segment: That passage's endpoints in metres, so policies and scorers know where
            the door is (a robot localised on the map knows this).
        from_area: The area the leg starts in.
        to_area: The area the leg ends in.
        arrive_radius: Distance to ``target`` that counts as arrived.
        max_steps: Step budget for the leg.
        index: Position of the leg in the episode.
    """

    instruction: str
    target: Target
    target_passage: str | None = None
    passage_segment: tuple[tuple[float, float], tuple[float, float]] | None = None
    from_area: str | None = None
    to_area: str | None = None
    arrive_radius: float = 0.5
    max_steps: int = 200
    index: int = 0


@dataclass(frozen=True)
class StepEvent:
    """One executed action, as the executor reports it to ``on_step`` subscribers.

    Attributes:
        step: Steps taken in the current snippet, this one included (1-based).
        action: The action code sent to the backend.
        pose: The robot pose after the action.
        collided: True when the backend blocked the action.
        snippet_index: :attr:`Snippet.index` of the running snippet.
    """

    step: int
    action: int
    pose: Pose
    collided: bool
    snippet_index: int = 0
    kind: Literal["step"] = "step"


SnippetStatus = Literal["arrived", "halted", "stopped", "budget_exhausted", "failed"]


@dataclass(frozen=True)
class SnippetResult:
    """How one snippet ended.

    Attributes:
        status: ``arrived`` (within the arrive radius), ``halted`` (the monitor interrupted it),
            ``stopped`` (the policy said STOP elsewhere), ``budget_exhausted`` or ``failed``
            (backend or policy error; see ``message``).
        snippet: The snippet that ran.
        steps: Actions executed.
        collisions: Steps whose action was blocked.
        trajectory: Poses from the start of the snippet to its end.
        final_pose: Where the robot is now.
        halt: The monitor's halt, when ``status == "halted"``.
        message: A short account for people and LLMs.
        stop_called: True when the policy emitted STOP.
        backend_error: For a ``failed`` snippet whose backend or remote policy raised
            :class:`~haltnav_agent.errors.BackendError`: which backend (its URL or name, or
            ``"backend"`` when it did not say); None otherwise. The dispatcher loop ends the
            episode after a few of these in a row.
    """

    status: SnippetStatus
    snippet: Snippet
    steps: int
    collisions: int
    trajectory: tuple[Pose, ...]
    final_pose: Pose
    halt: Halt | None = None
    message: str = ""
    stop_called: bool = False
    backend_error: str | None = None

    @property
    def path_length_m(self) -> float:
        """Sum of Euclidean displacements along the trajectory."""
        t = self.trajectory
        return sum(math.hypot(b.x - a.x, b.y - a.y) for a, b in zip(t, t[1:], strict=False))
