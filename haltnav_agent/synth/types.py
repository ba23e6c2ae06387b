"""Value types of the synthesis pipeline: labelled frames, plan context and dataset summaries.

:class:`~haltnav_agent.types.PerturbResult` (the Inpainter protocol's result) lives on the ground
floor and is re-exported here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from haltnav_agent.rvh import evaluation
from haltnav_agent.rvh.geometry import passage_geometry
from haltnav_agent.rvh.prompting import ANSWERS
from haltnav_agent.types import PerturbResult, Pose, Snippet, Target

__all__ = [
    "ANSWERS",
    "DatasetSummary",
    "FrameSource",
    "Label",
    "LabelledFrame",
    "PerturbResult",
    "PlanContext",
    "TrainingFrame",
    "frame_label",
    "passage_geometry",
]

Label = Literal["halt", "no_halt"]
FrameSource = Literal["physics", "perturb"]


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


@dataclass(frozen=True, eq=False)
class TrainingFrame:
    """One training example for the halting model, as the synthesis engines make it.

    :meth:`labelled` gives the one labelled-frame format scorers are evaluated on
    (:class:`~haltnav_agent.rvh.evaluation.LabelledFrame`), as a written dataset's records do.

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

    def labelled(self) -> evaluation.LabelledFrame:
        """The frame in the one labelled-frame format (for scorer evaluation)."""
        label = frame_label(
            self.frame_id, self.label, self.obstacle_kind, self.scene, self.context, self.pose
        )
        return evaluation.LabelledFrame(label, self.rgb, self.depth)


LabelledFrame = TrainingFrame
"""The old name of :class:`TrainingFrame` (not the evaluation's ``LabelledFrame``)."""


def frame_label(
    frame_id: str,
    label: str,
    obstacle_kind: str,
    scene: str,
    context: PlanContext,
    pose: Pose | None,
) -> evaluation.FrameLabel:
    """The evaluation label of a training example.

    Halt is blocked, the category is ``"<obstacle_kind> (<label>)"``, and the snippet is the
    plan context's (target at the pose's level).
    """
    level = None if pose is None else pose.level
    tgt = context.target
    return evaluation.FrameLabel(
        id=frame_id,
        blocked=label == "halt",
        category=f"{obstacle_kind} ({label})",
        map=scene.partition(":")[0],
        passage=context.target_passage,
        passage_segment=context.passage_segment,
        target=None if tgt is None else (tgt[0], tgt[1], level),
        instruction=context.instruction,
        pose=None if pose is None else (pose.x, pose.y, pose.level, pose.yaw),
        from_area=context.from_area,
        to_area=context.to_area,
    )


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
