"""Precision and recall of any RVH scorer on a dataset split (halt is the positive class)."""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from haltnav_agent.protocols import Scorer
    from haltnav_agent.synth.records import DatasetRecord

__all__ = ["HeadEvaluation", "ScorerReport", "evaluate_head", "evaluate_scorer", "format_reports"]


@dataclass(frozen=True)
class ScorerReport:
    """A scorer's confusion counts on a set of frames.

    Attributes:
        status: ``evaluated``, or ``empty`` when there were no frames.
        scorer: The scorer's name.
        threshold: A frame is predicted ``halt`` when its score is below this.
        tp: Halt frames predicted halt.
        fp: No-halt frames predicted halt.
        fn: Halt frames predicted continue.
        tn: No-halt frames predicted continue.
        by_kind: ``"<obstacle_kind> (<label>)" -> (predicted halt, frames)``.
        mean_ms: Mean scoring time per frame.
    """

    status: str
    scorer: str
    threshold: float
    tp: int
    fp: int
    fn: int
    tn: int
    by_kind: Mapping[str, tuple[int, int]] = field(default_factory=dict)
    mean_ms: float = 0.0

    @property
    def n(self) -> int:
        """Frames evaluated."""
        return self.tp + self.fp + self.fn + self.tn

    @property
    def precision(self) -> float:
        """TP / (TP + FP); 0 when nothing was predicted halt."""
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else 0.0

    @property
    def recall(self) -> float:
        """TP / (TP + FN); 0 when there are no halt frames."""
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else 0.0

    @property
    def f1(self) -> float:
        """Harmonic mean of precision and recall."""
        p, r = self.precision, self.recall
        return 2 * p * r / (p + r) if p + r else 0.0

    @property
    def accuracy(self) -> float:
        """Fraction of frames judged right."""
        return (self.tp + self.tn) / self.n if self.n else 0.0


def evaluate_scorer(
    scorer: Scorer,
    records: Sequence[DatasetRecord],
    *,
    threshold: float = 0.5,
    use_depth: bool = True,
    on_frame: Callable[[int], None] | None = None,
) -> ScorerReport:
    """Score every record's frame with its own snippet and pose and count hits and misses.

    With ``use_depth=False`` the scorer sees RGB only (as on a camera without depth).
    """
    c: Counter[str] = Counter()
    kinds: Counter[str] = Counter()
    kind_halts: Counter[str] = Counter()
    spent = 0.0
    for i, r in enumerate(records):
        rgb, depth = r.rgb(), (r.depth_m() if use_depth else None)
        pose = r.pose()
        snippet = r.snippet()
        if pose is None:
            from haltnav_agent.types import Pose

            pose = Pose(0.0, 0.0)
        t0 = time.perf_counter()
        s = scorer.score(rgb, depth, snippet, pose)
        spent += time.perf_counter() - t0
        pred = s.score < threshold
        c[("t" if pred == r.is_halt else "f") + ("p" if pred else "n")] += 1
        key = f"{r.obstacle_kind} ({r.label})"
        kinds[key] += 1
        kind_halts[key] += int(pred)
        if on_frame is not None:
            on_frame(i + 1)
    return ScorerReport(
        status="evaluated" if records else "empty",
        scorer=scorer.name,
        threshold=threshold,
        tp=c["tp"],
        fp=c["fp"],
        fn=c["fn"],
        tn=c["tn"],
        by_kind={k: (kind_halts[k], kinds[k]) for k in sorted(kinds)},
        mean_ms=1000.0 * spent / max(1, len(records)),
    )


def format_reports(reports: Sequence[ScorerReport]) -> str:
    """A Markdown table of several scorers side by side, then halt rates per obstacle kind."""
    lines = [
        "| scorer | frames | precision | recall | F1 | accuracy | TP | FP | FN | TN | ms/frame |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in reports:
        lines.append(
            f"| {r.scorer} | {r.n} | {r.precision:.3f} | {r.recall:.3f} | {r.f1:.3f} | "
            f"{r.accuracy:.3f} | {r.tp} | {r.fp} | {r.fn} | {r.tn} | {r.mean_ms:.2f} |"
        )
    kinds = sorted({k for r in reports for k in r.by_kind})
    if kinds:
        lines += ["", "Predicted halt / frames, per obstacle kind and true label:", ""]
        lines.append("| obstacle (label) | " + " | ".join(r.scorer for r in reports) + " |")
        lines.append("|---|" + "---|" * len(reports))
        for k in kinds:
            cells = []
            for r in reports:
                h, n = r.by_kind.get(k, (0, 0))
                cells.append(f"{h}/{n}")
            lines.append(f"| {k} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


@dataclass(frozen=True)
class HeadEvaluation:
    """The halting head next to the depth-geometry scorer on the same frames.

    Attributes:
        status: ``evaluated`` or ``empty``.
        split: The split scored.
        frames: Frames scored.
        use_depth: False when the scorers saw RGB only.
        reports: One report per scorer, the head first.
    """

    status: str
    split: str
    frames: int
    reports: tuple[ScorerReport, ...]
    use_depth: bool = True


def evaluate_head(
    data_dir: str | Path,
    weights: str | Path,
    *,
    split: str = "test",
    threshold: float = 0.5,
    use_depth: bool = True,
    on_frame: Callable[[int], None] | None = None,
) -> HeadEvaluation:
    """Precision/recall of the head and of :class:`DepthGeometryScorer` on one split.

    Raises:
        UserError: Missing dataset or weights.
        DependencyMissing: torch is not installed.
    """
    from haltnav_agent.rvh.depth_scorer import DepthGeometryScorer
    from haltnav_agent.synth.head import HaltingHeadScorer
    from haltnav_agent.synth.records import load_split

    records = load_split(data_dir, split)
    head = HaltingHeadScorer(weights)
    n = len(records)

    def tick(offset: int) -> Callable[[int], None] | None:
        return None if on_frame is None else (lambda i: on_frame(offset + i))

    reports = (
        evaluate_scorer(head, records, threshold=threshold, use_depth=use_depth, on_frame=tick(0)),
        evaluate_scorer(
            DepthGeometryScorer(),
            records,
            threshold=threshold,
            use_depth=use_depth,
            on_frame=tick(n),
        ),
    )
    return HeadEvaluation("evaluated" if n else "empty", split, n, reports, use_depth)
