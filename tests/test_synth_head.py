"""The halting head: trains on a tiny synthesized set, saves safely, scores as an RVH scorer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from synth_support import corridor, toy_frames

from haltnav_agent.errors import UserError
from haltnav_agent.protocols import Scorer
from haltnav_agent.rvh.head_scorer import HaltingHeadScorer
from haltnav_agent.synth.dataset import DatasetWriter
from haltnav_agent.synth.evaluate import evaluate_scorer, format_reports
from haltnav_agent.synth.head import train_head
from haltnav_agent.synth.records import load_split
from haltnav_agent.types import Pose, Snippet, Target, TraversabilityScore

pytest.importorskip("torch")


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("headds")
    with DatasetWriter(root, seed=0) as w:
        for f in toy_frames(n_scenes=6, per_scene=3):
            w.add(f)
    seen: list[int] = []
    res = train_head(
        root,
        root / "head.safetensors",
        epochs=2,
        batch_size=16,
        on_epoch=lambda e, s: seen.append(e),
    )
    assert res.status == "trained" and res.epochs == 2 and seen == [1, 2]
    assert res.train_frames > 0 and res.val_frames > 0 and 1 <= res.best_epoch <= 2
    assert all(np.isfinite(h["train_loss"]) for h in res.history)
    return root, res.weights


def test_scorer_conforms(trained: tuple[Path, Path]) -> None:
    _, weights = trained
    scorer = HaltingHeadScorer(weights)
    assert isinstance(scorer, Scorer)
    rgb, depth = corridor(0)
    snip = Snippet("go", Target(6.5, 0.0), "p0", ((6.0, 0.45), (6.0, -0.45)))
    s = scorer.score(rgb, depth, snip, Pose(0.0, 0.0, None, 0.0))
    assert isinstance(s, TraversabilityScore)
    assert 0.0 <= s.score <= 1.0 and s.scorer == "halting_head"
    assert s.evidence["distance_m"] == pytest.approx(6.0)
    # No depth and no passage still score.
    s2 = scorer.score(rgb, None, Snippet("go", Target(1.0, 0.0)), Pose(0.0, 0.0))
    assert 0.0 <= s2.score <= 1.0
    assert scorer.p_halt(rgb, depth, 6.0, 0.0) == pytest.approx(1.0 - s.score, abs=1e-6)


def test_weights_round_trip_as_state_dict(trained: tuple[Path, Path], tmp_path: Path) -> None:
    from haltnav_agent.rvh.head_scorer import load_head
    from haltnav_agent.synth.head import save_head

    net, cfg = load_head(trained[1])
    pt = save_head(net, cfg, tmp_path / "head.pt")
    rgb, depth = corridor(1)
    a = HaltingHeadScorer(trained[1]).p_halt(rgb, depth, 3.0, 0.2)
    b = HaltingHeadScorer(pt).p_halt(rgb, depth, 3.0, 0.2)
    assert a == pytest.approx(b, abs=1e-6)


def test_evaluation_counts(trained: tuple[Path, Path]) -> None:
    root, weights = trained
    recs = load_split(root, "test")
    rep = evaluate_scorer(HaltingHeadScorer(weights), recs)
    assert rep.n == len(recs) and rep.status == "evaluated"
    assert rep.tp + rep.fn == sum(r.is_halt for r in recs)
    assert 0.0 <= rep.precision <= 1.0 and 0.0 <= rep.recall <= 1.0
    assert "halting_head" in format_reports([rep])


def test_bad_weights_are_refused(tmp_path: Path) -> None:
    (tmp_path / "x.safetensors").write_bytes(b"garbage")
    with pytest.raises(UserError, match="not a readable weights file"):
        HaltingHeadScorer(tmp_path / "x.safetensors")
    with pytest.raises(UserError, match="do not exist"):
        HaltingHeadScorer(tmp_path / "missing.pt")
    import torch

    torch.save({"state_dict": {}, "config": {"format": "something-else"}}, tmp_path / "o.pt")
    with pytest.raises(UserError, match="not a halting head"):
        HaltingHeadScorer(tmp_path / "o.pt")


def test_head_drives_the_rvh_monitor(trained: tuple[Path, Path]) -> None:
    from haltnav_agent.rvh.monitor import HaltingMonitor
    from haltnav_agent.rvh.scorers import make_scorer
    from haltnav_agent.types import Observation

    root, weights = trained
    from haltnav_agent.synth.head import HaltingHeadScorer as OldHome

    head = make_scorer("halting_head", weights=str(weights))
    assert isinstance(head, HaltingHeadScorer) and OldHome is HaltingHeadScorer
    assert type(head).__module__ == "haltnav_agent.rvh.head_scorer"
    monitor = HaltingMonitor(head)
    rec = load_split(root, "test")[0]
    pose = rec.pose()
    assert pose is not None
    snippet = rec.snippet()
    monitor.reset(snippet)
    depth = rec.depth_m()
    assert depth is not None
    obs = Observation(rgb=rec.rgb(), depth=depth, pose=pose)
    decision = monitor.check(obs, snippet)
    assert decision.kind in ("continue", "halt")
