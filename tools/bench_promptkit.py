"""Cost of comparing cassette requests through the normalisers (``Matcher``) against characters.

Usage:
    python tools/bench_promptkit.py [--cassette PATH] [--repeat N] [--json]

Every recorded request of the cassette is rendered once and compared with itself, with a copy
whose decimal numbers all moved by 1 % (numbers line up: the fast path) and with a copy where one
word changed (the token alignment path). Times are wall time per request, median over
``--repeat`` rounds, on this machine; the load average is printed, since a busy machine
stretches wall time.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import time
from collections.abc import Callable
from pathlib import Path

from haltnav_agent.promptkit import Cassette, Matcher, render_request

REPO = Path(__file__).resolve().parents[1]
DEFAULT = REPO / "tests" / "prompt_snapshots" / "cassettes" / "home_apartment_route_detour.json"
_DECIMAL = re.compile(r"(?<![\w.])-?[0-9]+\.([0-9]+)")


def _moved(text: str) -> str:
    return _DECIMAL.sub(lambda m: f"{float(m.group()) * 1.01:.{len(m.group(1))}f}", text)


def _median_us(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e6


def main() -> None:
    """Print the per-request comparison times."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cassette", type=Path, default=DEFAULT)
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    cassette = Cassette.load(args.cassette)
    texts = [render_request(i.messages, i.tools) for i in cassette.interactions]
    variants = {
        "same": texts,
        "decimals_moved_1pct": [_moved(t) for t in texts],
        "one_word_changed": [t.replace("Choose the next", "Pick the next", 1) for t in texts],
    }
    matchers = {"matcher": Matcher(), "exact": Matcher.exact()}
    rows: dict[str, float] = {}
    for vname, nows in variants.items():
        for mname, m in matchers.items():

            def run(m: Matcher = m, nows: list[str] = nows) -> None:
                for rec, now in zip(texts, nows, strict=True):
                    m.diff(rec, now, "recorded", "now")

            rows[f"{vname}/{mname}_us_per_request"] = _median_us(run, args.repeat) / len(texts)
    info = {
        "requests": len(texts),
        "mean_request_chars": round(statistics.mean(len(t) for t in texts)),
        "loadavg_1m": os.getloadavg()[0],
        **{k: round(v, 1) for k, v in rows.items()},
    }
    if args.json:
        print(json.dumps(info, indent=2))
        return
    for k, v in info.items():
        print(f"{k:45s} {v}")


if __name__ == "__main__":
    main()
