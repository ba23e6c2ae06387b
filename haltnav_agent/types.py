"""The value types every layer shares: poses, observations, snippets, monitor decisions.

They sit on the ground floor beside :mod:`haltnav_agent.protocols` so that backends, local
policies, the planner, the executor, monitors and the data pipeline can all speak them without
importing one another.

Poses are ``(x, y, level, yaw)`` in the map's local metres; ``yaw`` is in radians, 0 pointing east
(+x) and growing counter-clockwise, so ``yaw = pi/2`` faces north.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any, Literal, TypeAlias

import numpy as np
import numpy.typing as npt

__all__ = [
    "GOAL_ARRIVE_RADIUS_M",
    "PASSAGE_ARRIVE_RADIUS_M",
    "SNIPPET_MAX_STEPS",
    "THROUGH_MARGIN_M",
    "Action",
    "ActionSpace",
    "Continue",
    "Decision",
    "DepthImage",
    "DetectionResult",
    "Halt",
    "HaltKind",
    "ObjectDetection",
    "Observation",
    "PerturbResult",
    "Pose",
    "RGBImage",
    "ScoreStatus",
    "Snippet",
    "SnippetResult",
    "SnippetStatus",
    "StepEvent",
    "Target",
    "TraversabilityScore",
]

HaltKind = Literal["collision", "visual"]
ScoreStatus = Literal["ok", "unavailable", "error"]

RGBImage: TypeAlias = npt.NDArray[np.uint8]
"""A camera frame: ``uint8`` of shape ``(H, W, 3)``."""
DepthImage: TypeAlias = npt.NDArray[np.float32]
"""Depth in metres, ``float32`` of shape ``(H, W)``; 0 where nothing is in range."""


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

    rgb: RGBImage
    depth: DepthImage
    pose: Pose
    collided: bool = False
    step: int = 0
    hfov_deg: float = 79.0
    info: Mapping[str, Any] = field(default_factory=dict)


# Where door legs end and what counts as arrived. A door leg's target lies THROUGH_MARGIN_M
# past the door, so PASSAGE_ARRIVE_RADIUS_M still leaves the robot beyond the frame; the goal leg
# ends at a point an object stands near, where a looser radius does.
THROUGH_MARGIN_M = 0.6
PASSAGE_ARRIVE_RADIUS_M = 0.5
GOAL_ARRIVE_RADIUS_M = 0.75
SNIPPET_MAX_STEPS = 200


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
    arrive_radius: float = PASSAGE_ARRIVE_RADIUS_M
    max_steps: int = SNIPPET_MAX_STEPS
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


@dataclass(frozen=True)
class Continue:
    """Keep executing the snippet."""

    kind: Literal["continue"] = "continue"


@dataclass(frozen=True)
class Halt:
    """Stop the snippet now.

    Attributes:
        halt_kind: ``collision`` (bottom-up: repeated bumps) or ``visual`` (top-down: the way to
            the target passage looks blocked).
        reason: A short account for people and LLMs.
        score: The traversability score (visual) or the collision count (collision).
        passage: The passage the halt concerns (the snippet's target), if any.
        step: The executor step at which the halt fired.
        evidence: Scorer-specific details (free width, nearest depth, detections ...).
    """

    halt_kind: HaltKind
    reason: str
    score: float = 0.0
    passage: str | None = None
    step: int = 0
    evidence: Mapping[str, Any] = field(default_factory=dict)
    kind: Literal["halt"] = "halt"


Decision = Continue | Halt


@dataclass(frozen=True)
class TraversabilityScore:
    """A scorer's judgement of the way ahead.

    Attributes:
        score: 1.0 for clearly traversable, 0.0 for clearly blocked.
        explanation: One short sentence.
        scorer: The scorer's name.
        evidence: Numbers behind the score.
        status: ``ok`` when the scorer judged the frame; ``unavailable`` when it could not (no
            depth, passage out of view) and ``error`` when it failed (a server down). Monitors
            never halt on a score whose status is not ``ok``; such a score is neutral (0.5).
    """

    score: float
    explanation: str
    scorer: str = ""
    evidence: Mapping[str, Any] = field(default_factory=dict)
    status: ScoreStatus = "ok"


@dataclass(frozen=True, eq=False)
class PerturbResult:
    """An image edited into an obstructed one.

    Attributes:
        rgb: The edited ``uint8`` image.
        depth: The depth with the obstacle written in, or None (no input depth, or a backend
            that cannot know the obstacle's geometry).
        mask: ``bool`` ``(H, W)``: the pixels the obstacle covers.
        kind: The obstacle kind drawn (``box``, ``cleaning_cart``, ``wet_floor_sign``, ``people``).
        status: ``edited``, or ``unchanged`` when nothing could be placed (see ``message``).
        distance_m: Estimated distance of the obstacle's floor contact from the camera.
        depth_source: How ``distance_m`` was found: ``depth`` or ``horizon`` (pinhole estimate).
        message: A short account.
    """

    rgb: npt.NDArray[np.uint8]
    depth: npt.NDArray[np.float32] | None
    mask: npt.NDArray[np.bool_]
    kind: str
    status: Literal["edited", "unchanged"] = "edited"
    distance_m: float | None = None
    depth_source: Literal["depth", "horizon", "none"] = "none"
    message: str = ""


@dataclass(frozen=True)
class ObjectDetection:
    """One object an :class:`~haltnav_agent.protocols.ObjectDetector` found in a frame.

    Attributes:
        name: The object asked for.
        confidence: 0..1.
        bearing: Radians from the camera's heading, positive to the left.
        column: Image column of its centre (pixels, pixel-centre coordinates).
        box: ``(x0, y0, x1, y1)`` in pixels, where the detector gives one.
        distance_m: Forward distance from the camera read from the depth image (None without
            depth there).
        x: Map position (metres east) from the bearing and the depth, if known.
        y: Map position (metres north), if known.
        level: The robot's level.
    """

    name: str
    confidence: float
    bearing: float
    column: float
    box: tuple[float, float, float, float] | None = None
    distance_m: float | None = None
    x: float | None = None
    y: float | None = None
    level: str | None = None

    @property
    def located(self) -> bool:
        """True when the detection has a map position."""
        return self.x is not None and self.y is not None


@dataclass(frozen=True)
class DetectionResult:
    """What a detector made of one frame.

    Attributes:
        detections: The objects found (best first).
        detector: The detector's name.
        status: ``ok``; ``error`` when it failed (a server down: nothing was judged).
        message: The cause of an error, or a short account.
    """

    detections: tuple[ObjectDetection, ...]
    detector: str = ""
    status: Literal["ok", "error"] = "ok"
    message: str = ""
