"""Benchmark the synthesis pipeline: physics frames per second, writing, head latency.

Usage::

    python tools/bench_synth.py [--frames 2000] [--out build/synth_bench] [--weights HEAD] [--json]

Builds a physics dataset from all bundled maps (like ``haltnav synth physics``), reporting wall
and CPU seconds (CPU time is less distorted by other load on a shared machine), then, with
``--weights``, the halting head's per-frame latency on the test split. Results are printed,
not asserted: timings depend on the machine.
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from haltnav_agent.resources import bundled_maps
from haltnav_agent.synth.physics import PhysicsConfig
from haltnav_agent.synth.pipeline import build_physics_dataset


def _head_latency(data: Path, weights: Path, n: int = 200) -> dict[str, float]:
    from haltnav_agent.rvh.head_scorer import HaltingHeadScorer
    from haltnav_agent.synth.records import load_split

    recs = load_split(data, "test")[:n]
    frames = [(r.rgb(), r.depth_m(), r.snippet(), r.pose()) for r in recs]
    scorer = HaltingHeadScorer(weights)
    for rgb, depth, snip, pose in frames[:5]:
        assert pose is not None
        scorer.score(rgb, depth, snip, pose)
    t0, c0 = time.perf_counter(), time.process_time()
    for rgb, depth, snip, pose in frames:
        assert pose is not None
        scorer.score(rgb, depth, snip, pose)
    k = max(1, len(frames))
    return {
        "frames": float(len(frames)),
        "wall_ms_per_frame": 1000 * (time.perf_counter() - t0) / k,
        "cpu_ms_per_frame": 1000 * (time.process_time() - c0) / k,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--frames", type=int, default=2000)
    ap.add_argument("--out", type=Path, default=Path("build/synth_bench"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--weights", type=Path, default=None, help="a trained head to time")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    if args.out.exists():
        shutil.rmtree(args.out)
    maps = [p.stem for p in bundled_maps()]
    t0, c0 = time.perf_counter(), time.process_time()
    run = build_physics_dataset(maps, args.out, PhysicsConfig(frames=args.frames, seed=args.seed))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    result: dict[str, Any] = {
        "machine": platform.processor() or platform.machine(),
        "frames": run.dataset.total,
        "status": run.status,
        "maps": len(maps),
        "approaches": sum(run.physics.approaches.values()),
        "wall_s": round(wall, 2),
        "cpu_s": round(cpu, 2),
        "frames_per_cpu_s": round(run.dataset.total / max(cpu, 1e-9), 1),
        "dropped": run.physics.dropped,
        "splits": dict(run.dataset.frames),
    }
    if args.weights is not None:
        result["head"] = _head_latency(args.out, args.weights)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for k, v in result.items():
            print(f"{k}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
