"""Frame-set loading errors and the precision/recall bookkeeping of evaluate_scorer."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from haltnav_agent.errors import UserError
from haltnav_agent.rvh.evaluation import (
    FrameLabel,
    LabelledFrame,
    evaluate_scorer,
    format_reports,
    load_frames,
    save_frame,
)
from haltnav_agent.testing import ScriptedScorer
from haltnav_agent.types import TraversabilityScore


def label(i: int, blocked: bool, category: str = "box") -> FrameLabel:
    return FrameLabel(
        id=f"{i:04d}",
        blocked=blocked,
        category=category if blocked else "clear",
        map="m",
        passage="p",
        passage_segment=((3.0, -0.45), (3.0, 0.45)),
        target=(3.6, 0.0, "1"),
        instruction="go",
        pose=(0.0, 0.0, "1", 0.0),
        distance_m=3.0,
        approach_deg=0.0,
        heading_offset_deg=0.0,
    )


def frames(truth: list[bool]) -> list[LabelledFrame]:
    rgb = np.zeros((4, 4, 3), np.uint8)
    depth = np.zeros((4, 4), np.float32)
    return [LabelledFrame(label(i, b), rgb, depth) for i, b in enumerate(truth)]


def test_confusion_counts_precision_and_recall() -> None:
    truth = [True, True, True, False, False, False, False, True]
    scores = [0.1, 0.2, 0.9, 0.3, 0.8, 0.7, 0.6, 0.49]
    r = evaluate_scorer(ScriptedScorer(scores), frames(truth), warmup=0)
    assert (r.tp, r.fp, r.fn, r.tn) == (3, 1, 1, 3)
    assert r.precision == pytest.approx(0.75) and r.recall == pytest.approx(0.75)
    assert r.accuracy == pytest.approx(0.75) and r.n == 8
    assert {e[0] for e in r.errors} == {"0002", "0003"}
    assert r.recall_by_category == {"box": 0.75, "clear": 0.75}
    d = r.as_dict()
    assert d["precision"] == 0.75 and json.dumps(d)
    assert "scripted" in format_reports([r])


def test_scores_that_are_not_ok_predict_clear() -> None:
    unavailable = TraversabilityScore(0.0, "cannot see", "s", status="unavailable")
    r = evaluate_scorer(
        ScriptedScorer(lambda s, p, n: unavailable, name="s"), frames([True, False]), warmup=0
    )
    assert (r.tp, r.fn, r.tn, r.not_ok) == (0, 1, 1, 2)


def test_empty_denominators_give_zero_as_sklearn_zero_division_0() -> None:
    # The one documented rule (before, rvh said 1.0 and synth 0.0 for the same scorer).
    r = evaluate_scorer(ScriptedScorer([1.0]), frames([False, False]), warmup=0)
    assert r.precision == 0.0 and r.recall == 0.0 and r.f1 == 0.0 and r.fp == 0
    assert r.accuracy == 1.0 and r.status == "evaluated"
    never = evaluate_scorer(ScriptedScorer([1.0]), frames([True, False]), warmup=0)
    assert never.precision == 0.0 and never.recall == 0.0
    empty = evaluate_scorer(ScriptedScorer([1.0]), [], warmup=0)
    assert empty.status == "empty" and empty.n == 0 and empty.accuracy == 0.0


def test_dataset_records_are_evaluated_as_the_same_frames(tmp_path: Path) -> None:
    from synth_support import toy_frames

    from haltnav_agent.synth.dataset import DatasetWriter
    from haltnav_agent.synth.evaluate import evaluate_scorer as evaluate_records
    from haltnav_agent.synth.records import load_split, split_frames

    made = toy_frames(n_scenes=4, per_scene=2)
    with DatasetWriter(tmp_path, seed=0) as w:
        for f in made:
            w.add(f)
    recs = load_split(tmp_path, "train")
    by_id = {f.frame_id: f for f in made}
    for r in recs:
        fr = r.frame()
        # The scorer is asked about exactly what the record holds, in the one frame format
        # that the synthesis engines' frames also give before they are written.
        assert fr.label.snippet == r.snippet() and fr.label.robot_pose == r.pose()
        assert fr.label.blocked == r.is_halt and fr.depth is not None
        assert fr.label == by_id[r.id].labelled().label
    assert next(split_frames(recs, use_depth=False)).depth is None
    scores = [0.2, 0.9, 0.4, 0.7, 0.6, 0.1]
    a = evaluate_records(ScriptedScorer(scores), recs)
    b = evaluate_scorer(ScriptedScorer(scores), split_frames(recs), warmup=0)
    assert a.as_dict() | {"mean_ms": 0, "max_ms": 0} == b.as_dict() | {"mean_ms": 0, "max_ms": 0}
    assert a.n == len(recs) and a.tp + a.fn == sum(r.is_halt for r in recs)
    assert set(a.by_kind) == {f"{r.obstacle_kind} ({r.label})" for r in recs}


def test_load_frames_names_what_is_wrong(tmp_path: Path) -> None:
    with pytest.raises(UserError, match="no labels.jsonl"):
        list(load_frames(tmp_path))
    fr = frames([True])[0]
    save_frame(tmp_path, fr.label, fr.rgb, fr.depth)
    assert [f.label for f in load_frames(tmp_path)] == [fr.label]
    rgb_only = tmp_path / "rgb_only"
    save_frame(rgb_only, fr.label, fr.rgb, None)
    assert [f.depth for f in load_frames(rgb_only)] == [None]
    with (tmp_path / "labels.jsonl").open("a") as f:
        f.write('{"id": "0009"}\n')
    with pytest.raises(UserError, match=r"line 2: bad label"):
        list(load_frames(tmp_path))
    (tmp_path / "labels.jsonl").write_text(
        json.dumps(
            {**json.loads((tmp_path / "labels.jsonl").read_text().splitlines()[0]), "id": "0005"}
        )
        + "\n"
    )
    with pytest.raises(UserError, match="line 1: missing 0005.npz"):
        list(load_frames(tmp_path))
