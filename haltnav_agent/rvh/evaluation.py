"""Labelled frames and the one evaluation of scorers on them.

A :class:`LabelledFrame` is an image (RGB, depth if any) with its :class:`FrameLabel`: the
ground truth and the snippet and pose a scorer is asked about. Frames come from a frame set
(:func:`load_frames`: a folder with ``labels.jsonl``, one label per line, and per frame
``<id>.npz`` holding ``rgb`` uint8 HxWx3 and ``depth`` float32 HxW, plus ``<id>.png`` for
people) or from a synthesized dataset split (:func:`haltnav_agent.synth.records.load_frames`).

:func:`evaluate_scorer` is the one evaluation. *Blocked* (halt) is the positive class: a frame
is predicted blocked when the scorer's status is ``ok`` and its score is below the threshold
(the monitor's ``tau_s``); a score whose status is not ``ok`` predicts *clear*, as the monitor
does not halt on it. Rates with an empty denominator are 0.0 (scikit-learn's
``zero_division=0``): precision when nothing was predicted blocked, recall when no frame is
blocked, F1 when both are 0, accuracy when there are no frames.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import UserError
from haltnav_agent.protocols import Scorer
from haltnav_agent.types import Pose, Snippet, Target

__all__ = [
    "CategoryCounts",
    "FrameLabel",
    "LabelledFrame",
    "ScorerReport",
    "evaluate_scorer",
    "format_reports",
    "load_frames",
    "save_frame",
]

Segment = tuple[tuple[float, float], tuple[float, float]]


@dataclass(frozen=True)
class FrameLabel:
    """What one labelled frame shows, and what a scorer is asked about it.

    Attributes:
        id: File stem of the frame.
        blocked: The ground truth: is the way to the passage blocked (a halt)?
        category: The scene kind, for per-category rates (``clear``, ``clear_clutter``, an
            obstacle kind; ``<obstacle kind> (<label>)`` for dataset frames).
        map: The map's file stem.
        passage: The target passage id, if any.
        passage_segment: Its endpoints in map metres.
        target: ``[x, y, level]`` of the snippet target (default: the passage midpoint).
        instruction: The snippet instruction.
        pose: ``[x, y, level, yaw]`` of the robot (unknown: the origin, facing east).
        distance_m: Robot to passage midpoint.
        approach_deg: Angle between the passage normal and the robot's position.
        heading_offset_deg: Angle between the heading and the direction to the midpoint.
        obstacle: The injected obstacle's JSON form, if any.
        from_area: Name of the area the snippet starts in, if known.
        to_area: Name of the area beyond the passage, if known.
    """

    id: str
    blocked: bool
    category: str
    map: str = ""
    passage: str | None = None
    passage_segment: Segment | None = None
    target: tuple[float, float, str | None] | None = None
    instruction: str = ""
    pose: tuple[float, float, str | None, float] | None = None
    distance_m: float | None = None
    approach_deg: float | None = None
    heading_offset_deg: float | None = None
    obstacle: Mapping[str, Any] | None = None
    from_area: str | None = None
    to_area: str | None = None

    @property
    def snippet(self) -> Snippet:
        """The snippet the robot was running."""
        level = self.pose[2] if self.pose is not None else None
        if self.target is not None:
            target = Target(self.target[0], self.target[1], self.target[2])
        elif self.passage_segment is not None:
            (x0, y0), (x1, y1) = self.passage_segment
            target = Target((x0 + x1) / 2.0, (y0 + y1) / 2.0, level)
        else:
            target = Target(0.0, 0.0, level)
        return Snippet(
            instruction=self.instruction,
            target=target,
            target_passage=self.passage,
            passage_segment=self.passage_segment,
            from_area=self.from_area,
            to_area=self.to_area,
        )

    @property
    def robot_pose(self) -> Pose:
        """The robot pose."""
        if self.pose is None:
            return Pose(0.0, 0.0)
        x, y, level, yaw = self.pose
        return Pose(x, y, level, yaw)

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> FrameLabel:
        """Parse one ``labels.jsonl`` line."""
        seg = data.get("passage_segment")
        tgt = data.get("target")
        pose = data.get("pose")
        return cls(
            id=str(data["id"]),
            blocked=bool(data["blocked"]),
            category=str(data["category"]),
            map=str(data.get("map", "")),
            passage=None if data.get("passage") is None else str(data["passage"]),
            passage_segment=None
            if seg is None
            else ((float(seg[0][0]), float(seg[0][1])), (float(seg[1][0]), float(seg[1][1]))),
            target=None if tgt is None else (float(tgt[0]), float(tgt[1]), tgt[2]),
            instruction=str(data.get("instruction", "")),
            pose=None
            if pose is None
            else (float(pose[0]), float(pose[1]), pose[2], float(pose[3])),
            distance_m=_opt_float(data.get("distance_m")),
            approach_deg=_opt_float(data.get("approach_deg")),
            heading_offset_deg=_opt_float(data.get("heading_offset_deg")),
            obstacle=data.get("obstacle"),
            from_area=data.get("from_area"),
            to_area=data.get("to_area"),
        )


def _opt_float(v: Any) -> float | None:
    return None if v is None else float(v)


@dataclass(frozen=True, eq=False)
class LabelledFrame:
    """A frame's images with its label (``depth`` None: an RGB-only camera)."""

    label: FrameLabel
    rgb: npt.NDArray[np.uint8]
    depth: npt.NDArray[np.float32] | None


def save_frame(
    folder: Path,
    label: FrameLabel,
    rgb: npt.NDArray[np.uint8],
    depth: npt.NDArray[np.float32] | None,
) -> None:
    """Write ``<id>.npz``, ``<id>.png`` and append the label to ``labels.jsonl``.

    A frame without depth (an RGB-only camera) is stored without a ``depth`` array.
    """
    import cv2

    folder.mkdir(parents=True, exist_ok=True)
    arrays = {"rgb": rgb} if depth is None else {"rgb": rgb, "depth": depth}
    np.savez_compressed(folder / f"{label.id}.npz", **arrays)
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
                depth = data["depth"].astype(np.float32) if "depth" in data else None
                yield LabelledFrame(label, data["rgb"], depth)


@dataclass(frozen=True)
class CategoryCounts:
    """One category's frames in a report.

    Attributes:
        frames: Frames of the category.
        predicted_blocked: Of them, predicted blocked.
        correct: Of them, predicted as labelled.
    """

    frames: int
    predicted_blocked: int
    correct: int


@dataclass(frozen=True)
class ScorerReport:
    """Detection quality of one scorer on a set of frames (blocked = positive).

    Attributes:
        status: ``evaluated``, or ``empty`` when there were no frames.
        scorer: The scorer's name.
        threshold: Scores below it predict blocked.
        tp: Blocked frames predicted blocked.
        fp: Clear frames predicted blocked.
        fn: Blocked frames predicted clear.
        tn: Clear frames predicted clear.
        not_ok: Frames on which the scorer's status was not ``ok`` (predicted clear).
        mean_ms: Mean wall time per frame.
        max_ms: Slowest frame.
        by_category: Counts per frame category.
        errors: Ids of the misclassified frames with their score and explanation.
    """

    status: Literal["evaluated", "empty"]
    scorer: str
    threshold: float
    tp: int
    fp: int
    fn: int
    tn: int
    not_ok: int = 0
    mean_ms: float = 0.0
    max_ms: float = 0.0
    by_category: Mapping[str, CategoryCounts] = field(default_factory=dict)
    errors: tuple[tuple[str, float, str], ...] = ()

    @property
    def n(self) -> int:
        """Frames scored."""
        return self.tp + self.fp + self.fn + self.tn

    @property
    def precision(self) -> float:
        """Tp / (tp + fp); 0.0 when nothing was predicted blocked."""
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else 0.0

    @property
    def recall(self) -> float:
        """Tp / (tp + fn); 0.0 when no frame is blocked."""
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else 0.0

    @property
    def f1(self) -> float:
        """Harmonic mean of precision and recall; 0.0 when both are 0."""
        p, r = self.precision, self.recall
        return 2 * p * r / (p + r) if p + r else 0.0

    @property
    def accuracy(self) -> float:
        """Correct predictions over all frames; 0.0 without frames."""
        return (self.tp + self.tn) / self.n if self.n else 0.0

    @property
    def recall_by_category(self) -> dict[str, float]:
        """Fraction of each category's frames predicted as labelled."""
        return {k: c.correct / c.frames for k, c in self.by_category.items() if c.frames}

    @property
    def by_kind(self) -> dict[str, tuple[int, int]]:
        """``category -> (predicted blocked, frames)``."""
        return {k: (c.predicted_blocked, c.frames) for k, c in self.by_category.items()}

    def as_dict(self) -> dict[str, Any]:
        """JSON form with the derived rates."""
        d = asdict(self)
        d.update(
            n=self.n,
            precision=self.precision,
            recall=self.recall,
            f1=self.f1,
            accuracy=self.accuracy,
            recall_by_category=self.recall_by_category,
        )
        return d


def evaluate_scorer(
    scorer: Scorer,
    frames: Iterable[LabelledFrame],
    *,
    threshold: float = 0.5,
    warmup: int = 1,
    on_frame: Callable[[int], None] | None = None,
) -> ScorerReport:
    """Score every frame with its own snippet and pose and count hits and misses.

    Args:
        scorer: The scorer.
        frames: The labelled frames (consumed once).
        threshold: The monitor's ``tau_s``.
        warmup: Untimed extra calls on the first frame (lazy initialisation, caches).
        on_frame: Called with the number of frames scored so far.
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
        cat = per_cat.setdefault(fr.label.category, [0, 0, 0])
        cat[0] += 1
        cat[1] += pred
        cat[2] += pred == truth
        if pred != truth:
            errors.append((fr.label.id, round(float(res.score), 3), res.explanation))
        if on_frame is not None:
            on_frame(i + 1)
    return ScorerReport(
        status="evaluated" if times else "empty",
        scorer=scorer.name,
        threshold=threshold,
        tp=tp,
        fp=fp,
        fn=fn,
        tn=tn,
        not_ok=not_ok,
        mean_ms=float(np.mean(times)) if times else 0.0,
        max_ms=float(np.max(times)) if times else 0.0,
        by_category={k: CategoryCounts(*v) for k, v in sorted(per_cat.items())},
        errors=tuple(errors),
    )


def format_reports(reports: Sequence[ScorerReport]) -> str:
    """A Markdown table of several scorers side by side, then predictions per category."""
    lines = [
        "| scorer | frames | precision | recall | F1 | accuracy | TP | FP | FN | TN | not ok "
        "| ms/frame |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in reports:
        lines.append(
            f"| {r.scorer} | {r.n} | {r.precision:.3f} | {r.recall:.3f} | {r.f1:.3f} | "
            f"{r.accuracy:.3f} | {r.tp} | {r.fp} | {r.fn} | {r.tn} | {r.not_ok} | "
            f"{r.mean_ms:.2f} |"
        )
    cats = sorted({k for r in reports for k in r.by_category})
    if cats:
        lines += ["", "Predicted blocked / frames, per category:", ""]
        lines.append("| category | " + " | ".join(r.scorer for r in reports) + " |")
        lines.append("|---|" + "---|" * len(reports))
        for k in cats:
            cells = []
            for r in reports:
                c = r.by_category.get(k, CategoryCounts(0, 0, 0))
                cells.append(f"{c.predicted_blocked}/{c.frames}")
            lines.append(f"| {k} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
