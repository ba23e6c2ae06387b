"""What ``bench-tasks`` costs per map: generation time against ``--per-map`` (issue 13, item 7).

Usage:
    python tools/bench_task_generation.py MAP... [--per-map N ...] [--all-pairs K] [--json]

For each map and each ``--per-map`` value the generator runs in this process (the map is parsed
and its simulator world built first, and that set-up is timed on its own): the row gives wall
and CPU time (CPU is the fairer figure on a shared machine), tasks made, samples drawn and
the status. Run it with ``PYTHONPATH`` on an older checkout to time that checkout's generator
(whose ``generate_tasks`` has no samples to count).

``--all-pairs K`` also times what the all-pairs design did per room pair (a route, the O
obstacle's detour and simulator checks) on K random pairs, and multiplies by the map's number
of room pairs: the estimated cost of checking every pair on that map.
"""

from __future__ import annotations

import argparse
import json
import random
import time
from pathlib import Path
from typing import Any

from haltnav_agent.agent.compose import sim_world
from haltnav_agent.bench import generate
from haltnav_agent.errors import NoRoute
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.osmag.placement import free_point
from haltnav_agent.osmag.text import area_kind
from haltnav_agent.resources import bundled_map


def _timed(fn: Any) -> tuple[Any, float, float]:
    t, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t, time.process_time() - c


def _generate(path: Path, n: int) -> dict[str, Any]:
    if hasattr(generate, "generate_map_tasks"):
        world = sim_world(load_map(path))
        made, wall, cpu = _timed(lambda: generate.generate_map_tasks(world, n, map_name=path.stem))
        return {"tasks": len(made.tasks), "samples": made.attempts, "status": made.status,
                "with_o": sum(t.obstacle is not None for t in made.tasks),
                "wall_s": round(wall, 2), "cpu_s": round(cpu, 2)}  # fmt: skip
    tasks, wall, cpu = _timed(lambda: generate.generate_tasks(path, n))
    return {"tasks": len(tasks), "samples": None, "status": "old",
            "with_o": sum(t.obstacle is not None for t in tasks),
            "wall_s": round(wall, 2), "cpu_s": round(cpu, 2)}  # fmt: skip


def _all_pairs_estimate(path: Path, k: int) -> dict[str, Any]:
    world = sim_world(load_map(path))
    m, planner = world.map, world.planner
    rooms = [
        a.id for a in m.leaf_areas()
        if area_kind(a) not in ("corridor", "stairs", "elevator", "structure")
        and m.passages_of(a.id)
    ]  # fmt: skip
    pairs = len(rooms) * (len(rooms) - 1)
    rng = random.Random(0)
    t, c = time.perf_counter(), time.process_time()
    for _ in range(k):
        s, g = rng.sample(rooms, 2)
        try:
            route = planner.route(s, g)
        except NoRoute:
            continue
        sx, sy = free_point(m.areas[s])
        gx, gy = free_point(m.areas[g])

        def check(spec: Any, s_xyl: Any = (sx, sy, m.areas[s].level),
                  g_xyl: Any = (gx, gy, m.areas[g].level)) -> bool:  # fmt: skip
            return generate._physically_passable(world, spec, s_xyl, g_xyl)

        generate._obstacle(planner, m, s, g, route.passages, rng, check)
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    return {"rooms": len(rooms), "pairs": pairs, "sampled": k,
            "per_pair_s": round(wall / k, 3),
            "all_pairs_est_s": round(wall / k * pairs),
            "all_pairs_est_cpu_s": round(cpu / k * pairs)}  # fmt: skip


def main() -> None:
    """Time the generator on each map and print a table (or JSON)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("maps", nargs="+")
    ap.add_argument("--per-map", type=int, nargs="+", default=[5, 10, 20])
    ap.add_argument("--all-pairs", type=int, default=0, metavar="K")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = []
    for ref in args.maps:
        path = bundled_map(ref)
        m, load_wall, _ = _timed(lambda path=path: sim_world(load_map(path)).map)
        base = {"map": path.name, "areas": len(m.areas), "setup_s": round(load_wall, 2)}
        for n in args.per_map:
            rows.append({**base, "per_map": n, **_generate(path, n)})
        if args.all_pairs:
            rows.append(
                {**base, "per_map": "all pairs", **_all_pairs_estimate(path, args.all_pairs)}
            )
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    keys = list(dict.fromkeys(k for r in rows for k in r))
    print("| " + " | ".join(keys) + " |")
    print("|" + "---|" * len(keys))
    for r in rows:
        cells = ["-" if r.get(k) is None else str(r.get(k, "")) for k in keys]
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
