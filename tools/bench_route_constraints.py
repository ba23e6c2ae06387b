"""What route constraints cost per query (issue 14.4): plain routes against constrained ones.

Usage:
    python tools/bench_route_constraints.py [--map PATH] [--pairs N] [--seed S] [--json]

On one map (default: the real merge_2 map), N random trips among 14 random leaf rooms are
routed four ways: plain; avoiding stairs and elevators; with the wheelchair profile; and via a
third random room. Every room's attachment is warmed first (it is computed once per room and
kept in a small cache), then each query's wall time is taken once per trip; the medians, the
95th percentiles and the outcome counts are printed, so a diagnosis of an unmet constraint
(one search per constraint) that gets expensive shows up. Constraints share the planner's cost
table: the script checks that no cost-cache file is written after the first build.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

from haltnav_agent.osmag.parse import load_map
from haltnav_agent.planning.constraints import PROFILES, RouteConstraints
from haltnav_agent.planning.planner import Planner

REPO = Path(__file__).resolve().parents[1]
DEFAULT_MAP = REPO.parent / "shared" / "maps" / "real" / "shanghaitech_merge_2.fixid.osm"
ROOMS = 14


def _p95(xs: list[float]) -> float:
    return sorted(xs)[max(0, int(round(0.95 * len(xs))) - 1)]


def run(map_path: Path, pairs: int, seed: int) -> dict[str, Any]:
    m = load_map(map_path)
    rooms = [a.id for a in m.leaf_areas() if a.area_type == "room" and m.passages_of(a.id)]
    rng = random.Random(seed)
    # Few enough rooms that every attachment stays in the planner's LRU cache (32 entries):
    # the rows then compare searches and diagnoses, not attaching points to doors.
    pool = rng.sample(rooms, min(len(rooms), ROOMS))
    trips = [tuple(rng.sample(pool, 3)) for _ in range(pairs)]
    out: dict[str, Any] = {"map": str(map_path), "pairs": pairs, "seed": seed}
    out["load_avg_1m_start"] = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as cache:
        pl = Planner(m, cache_dir=cache)
        files = sorted(p.name for p in Path(cache).rglob("*") if p.is_file())
        # Attaching a room's point to its doors is computed once per room; warm them first.
        t = time.perf_counter()
        for a, b, v in trips:
            pl.plan(a, b, RouteConstraints.of(via=[v]))
            pl.plan(a, b)
        out["warm_up_s"] = round(time.perf_counter() - t, 2)
        cases = {
            "plain": (PROFILES["default"], lambda v: RouteConstraints()),
            "avoid_stairs_elevator": (
                PROFILES["default"],
                lambda v: RouteConstraints.of(avoid=["stairs", "elevator"]),
            ),
            "wheelchair": (PROFILES["wheelchair"], lambda v: RouteConstraints()),
            "via_one_room": (PROFILES["default"], lambda v: RouteConstraints.of(via=[v])),
        }
        for name, (profile, make) in cases.items():
            pl.profile = profile
            times, status = [], Counter()
            for a, b, v in trips:
                c = make(v)
                t = time.perf_counter()
                plan = pl.plan(a, b, c)
                times.append((time.perf_counter() - t) * 1e3)
                status[plan.status] += 1
            out[name] = {
                "median_ms": round(statistics.median(times), 3),
                "p95_ms": round(_p95(times), 3),
                "status": dict(status),
            }
        out["cache_files_unchanged"] = files == sorted(
            p.name for p in Path(cache).rglob("*") if p.is_file()
        )
    out["load_avg_1m_end"] = os.getloadavg()[0]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--map", type=Path, default=DEFAULT_MAP)
    ap.add_argument("--pairs", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    res = run(args.map, args.pairs, args.seed)
    if args.json:
        print(json.dumps(res, indent=2))
        return
    print(f"map {res['map']}, {res['pairs']} random room pairs (seed {res['seed']})")
    for name in ("plain", "avoid_stairs_elevator", "wheelchair", "via_one_room"):
        r = res[name]
        times = f"median {r['median_ms']:7.3f} ms  p95 {r['p95_ms']:7.3f} ms"
        print(f"  {name:24s} {times}  {r['status']}")
    print(f"  warm-up (first attachments of {res['pairs']} trips): {res['warm_up_s']} s")
    print(f"  cost cache unchanged by constrained queries: {res['cache_files_unchanged']}")
    print(f"  load average {res['load_avg_1m_start']:.2f} -> {res['load_avg_1m_end']:.2f}")


if __name__ == "__main__":
    main()
