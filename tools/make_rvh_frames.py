"""Generate the labelled RVH frame set (issue 5.6): simulator frames, clear and blocked.

Usage:
    python tools/make_rvh_frames.py                       # 400 frames into build/rvh_frames
    python tools/make_rvh_frames.py --out DIR --n 40 --maps home_apartment office_floor

Each frame is DIR/<id>.npz (rgb, depth) plus DIR/<id>.png, labelled in DIR/labels.jsonl. How the
scenes and their labels are made is documented in haltnav_agent/synth/frameset.py.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from haltnav_agent.errors import HaltnavError
from haltnav_agent.synth.frameset import FrameSetSpec, summarise, write_frame_set

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", type=Path, default=ROOT / "build" / "rvh_frames")
    ap.add_argument("--n", type=int, default=400, help="frames to generate")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--maps", nargs="+", default=list(FrameSetSpec().maps))
    args = ap.parse_args(argv)
    spec = FrameSetSpec(maps=tuple(args.maps), n_frames=args.n, seed=args.seed)
    t0 = time.perf_counter()
    try:
        labels = write_frame_set(spec, args.out)
    except HaltnavError as exc:
        print(f"error: {exc.message}", file=sys.stderr)
        return 2
    dt = time.perf_counter() - t0
    blocked = sum(lb.blocked for lb in labels)
    print(f"wrote {len(labels)} frames ({blocked} blocked) to {args.out} in {dt:.1f} s")
    for cat, n in summarise(labels).items():
        print(f"  {cat:<16} {n}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
