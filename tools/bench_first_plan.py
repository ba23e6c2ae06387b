"""First-plan benchmark (issue 13.8): ``haltnav plan MAP`` with a cold and a warm cost cache.

Usage:
    python tools/bench_first_plan.py [--map PATH --from A --to B ...] [--repeat N]
        [--workers N|auto] [--json]

Each run is a fresh ``python -m haltnav_agent plan`` process, so imports and map parsing count,
as they do for a user. A cold run gets an empty cache folder (``--cache-dir``), a warm one the
folder its cold run filled. Times are wall time and the child's CPU time (user + system); on a
busy machine wall time includes waiting for a core, so compare CPU times across runs. Without
``--map``, both maps in ``../shared/maps/real/`` are measured with two rooms on different wings.
Each row also gives the route's cost, which must not change between planner versions.
``--workers`` sets ``HALTNAV_PLAN_WORKERS`` for the runs (default: unset, a serial build); CPU
time includes the worker processes.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "maps" / "real"
DEFAULTS = (
    (REAL / "shanghaitech_merge_2.fixid.osm", "E1d-F2-12", "E1c-F2-28"),
    (REAL / "shanghaitech_merge_v1.semantic.osm", "E1d-F2-12", "E1d-F2-05"),
)


def _plan(
    map_path: Path, start: str, goal: str, cache: Path, workers: str | None
) -> tuple[float, float, float]:
    """One ``haltnav plan`` process: wall seconds, CPU seconds and the route's cost."""
    argv = [sys.executable, "-m", "haltnav_agent", "plan", str(map_path)]
    argv += ["--from", start, "--to", goal, "--json", "--cache-dir", str(cache)]
    path = os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    env = dict(os.environ, PYTHONPATH=path)
    if workers is not None:
        env["HALTNAV_PLAN_WORKERS"] = workers
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    proc = subprocess.run(argv, capture_output=True, text=True, env=env, check=False)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"haltnav plan failed ({proc.returncode}): {proc.stderr.strip()}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, float(json.loads(proc.stdout)["cost_m"])


def run(
    map_path: Path, start: str, goal: str, repeat: int, workers: str | None = None
) -> dict[str, Any]:
    cold: list[tuple[float, float]] = []
    warm: list[tuple[float, float]] = []
    costs: set[float] = set()
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as tmp:
            cache = Path(tmp)
            wall, cpu, cost = _plan(map_path, start, goal, cache, workers)
            cold.append((wall, cpu))
            costs.add(cost)
            wall, cpu, cost = _plan(map_path, start, goal, cache, workers)
            warm.append((wall, cpu))
            costs.add(cost)
    if len(costs) != 1:
        raise SystemExit(f"{map_path.name}: the route cost changed between runs: {sorted(costs)}")
    return {
        "map": map_path.name,
        "from": start,
        "to": goal,
        "repeat": repeat,
        "workers": workers or "default",
        "cost_m": costs.pop(),
        "cold_wall_s": statistics.median(w for w, _ in cold),
        "cold_cpu_s": statistics.median(c for _, c in cold),
        "warm_wall_s": statistics.median(w for w, _ in warm),
        "warm_cpu_s": statistics.median(c for _, c in warm),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--map", action="append", type=Path, default=[], help="A map (repeatable).")
    ap.add_argument("--from", dest="start", action="append", default=[], help="Start, per --map.")
    ap.add_argument("--to", dest="goal", action="append", default=[], help="Goal, per --map.")
    ap.add_argument("--repeat", type=int, default=3, help="Runs per map; medians are reported.")
    ap.add_argument("--workers", default=None, help="HALTNAV_PLAN_WORKERS for the runs.")
    ap.add_argument("--json", action="store_true", help="Print the rows as JSON.")
    args = ap.parse_args()
    if not len(args.map) == len(args.start) == len(args.goal):
        ap.error("give --from and --to once per --map")
    cases = list(zip(args.map, args.start, args.goal, strict=True)) or list(DEFAULTS)
    load0 = os.getloadavg()[0]
    rows = [run(m, a, b, max(1, args.repeat), args.workers) for m, a, b in cases]
    if args.json:
        print(json.dumps({"load_avg_1m_start": load0, "rows": rows}, indent=2))
        return
    print(
        f"load average at start: {load0:.2f} on {os.cpu_count()} CPUs; medians of "
        f"{args.repeat}; HALTNAV_PLAN_WORKERS={args.workers or '(unset)'}"
    )
    print(f"{'map':38} {'cold wall':>9} {'cold cpu':>9} {'warm wall':>9} {'warm cpu':>9} cost")
    for r in rows:
        print(
            f"{r['map']:38} {r['cold_wall_s']:8.2f}s {r['cold_cpu_s']:8.2f}s "
            f"{r['warm_wall_s']:8.2f}s {r['warm_cpu_s']:8.2f}s {r['cost_m']:.3f} m"
        )


if __name__ == "__main__":
    main()
