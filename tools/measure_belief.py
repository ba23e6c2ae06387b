"""Issue 17's acceptance figures: a door reopened, two robots one store, concurrent writers.

Usage:
    python tools/measure_belief.py [--postgres] [--json]

1. Door reopened (CLI, as a user runs it): ``haltnav run office_floor --obstacle P --belief
   sqlite:b.db`` halts at P and detours; ``haltnav belief expire b.db --older-than 0s``; the
   same run with the door open re-probes P, clears it and takes the short route. P is the door
   the demo closes (the first on the planned route that leaves a detour).
2. Two robots, one store: robot A's run halts at P; robot B, a later run in another process
   with the door still shut, routes around it (halts counted). sqlite, and postgres with
   ``--postgres`` (a throwaway server from Debian's binaries, as the tests start one).
3. 4 processes x 1000 entries at once: entries stored, and the wall time.
4. ``--write-map`` after run 1, loaded again: the entries it restores.

Every run is a fresh ``python -m haltnav_agent`` process; path lengths are what the robot drove.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

MAP, START, GOAL = "office_floor", "office_302", "coffee machine"


def _haltnav(*args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "haltnav_agent", *args], capture_output=True, text=True, env=env
    )


def _run(store: str, *extra: str) -> dict[str, Any]:
    out = _haltnav("run", MAP, "--goal", GOAL, "--from", START, "--belief", store, "--json", *extra)
    if out.returncode not in (0, 1):
        raise SystemExit(f"haltnav run failed ({out.returncode}): {out.stderr}")
    data: dict[str, Any] = json.loads(out.stdout)
    return data


def _door() -> str:
    from haltnav_agent.agent.demo import choose_blocked_door
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.planning.planner import Planner
    from haltnav_agent.resources import bundled_map

    m = load_map(bundled_map(MAP))
    pl = Planner(m)
    return choose_blocked_door(m, pl, m.find_area(START).id, m.find_area("kitchenette").id)


def door_reopened(tmp: Path, door: str) -> dict[str, Any]:
    db = tmp / "b.db"
    out_map = tmp / "out.osm"
    run1 = _run(f"sqlite:{db}", "--obstacle", door, "--write-map", str(out_map))
    expired = _haltnav("belief", "expire", str(db), "--older-than", "0s").stdout.strip()
    run2 = _run(f"sqlite:{db}")
    shown = _haltnav("belief", "show", str(db)).stdout.strip()

    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.planning.belief_tags import belief_from_map

    restored = [e.describe() for e in belief_from_map(load_map(out_map)).entries()]
    return {
        "door": door,
        "run1": {k: run1[k] for k in ("status", "halts", "invalidated", "path_length_m")},
        "expire": expired,
        "run2": {k: run2[k] for k in ("status", "halts", "invalidated", "path_length_m")},
        "store_after": shown,
        "write_map_restores": restored,
    }


def two_robots(store: str, door: str) -> dict[str, Any]:
    a = _run(store, "--obstacle", door)
    b = _run(store, "--obstacle", door)
    return {
        "store": store.split("@")[-1],
        "robot_a": {k: a[k] for k in ("status", "halts", "invalidated", "path_length_m")},
        "robot_b": {k: b[k] for k in ("status", "halts", "invalidated", "path_length_m")},
    }


def writers(spec: str) -> dict[str, Any]:
    from belief_store_support import PER_WRITER, WRITERS, concurrent_writers_lose_nothing

    from haltnav_agent.beliefstore import open_store

    t0 = time.perf_counter()
    concurrent_writers_lose_nothing(spec)  # asserts every entry is there, once, in order
    wall = time.perf_counter() - t0
    n = len(open_store(spec).read(0).entries)
    return {"writers": WRITERS, "each": PER_WRITER, "stored": n, "wall_s": round(wall, 2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--postgres", action="store_true", help="also measure a postgres store")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    door = _door()
    report: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        report["door_reopened"] = door_reopened(tmp, door)
        report["two_robots_sqlite"] = two_robots(f"sqlite:{tmp / 'fleet.db'}", door)
        report["writers_sqlite"] = writers(f"sqlite:{tmp / 'w.db'}")
        if args.postgres:
            from pg_support import fresh_database, postgres_server

            with postgres_server() as url:
                report["two_robots_postgres"] = two_robots(fresh_database(url, "fleet"), door)
                report["writers_postgres"] = writers(fresh_database(url, "w"))
    if args.json:
        print(json.dumps(report, indent=2))
        return
    for key, value in report.items():
        print(f"{key}: {json.dumps(value, indent=2)}")


if __name__ == "__main__":
    main()
