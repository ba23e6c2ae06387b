"""SHA-256 of every map's full cost table (costs and polylines), to diff two planner versions.

Usage:
    PYTHONPATH=CHECKOUT python tools/cost_table_hashes.py [MAP ...] [--fine] > hashes.txt

Builds each table without the cache and hashes the payload the cache file would hold, so a
change meant to speed the build up can be checked to change nothing: run it on the old and the
new checkout and diff the outputs (build times go to stderr). Without MAP arguments: every
bundled map and both maps in ``../shared/maps/real/``. ``--fine`` adds a second grid (0.05 m
cells, 0.25 m robot radius). ``HALTNAV_PLAN_WORKERS`` applies as usual.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import time
from pathlib import Path

from haltnav_agent.osmag.parse import load_map
from haltnav_agent.planning import costs
from haltnav_agent.planning.grid import GridParams
from haltnav_agent.resources import bundled_maps

REAL = Path(__file__).resolve().parents[1].parent / "shared" / "maps" / "real"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("maps", nargs="*", type=Path, help="Map files (default: bundled and real).")
    ap.add_argument("--fine", action="store_true", help="Also 0.05 m cells, 0.25 m radius.")
    args = ap.parse_args()
    maps = args.maps or [*bundled_maps(), *sorted(REAL.glob("*.osm"))]
    grids = [GridParams()] + ([GridParams(resolution=0.05, robot_radius=0.25)] if args.fine else [])
    for path in maps:
        m = load_map(path)
        for params in grids:
            t = time.perf_counter()
            table = costs.build_costs(m, params, use_cache=False)
            seconds = time.perf_counter() - t
            # The payload line of the cache file: every area's passages, costs and polylines.
            body = costs._encode(table.areas, table.key, m, params).split(b"\n")[1]
            digest = hashlib.sha256(body).hexdigest()
            grid = f"{params.resolution:g}m/{params.robot_radius:g}m"
            print(f"{path.stem} {grid} {digest}", flush=True)
            print(f"{path.stem} {grid}: built in {seconds:.2f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
