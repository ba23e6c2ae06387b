"""Precision, recall (blocked = positive) and per-frame time of each RVH scorer (issue 5.6).

Usage:
    python tools/eval_scorers.py --frames build/rvh_frames      # a set from make_rvh_frames.py
    python tools/eval_scorers.py --generate 400                  # generate one in a temp folder
    python tools/eval_scorers.py --generate 100 --scorers depth people --json out.json

Scorers: depth (DepthGeometryScorer), people (PeopleClutterScorer, with depth for the floor
reference), people-rgb (the same without depth), depth+people (the lowest of the two, as the
monitor combines several scorers), vlm-tiny (VLMScorer on a tiny random Llava
built locally: plumbing and timing only, its verdicts are noise) and scripted (ScriptedScorer
always 1.0: the never-halting baseline). Any other name in the scorer registry (a plugin's
included) is built with its default arguments. Timings depend on the machine; they are reported, not
asserted.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from haltnav_agent.protocols import Scorer
from haltnav_agent.registry import SCORERS as REGISTERED
from haltnav_agent.rvh.evaluation import (
    LabelledFrame,
    ScorerReport,
    evaluate_scorer,
    format_reports,
    load_frames,
)
from haltnav_agent.rvh.scorers import make_scorer
from haltnav_agent.synth.frameset import FrameSetSpec, write_frame_set


class _NoDepth:
    """Hides the depth image from a scorer (RGB-only robots)."""

    def __init__(self, inner: Scorer, name: str) -> None:
        self.inner, self.name = inner, name

    def score(self, rgb: Any, depth: Any, snippet: Any, pose: Any) -> Any:
        from dataclasses import replace

        return replace(self.inner.score(rgb, None, snippet, pose), scorer=self.name)


def _depth() -> Scorer:
    from haltnav_agent.rvh.depth_scorer import DepthGeometryScorer

    return DepthGeometryScorer()


def _people() -> Scorer:
    from haltnav_agent.rvh.people_scorer import PeopleClutterScorer

    return PeopleClutterScorer()


def _people_rgb() -> Scorer:
    from haltnav_agent.rvh.people_scorer import PeopleClutterScorer

    return _NoDepth(PeopleClutterScorer(), "people-rgb")


def _vlm_tiny() -> Scorer:
    from haltnav_agent.rvh.prompting import load_prompt
    from haltnav_agent.rvh.vlm_scorer import VLMScorer
    from haltnav_agent.synth.tiny_vlm import build_tiny_vlm

    folder = Path(tempfile.mkdtemp(prefix="tiny-vlm-"))
    corpus = [load_prompt().template, "Yes", "No", "Answer Yes or No.", " Yes", " No"] * 3
    build_tiny_vlm(folder, corpus=corpus)
    return VLMScorer(folder, name="vlm-tiny")


class _Lowest:
    """The monitor's combination: the lowest ``ok`` score of several scorers decides."""

    def __init__(self, scorers: list[Scorer], name: str) -> None:
        self.scorers, self.name = scorers, name

    def score(self, rgb: Any, depth: Any, snippet: Any, pose: Any) -> Any:
        from dataclasses import replace

        results = [s.score(rgb, depth, snippet, pose) for s in self.scorers]
        ok = [r for r in results if r.status == "ok"] or results
        return replace(min(ok, key=lambda r: r.score), scorer=self.name)


def _depth_people() -> Scorer:
    return _Lowest([_depth(), _people()], "depth+people")


def _scripted() -> Scorer:
    from haltnav_agent.testing import ScriptedScorer

    return ScriptedScorer([1.0], name="scripted")


SCORERS: dict[str, Callable[[], Scorer]] = {
    "depth": _depth,
    "people": _people,
    "people-rgb": _people_rgb,
    "depth+people": _depth_people,
    "vlm-tiny": _vlm_tiny,
    "scripted": _scripted,
}


def _build(name: str) -> Scorer:
    return SCORERS[name]() if name in SCORERS else make_scorer(name)


def _frames(folder: Path, limit: int | None) -> Iterator[LabelledFrame]:
    for i, fr in enumerate(load_frames(folder)):
        if limit is not None and i >= limit:
            return
        yield fr


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--frames", type=Path, help="a frame set folder")
    src.add_argument("--generate", type=int, metavar="N", help="generate N frames first")
    ap.add_argument("--seed", type=int, default=0, help="seed for --generate")
    registered = [n for n in REGISTERED if n not in SCORERS]
    ap.add_argument("--scorers", nargs="+", default=list(SCORERS), choices=[*SCORERS, *registered])
    ap.add_argument("--threshold", type=float, default=0.5, help="tau_s: below it is blocked")
    ap.add_argument("--limit", type=int, default=None, help="frames per scorer (slow scorers)")
    ap.add_argument("--json", type=Path, help="write the reports here")
    ap.add_argument("--show-errors", type=int, default=5, help="misclassified frames to list")
    ap.add_argument(
        "--time-reps",
        type=int,
        default=0,
        metavar="R",
        help="also time each scorer best-of-R per frame on the first 40 frames (less noisy "
        "than the single timing of the main pass on a shared machine)",
    )
    args = ap.parse_args(argv)

    folder = args.frames
    if args.generate is not None:
        folder = Path(tempfile.mkdtemp(prefix="rvh-frames-"))
        write_frame_set(FrameSetSpec(n_frames=args.generate, seed=args.seed), folder)
        print(f"generated {args.generate} frames in {folder}")
    labels = [fr.label for fr in load_frames(folder)]
    print(
        f"{len(labels)} frames, {sum(lb.blocked for lb in labels)} blocked; "
        f"machine: {platform.processor() or platform.machine()}, numpy {np.__version__}"
    )
    reports: list[ScorerReport] = []
    for name in args.scorers:
        scorer = _build(name)
        reports.append(
            evaluate_scorer(scorer, _frames(folder, args.limit), threshold=args.threshold)
        )
    print(format_reports(reports))
    if args.time_reps > 0:
        print(f"\nbest-of-{args.time_reps} ms per frame (first 40 frames):")
        subset = list(_frames(folder, 40))
        for name in args.scorers:
            print(f"  {name:<16} {_best_of(_build(name), subset, args.time_reps):8.2f}")
    for r in reports:
        cats = ", ".join(f"{k} {v:.2f}" for k, v in r.recall_by_category.items())
        print(f"\n{r.scorer}: correct by category: {cats}")
        for fid, score, why in r.errors[: args.show_errors]:
            print(f"  miss {fid}: score {score:.2f}: {why}")
    hog = _hog_on_people(folder) if "people" in args.scorers else None
    if hog is not None:
        print(
            f"\nHOG on the simulator's 'people' frames: {hog['frames_with_detection']} of "
            f"{hog['people_frames']} frames with a detection ({hog['detections']} boxes); "
            f"on the other frames: {hog['other_detections']} boxes"
        )
    if args.json:
        out = {"reports": [r.as_dict() for r in reports], "hog_on_sim_people": hog}
        args.json.write_text(json.dumps(out, indent=2))
    return 0


def _best_of(scorer: Scorer, frames: list[LabelledFrame], reps: int) -> float:
    import time

    fr0 = frames[0]
    scorer.score(fr0.rgb, fr0.depth, fr0.label.snippet, fr0.label.robot_pose)  # warm up
    best = []
    for fr in frames:
        times = []
        for _ in range(reps):
            t0 = time.perf_counter()
            scorer.score(fr.rgb, fr.depth, fr.label.snippet, fr.label.robot_pose)
            times.append(time.perf_counter() - t0)
        best.append(min(times) * 1e3)
    return float(np.mean(best))


def _hog_on_people(folder: Path) -> dict[str, int]:
    """How often OpenCV's HOG pedestrian detector fires on the simulator's cylinder people."""
    from haltnav_agent.rvh.people_scorer import hog_people_detector

    detect = hog_people_detector()
    stats = {"people_frames": 0, "frames_with_detection": 0, "detections": 0, "other_detections": 0}
    for fr in load_frames(folder):
        n = len(detect(fr.rgb))
        if fr.label.category == "people" or (fr.label.obstacle or {}).get("kind") == "people":
            stats["people_frames"] += 1
            stats["frames_with_detection"] += n > 0
            stats["detections"] += n
        else:
            stats["other_detections"] += n
    return stats


if __name__ == "__main__":
    sys.exit(main())
