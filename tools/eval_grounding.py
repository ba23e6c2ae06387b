"""Grounding accuracy on the labelled goal set, per category, offline and with SmolLM2 ranking.

Usage:
    python tools/eval_grounding.py                   # offline grounder, the shipped goal set
    python tools/eval_grounding.py --rank smollm2    # with SmolLM2 likelihood ranking ([local])
    python tools/eval_grounding.py --set FILE --json # another goal set; JSON with the misses

The same figures come from ``haltnav ground --eval FILE [--rank smollm2]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from haltnav_agent.bench.grounding_eval import default_goal_set, evaluate_grounding, load_goal_set


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--set", dest="goal_set", default=None, help="goal set (JSON Lines)")
    ap.add_argument("--rank", choices=["none", "smollm2"], default="none")
    ap.add_argument("--json", action="store_true", help="print JSON with the wrong answers")
    args = ap.parse_args(argv)
    path = args.goal_set or default_goal_set()
    items = load_goal_set(path)
    ranker = None
    if args.rank == "smollm2":
        from haltnav_agent.agent.llm.lm_ranker import LMRanker

        ranker = LMRanker()
        ranker.load()
    t0 = time.perf_counter()
    ev = evaluate_grounding(
        items,
        base_dir=None,
        ranker=ranker,
        ranker_name="smollm2" if ranker else "offline",
    )
    secs = time.perf_counter() - t0
    if args.json:
        print(json.dumps({**ev.to_json(), "seconds": round(secs, 1)}, indent=2))
    else:
        print(f"goal set {path}: {len(items)} requests, ranker {ev.ranker}, {secs:.1f} s")
        print(ev.table())
        for r in ev.results:
            if not r.ok:
                print(
                    f"  wrong [{r.item.category}] {r.item.map} from {r.item.start!r}: "
                    f"{r.item.text!r} -> {r.status} {', '.join(r.got[:3]) or '-'} "
                    f"(want {' or '.join(r.item.expect)})"
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())
