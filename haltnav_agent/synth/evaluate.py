"""Precision and recall of the halting head next to the depth scorer on a dataset split.

The evaluation itself is :func:`haltnav_agent.rvh.evaluation.evaluate_scorer` (one rule for
every scorer and frame source); :class:`ScorerReport` and :func:`format_reports` are
re-exported from there, and :func:`evaluate_scorer` here is its adapter for dataset records.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from haltnav_agent.rvh.evaluation import ScorerReport, format_reports
from haltnav_agent.rvh.evaluation import evaluate_scorer as _evaluate_frames
from haltnav_agent.synth.records import split_frames

if TYPE_CHECKING:
    from haltnav_agent.protocols import Scorer
    from haltnav_agent.synth.records import DatasetRecord

__all__ = ["HeadEvaluation", "ScorerReport", "evaluate_head", "evaluate_scorer", "format_reports"]


def evaluate_scorer(
    scorer: Scorer,
    records: Sequence[DatasetRecord],
    *,
    threshold: float = 0.5,
    use_depth: bool = True,
    on_frame: Callable[[int], None] | None = None,
) -> ScorerReport:
    """The one evaluation over dataset records (``use_depth=False``: RGB only)."""
    frames = split_frames(records, use_depth=use_depth)
    return _evaluate_frames(scorer, frames, threshold=threshold, warmup=0, on_frame=on_frame)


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
    from haltnav_agent.rvh.head_scorer import HaltingHeadScorer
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
