"""Labelled RVH frames on disk and the detection quality of scorers on them.

A frame set is a folder with ``labels.jsonl`` (one :class:`FrameLabel` per line) and, per
frame, ``<id>.npz`` (``rgb`` uint8 HxWx3, ``depth`` float32 HxW) plus ``<id>.png`` (the RGB
image, for people). *Blocked* is the positive class: a scorer predicts blocked when its score
is below the threshold (the monitor's ``tau_s``), and a score whose status is not ``ok`` counts
as a prediction of *clear* (the monitor would not halt on it).
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import UserError
from haltnav_agent.protocols import Scorer
from haltnav_agent.types import Pose, Snippet, Target

__all__ = [
    "FrameLabel",
    "LabelledFrame",
    "ScorerReport",
    "evaluate_scorer",
    "format_reports",
    "load_frames",
    "save_frame",
]

Category = Literal["clear", "clear_clutter_aside", "closed_door", "box", "people", "wet_floor_sign"]


@dataclass(frozen=True)
class FrameLabel:
    """What one labelled frame shows.

    Attributes:
        id: File stem of the frame.
        blocked: The ground truth: is the way to the passage blocked?
        category: Which scene it is (``clear``, ``clear_clutter_aside`` or the obstacle kind).
        map: The map's file stem.
        passage: The target passage id.
        passage_segment: Its endpoints in map metres.
        target: ``[x, y, level]`` of the snippet target just past the passage.
        instruction: The snippet instruction.
        pose: ``[x, y, level, yaw]`` of the robot.
        distance_m: Robot to passage midpoint.
        approach_deg: Angle between the passage normal and the robot's position.
        heading_offset_deg: Angle between the heading and the direction to the midpoint.
        obstacle: The injected obstacle's JSON form, if any.
    """

    id: str
    blocked: bool
    category: str
    map: str
    passage: str
    passage_segment: tuple[tuple[float, float], tuple[float, float]]
    target: tuple[float, float, str | None]
    instruction: str
    pose: tuple[float, float, str | None, float]
    distance_m: float
    approach_deg: float
    heading_offset_deg: float
    obstacle: Mapping[str, Any] | None = None

    @property
    def snippet(self) -> Snippet:
        """The snippet the robot was running."""
        return Snippet(
            instruction=self.instruction,
            target=Target(self.target[0], self.target[1], self.target[2]),
            target_passage=self.passage,
            passage_segment=self.passage_segment,
        )

    @property
    def robot_pose(self) -> Pose:
        """The robot pose."""
        x, y, level, yaw = self.pose
        return Pose(x, y, level, yaw)

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> FrameLabel:
        """Parse one ``labels.jsonl`` line."""
        (ax, ay), (bx, by) = data["passage_segment"]
        tx, ty, tl = data["target"]
        px, py, pl, pyaw = data["pose"]
        return cls(
            id=str(data["id"]),
            blocked=bool(data["blocked"]),
            category=str(data["category"]),
            map=str(data["map"]),
            passage=str(data["passage"]),
            passage_segment=((float(ax), float(ay)), (float(bx), float(by))),
            target=(float(tx), float(ty), tl),
            instruction=str(data["instruction"]),
            pose=(float(px), float(py), pl, float(pyaw)),
            distance_m=float(data["distance_m"]),
            approach_deg=float(data["approach_deg"]),
            heading_offset_deg=float(data["heading_offset_deg"]),
            obstacle=data.get("obstacle"),
        )


@dataclass(frozen=True, eq=False)
class LabelledFrame:
    """A frame's images with its label."""

    label: FrameLabel
    rgb: npt.NDArray[np.uint8]
    depth: npt.NDArray[np.float32]


def save_frame(
    folder: Path, label: FrameLabel, rgb: npt.NDArray[np.uint8], depth: npt.NDArray[np.float32]
) -> None:
    """Write ``<id>.npz``, ``<id>.png`` and append the label to ``labels.jsonl``."""
    import cv2

    folder.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(folder / f"{label.id}.npz", rgb=rgb, depth=depth)
    cv2.imwrite(str(folder / f"{label.id}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    with (folder / "labels.jsonl").open("a", encoding="utf-8") as f:
        f.write(json.dumps(asdict(label)) + "\n")


def load_frames(folder: str | Path) -> Iterator[LabelledFrame]:
    """Read a frame set lazily, in label order.

    Raises:
        UserError: No ``labels.jsonl``, a malformed line (named by its number) or a missing file.
    """
    folder = Path(folder)
    labels = folder / "labels.jsonl"
    if not labels.is_file():
        raise UserError(f"{folder} is not a frame set: no labels.jsonl")
    with labels.open(encoding="utf-8") as f:
        for lineno, line in enumerate(f, start=1):
            if not line.strip():
                continue
            try:
                label = FrameLabel.from_json(json.loads(line))
            except (ValueError, KeyError, TypeError) as exc:
                raise UserError(f"{labels}: line {lineno}: bad label ({exc})") from None
            path = folder / f"{label.id}.npz"
            if not path.is_file():
                raise UserError(f"{labels}: line {lineno}: missing {path.name}")
            with np.load(path) as data:
                yield LabelledFrame(label, data["rgb"], data["depth"].astype(np.float32))


@dataclass(frozen=True)
class ScorerReport:
    """Detection quality of one scorer on a frame set (blocked = positive).

    Attributes:
        scorer: The scorer's name.
        threshold: Scores below it predict blocked.
        tp: Blocked frames predicted blocked.
        fp: Clear frames predicted blocked.
        fn: Blocked frames predicted clear.
        tn: Clear frames predicted clear.
        not_ok: Frames on which the scorer's status was not ``ok``.
        mean_ms: Mean wall time per frame.
        max_ms: Slowest frame.
        recall_by_category: Fraction of each category's frames predicted as labelled.
        errors: Ids of the misclassified frames with their score and explanation.
    """

    scorer: str
    threshold: float
    tp: int
    fp: int
    fn: int
    tn: int
    not_ok: int
    mean_ms: float
    max_ms: float
    recall_by_category: Mapping[str, float] = field(default_factory=dict)
    errors: tuple[tuple[str, float, str], ...] = ()

    @property
    def n(self) -> int:
        """Frames scored."""
        return self.tp + self.fp + self.fn + self.tn

    @property
    def precision(self) -> float:
        """Tp / (tp + fp); 1.0 when nothing was predicted blocked."""
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else 1.0

    @property
    def recall(self) -> float:
        """Tp / (tp + fn); 1.0 when no frame is blocked."""
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else 1.0

    @property
    def accuracy(self) -> float:
        """Correct predictions over all frames."""
        return (self.tp + self.tn) / self.n if self.n else 1.0

    def as_dict(self) -> dict[str, Any]:
        """JSON form with the derived rates."""
        d = asdict(self)
        d.update(n=self.n, precision=self.precision, recall=self.recall, accuracy=self.accuracy)
        return d


def evaluate_scorer(
    scorer: Scorer, frames: Iterable[LabelledFrame], *, threshold: float = 0.5, warmup: int = 1
) -> ScorerReport:
    """Score every frame and count hits and misses.

    Args:
        scorer: The scorer.
        frames: The labelled frames (consumed once).
        threshold: The monitor's ``tau_s``.
        warmup: Untimed extra calls on the first frame (lazy initialisation, caches).
    """
    tp = fp = fn = tn = not_ok = 0
    times: list[float] = []
    per_cat: dict[str, list[int]] = {}
    errors: list[tuple[str, float, str]] = []
    for i, fr in enumerate(frames):
        snip, pose = fr.label.snippet, fr.label.robot_pose
        if i == 0:
            for _ in range(warmup):
                scorer.score(fr.rgb, fr.depth, snip, pose)
        t0 = time.perf_counter()
        res = scorer.score(fr.rgb, fr.depth, snip, pose)
        times.append((time.perf_counter() - t0) * 1e3)
        ok = res.status == "ok"
        not_ok += not ok
        pred = ok and res.score < threshold
        truth = fr.label.blocked
        tp += pred and truth
        fp += pred and not truth
        fn += (not pred) and truth
        tn += (not pred) and not truth
        cat = per_cat.setdefault(fr.label.category, [0, 0])
        cat[0] += pred == truth
        cat[1] += 1
        if pred != truth:
            errors.append((fr.label.id, round(float(res.score), 3), res.explanation))
    return ScorerReport(
        scorer=scorer.name,
        threshold=threshold,
        tp=tp,
        fp=fp,
        fn=fn,
        tn=tn,
        not_ok=not_ok,
        mean_ms=float(np.mean(times)) if times else 0.0,
        max_ms=float(np.max(times)) if times else 0.0,
        recall_by_category={k: v[0] / v[1] for k, v in sorted(per_cat.items())},
        errors=tuple(errors),
    )


def format_reports(reports: Sequence[ScorerReport]) -> str:
    """A plain-text table of the reports."""
    head = (
        f"{'scorer':<16} {'n':>4} {'prec':>6} {'recall':>6} {'acc':>6} {'not_ok':>6} "
        f"{'ms/frame':>9}"
    )
    lines = [head, "-" * len(head)]
    for r in reports:
        lines.append(
            f"{r.scorer:<16} {r.n:>4} {r.precision:>6.3f} {r.recall:>6.3f} {r.accuracy:>6.3f} "
            f"{r.not_ok:>6} {r.mean_ms:>9.2f}"
        )
    return "\n".join(lines)
