"""Benchmark episodes with the trained halting head as the RVH scorer, next to the depth scorer.

Usage::

    python tools/bench_head_episodes.py --weights head.safetensors [--tasks 12] [--json out.json]

Runs the first ``--tasks`` tasks of the bundled suite (``haltnav_agent/bench/suites``) in the
obstacle setting ``O`` at instruction level L2 with the ``haltnav`` method (dispatcher +
executor + full monitor), once per visual scorer: ``depth`` (DepthGeometryScorer, the default)
and ``halting_head`` (picked by name, as ``haltnav bench --scorer halting_head --scorer-arg
weights=...`` does). Episodes are scored with the bench's own metrics. Results are printed, not
asserted.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from haltnav_agent.bench.methods import run_episode_spec
from haltnav_agent.bench.tasks import EpisodeSpec, load_tasks

SUITE = Path(__file__).resolve().parents[1] / "haltnav_agent" / "bench" / "suites" / "builtin.jsonl"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--weights", type=Path, required=True, help="a trained halting head")
    ap.add_argument("--tasks", type=int, default=12)
    ap.add_argument("--suite", type=Path, default=SUITE)
    ap.add_argument("--level", default="L2")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)

    tasks = [t for t in load_tasks(args.suite) if t.obstacle is not None][: args.tasks]
    variants: dict[str, tuple[str | None, dict[str, Any]]] = {
        "depth": (None, {}),
        "halting_head": ("halting_head", {"weights": str(args.weights)}),
    }
    rows: list[dict[str, Any]] = []
    for name, (scorer, options) in variants.items():
        for t in tasks:
            spec = EpisodeSpec(task=t, level=args.level, setting="O", method="haltnav")
            rec = run_episode_spec(
                spec, keep_trajectory=False, scorer=scorer, scorer_options=options
            )
            rec["scorer"] = name
            rows.append(rec)
            print(
                f"{name:13s} {t.task_id:22s} {rec.get('obstacle')!s:15s} "
                f"status {rec.get('status')} sr {rec.get('sr')} spl {rec.get('spl', 0):.2f} "
                f"collisions {rec.get('collisions')} halts {rec.get('halts')}",
                flush=True,
            )
    print("\n| scorer | episodes | SR | SPL | collisions/episode | halts/episode |")
    print("|---|---|---|---|---|---|")
    for name in variants:
        mine = [r for r in rows if r["scorer"] == name]
        n = max(1, len(mine))
        sr = sum(float(r.get("sr", 0)) for r in mine) / n
        sp = sum(float(r.get("spl", 0)) for r in mine) / n
        col = sum(float(r.get("collisions", 0)) for r in mine) / n
        halts = sum(float(r.get("halts", 0)) for r in mine) / n
        print(f"| {name} | {len(mine)} | {sr:.3f} | {sp:.3f} | {col:.2f} | {halts:.2f} |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
