"""What reading a big map costs: validate time and peak memory against map size (issue 11, §2.4).

Usage:
    python tools/bench_map_limits.py [--rooms N ...] [--tags K] [--json]

For each room count a synthetic one-level osmAG file is written (a grid of square rooms, a door
between every pair of neighbours, ``--tags`` extra tags per room), then ``haltnav_agent``'s
``validate_map`` runs on it in a fresh subprocess so that the peak RSS belongs to that one file.
Each row gives the file size, its element count (every start tag: node, way, nd, tag ...), wall
and CPU time and peak RSS (CPU time is the fairer figure on a shared machine). Files over the
default element budget are validated with the budget raised, so that the cost of what the limit
prevents is measured too.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]

_CHILD = textwrap.dedent(
    """
    import json, resource, sys, time
    from haltnav_agent.osmag.validate import validate_map
    t, c = time.perf_counter(), time.process_time()
    report = validate_map(sys.argv[1], max_elements=int(sys.argv[2]))
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    rss_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"status": report.status, "message": report.message, "wall_s": wall,
                      "cpu_s": cpu,
                      "peak_rss_mb": rss_kb / 1024, "areas": len(report.map.areas)
                      if report.map else 0}))
    """
)


def write_grid_map(path: Path, rooms: int, extra_tags: int = 0) -> int:
    """Write a ``rooms``-room grid map to ``path``; returns its element count."""
    side = max(1, math.ceil(math.sqrt(rooms)))
    lat0, lon0 = 31.0, 121.0
    dlat, dlon = 4.0 / 111_000.0, 4.0 / 95_000.0  # about 4 m squares
    elements = 1  # <osm>
    with path.open("w", encoding="utf-8") as fh:
        fh.write("<?xml version='1.0' encoding='UTF-8'?>\n<osm version='0.6'>\n")

        def nid(r: int, c: int) -> int:
            return -(1 + r * (side + 1) + c)

        for r in range(side + 1):
            for c in range(side + 1):
                root = " root='true'" if r == c == 0 else ""
                fh.write(
                    f"  <node id='{nid(r, c)}' lat='{lat0 + r * dlat:.11f}' "
                    f"lon='{lon0 + c * dlon:.11f}'{root} />\n"
                )
                elements += 1
        base = 10_000_000
        made = 0
        for r in range(side):
            for c in range(side):
                if made >= rooms:
                    break
                wid = -(base + r * side + c)
                ring = [nid(r, c), nid(r, c + 1), nid(r + 1, c + 1), nid(r + 1, c), nid(r, c)]
                tags = {
                    "osmAG:type": "area",
                    "osmAG:areaType": "room",
                    "name": f"room_{r}_{c}",
                    "level": "1",
                    "height": "3",
                }
                tags.update({f"note:{k}": f"value {k}" for k in range(extra_tags)})
                fh.write(f"  <way id='{wid}'>\n")
                fh.writelines(f"    <nd ref='{n}' />\n" for n in ring)
                fh.writelines(f"    <tag k='{k}' v='{v}' />\n" for k, v in tags.items())
                fh.write("  </way>\n")
                elements += 1 + len(ring) + len(tags)
                made += 1
        pid = -(2 * base)
        for r in range(side):
            for c in range(side):
                here = r * side + c
                for dr, dc, a, b in ((0, 1, (r, c + 1), (r + 1, c + 1)), (1, 0, (r + 1, c), None)):
                    rr, cc = r + dr, c + dc
                    there = rr * side + cc
                    if rr >= side or cc >= side or here >= rooms or there >= rooms:
                        continue
                    n1, n2 = nid(*a), nid(*(b or (r + 1, c + 1)))
                    tags = {
                        "osmAG:type": "passage",
                        "osmAG:from": str(-(base + here)),
                        "osmAG:to": str(-(base + there)),
                        "level": "1",
                    }
                    fh.write(f"  <way id='{pid}'>\n    <nd ref='{n1}' />\n    <nd ref='{n2}' />\n")
                    fh.writelines(f"    <tag k='{k}' v='{v}' />\n" for k, v in tags.items())
                    fh.write("  </way>\n")
                    elements += 3 + len(tags)
                    pid -= 1
        fh.write("</osm>\n")
    return elements


def _child(path: Path, budget: int) -> dict[str, Any]:
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, str(path), str(budget)],
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0:
        raise SystemExit(proc.stderr)
    out: dict[str, Any] = json.loads(proc.stdout)
    return out


def measure(rooms: int, extra_tags: int, folder: Path) -> dict[str, Any]:
    """Write one map and validate it in a subprocess."""
    from haltnav_agent.osmag.xmlload import DEFAULT_MAX_ELEMENTS

    path = folder / f"grid_{rooms}.osm"
    elements = write_grid_map(path, rooms, extra_tags)
    budget = max(DEFAULT_MAX_ELEMENTS, elements + 1)
    row: dict[str, Any] = _child(path, budget)
    if elements > DEFAULT_MAX_ELEMENTS:
        refused = _child(path, DEFAULT_MAX_ELEMENTS)
        row["refused"] = {k: refused[k] for k in ("status", "wall_s", "cpu_s", "peak_rss_mb")}
    row.update(
        rooms=rooms,
        elements=elements,
        mb=path.stat().st_size / 1e6,
        over_default_budget=elements > DEFAULT_MAX_ELEMENTS,
    )
    path.unlink()
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rooms", type=int, nargs="+", default=[1_000, 10_000, 50_000])
    ap.add_argument("--tags", type=int, default=4, help="extra tags per room")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        rows = [measure(n, args.tags, Path(tmp)) for n in args.rooms]
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(
        f"{'rooms':>7} {'MB':>7} {'elements':>10} {'wall s':>8} {'CPU s':>8} {'peak RSS MB':>11}"
        "  status"
    )
    for r in rows:
        note = " (over the default budget; raised)" if r["over_default_budget"] else ""
        print(
            f"{r['rooms']:>7} {r['mb']:>7.1f} {r['elements']:>10} {r['wall_s']:>8.2f} "
            f"{r['cpu_s']:>8.2f} {r['peak_rss_mb']:>11.0f}  {r['status']}{note}"
        )
        if "refused" in r:
            f = r["refused"]
            print(
                f"{'':>7} {'':>7} {'':>10} {f['wall_s']:>8.2f} {f['cpu_s']:>8.2f} "
                f"{f['peak_rss_mb']:>11.0f}  {f['status']} at the default budget"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
