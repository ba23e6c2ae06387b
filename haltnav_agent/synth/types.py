"""Value types of the synthesis pipeline: labelled frames, plan context and dataset summaries.

:class:`~haltnav_agent.types.PerturbResult` (the Inpainter protocol's result) lives on the ground
floor and is re-exported here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from haltnav_agent.types import PerturbResult, Pose, Snippet, Target

__all__ = [
    "ANSWERS",
    "DatasetSummary",
    "FrameSource",
    "Label",
    "LabelledFrame",
    "PerturbResult",
    "PlanContext",
    "passage_geometry",
]

Label = Literal["halt", "no_halt"]
FrameSource = Literal["physics", "perturb"]

# The assistant's answer for each label; prompts ask for exactly these words.
ANSWERS: dict[str, str] = {"halt": "halt", "no_halt": "continue"}


@dataclass(frozen=True)
class PlanContext:
    """What the dispatcher knew when the frame was taken.

    Attributes:
        route_areas: Area names of the whole route, start to goal.
        instruction: The snippet's instruction.
        target_passage: The id of the passage the snippet goes through, if any.
        from_area: Name of the area the snippet starts in.
        to_area: Name of the area beyond the target passage.
        passage_segment: The passage's endpoints in metres, when known.
        target: The snippet's target point ``(x, y)``, when known.
    """

    route_areas: tuple[str, ...] = ()
    instruction: str = ""
    target_passage: str | None = None
    from_area: str | None = None
    to_area: str | None = None
    passage_segment: tuple[tuple[float, float], tuple[float, float]] | None = None
    target: tuple[float, float] | None = None

    def snippet(self, level: str | None = None) -> Snippet:
        """A :class:`Snippet` with this context, for scorers that take one."""
        tgt = self.target
        if tgt is None and self.passage_segment is not None:
            (x0, y0), (x1, y1) = self.passage_segment
            tgt = ((x0 + x1) / 2.0, (y0 + y1) / 2.0)
        return Snippet(
            instruction=self.instruction,
            target=Target(tgt[0], tgt[1], level) if tgt is not None else Target(0.0, 0.0, level),
            target_passage=self.target_passage,
            passage_segment=self.passage_segment,
            from_area=self.from_area,
            to_area=self.to_area,
        )


def passage_geometry(
    pose: Pose | None, segment: tuple[tuple[float, float], tuple[float, float]] | None
) -> tuple[float | None, float | None]:
    """Distance (m) and bearing (rad, + = left) of a passage's midpoint seen from ``pose``.

    Returns ``(None, None)`` when either is unknown.
    """
    if pose is None or segment is None:
        return (None, None)
    (x0, y0), (x1, y1) = segment
    mx, my = (x0 + x1) / 2.0, (y0 + y1) / 2.0
    dist = math.hypot(mx - pose.x, my - pose.y)
    bearing = math.atan2(my - pose.y, mx - pose.x) - pose.yaw
    bearing = math.atan2(math.sin(bearing), math.cos(bearing))
    return (dist, bearing)


@dataclass(frozen=True, eq=False)
class LabelledFrame:
    """One labelled observation for the halting model.

    Attributes:
        rgb: ``uint8`` image ``(H, W, 3)``.
        depth: ``float32`` metres ``(H, W)`` (0 = no return), or None when the source had none.
        label: ``halt`` when the way to the target passage is blocked, else ``no_halt``.
        obstacle_kind: The injected obstacle (``door``, ``box``, ``people`` ...), ``none`` for a
            clear frame.
        scene: The split unit: frames of one scene always land in the same split.
        source: ``physics`` (simulator) or ``perturb`` (edited image).
        context: The plan context.
        pose: Camera pose on the map, when known.
        hfov_deg: Horizontal field of view.
        frame_id: A unique, file-name-safe id.
        placement: ``blocking`` (on the way), ``aside`` (visible, not blocking) or ``none``.
        extra: Small JSON-able extras kept in the dataset's metadata.
    """

    rgb: npt.NDArray[np.uint8]
    depth: npt.NDArray[np.float32] | None
    label: Label
    obstacle_kind: str
    scene: str
    source: FrameSource
    context: PlanContext
    pose: Pose | None
    hfov_deg: float
    frame_id: str
    placement: Literal["blocking", "aside", "none"] = "none"
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def passage_distance_bearing(self) -> tuple[float | None, float | None]:
        """Distance and bearing of the target passage from the camera, when known."""
        return passage_geometry(self.pose, self.context.passage_segment)


@dataclass(frozen=True)
class DatasetSummary:
    """What a finished dataset holds.

    Attributes:
        status: ``written``, or ``empty`` when no frame was added.
        root: The dataset folder.
        frames: Frames per split.
        scenes: Scenes per split.
        counts: ``(split, obstacle_kind, label) -> frames``.
        placements: ``(placement, label) -> frames``.
        sources: Frames per source.
        maps: Frames per map (the scene prefix before ``:``).
    """

    status: Literal["written", "empty"]
    root: Path
    frames: Mapping[str, int]
    scenes: Mapping[str, int]
    counts: Mapping[tuple[str, str, str], int]
    placements: Mapping[tuple[str, str], int] = field(default_factory=dict)
    sources: Mapping[str, int] = field(default_factory=dict)
    maps: Mapping[str, int] = field(default_factory=dict)

    @property
    def total(self) -> int:
        """All frames."""
        return sum(self.frames.values())
