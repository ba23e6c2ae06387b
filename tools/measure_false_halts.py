"""Count visual halts with no obstacle on the way (false halts) on real maps.

Runs ``haltnav run``-style episodes (route-following dispatcher, built-in policy, full RVH
monitor) between room pairs drawn with a fixed seed, half of them on different floors where the
map has several, and counts halts per episode. Setting ``B`` injects nothing, so every halt is
false; setting ``O`` closes one door of the planned route whose closing leaves a detour, and a
halt at any other passage is false; a halt at the closed door is a detection (by the visual or
the collision term). Each halt is written as a JSON line (pose, snippet, reason)
so it can be replayed against a scorer.

    PYTHONPATH=$PWD python tools/measure_false_halts.py ../shared/maps/real/*.osm \
        --pairs 6 --seed 13 --setting B --out /tmp/halts.jsonl
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import time
from pathlib import Path
from typing import Any

from haltnav_agent.agent.compose import build_sim_session
from haltnav_agent.errors import NoRoute
from haltnav_agent.osmag.classify import is_corridor
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.planning.planner import Planner


def _rooms(m: OsmAGMap) -> list[str]:
    return sorted(
        a.id
        for a in m.leaf_areas()
        if a.area_type == "room" and not is_corridor(a) and m.passages_of(a.id)
    )


def _pairs(
    m: OsmAGMap, pl: Planner, n: int, rng: random.Random, min_route_m: float = 15.0
) -> list[tuple[str, str]]:
    """``n`` routable room pairs ``min_route_m`` apart (so they cross corridors and wings).

    Half go across floors where the map has several (fewer where few such pairs are routable).
    """
    rooms = _rooms(m)
    levels = {m.areas[r].level for r in rooms}
    want_cross = n // 2 if len(levels) > 1 else 0
    out: list[tuple[str, str]] = []
    for cross, count in ((True, want_cross), (False, n)):
        tries = 0
        while len(out) < count and tries < 2000:
            tries += 1
            a, b = rng.sample(rooms, 2)
            if (m.areas[a].level != m.areas[b].level) != cross or (a, b) in out:
                continue
            try:
                r = pl.route(a, b)
            except NoRoute:
                continue
            if r.cost_m >= min_route_m:
                out.append((a, b))
    return out


def _obstacle(pl: Planner, m: OsmAGMap, a: str, b: str) -> str | None:
    """A door of the route from a to b (not the first or last) whose closing leaves a detour."""
    route = pl.route(a, b)
    for pid in route.passages[1:-1]:
        if m.passage(pid).width >= 1.6 or m.passage(pid).vertical:
            continue
        pl.invalidate_passage(pid, "probe")
        try:
            pl.route(a, b)
            return pid
        except NoRoute:
            continue
        finally:
            pl.restore_passage(pid)
    return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("maps", nargs="+")
    ap.add_argument("--pairs", type=int, default=6)
    ap.add_argument("--seed", type=int, default=13)
    ap.add_argument("--setting", choices=("B", "O"), default="B")
    ap.add_argument("--out", default=None, help="JSONL file for the halts")
    ap.add_argument(
        "--min-route-m", type=float, default=15.0, help="shortest route between a pair's rooms"
    )
    args = ap.parse_args(argv)
    rows: list[dict[str, Any]] = []
    halts_out = open(args.out, "w") if args.out else None  # noqa: SIM115
    for path in args.maps:
        m = load_map(path)
        session = build_sim_session(m, monitor="full")
        pl, nav, sim = session.planner, session.navigator, session.simulator
        rng = random.Random(f"{args.seed}:{Path(path).name}")
        for a, b in _pairs(m, pl, args.pairs, rng, args.min_route_m):
            pl.reset_belief()
            for oid in list(sim.obstacles):
                sim.remove_obstacle(oid)
            obstacle = _obstacle(pl, m, a, b) if args.setting == "O" else None
            if args.setting == "O" and obstacle is None:
                continue
            if obstacle is not None:
                sim.close_passage(obstacle)
            began = time.perf_counter()
            ep = nav.run(b, start=a)
            false_halts = visual = 0
            detected = "-"
            for r in ep.snippet_results:
                h = r.halt
                if h is None:
                    continue
                false = h.passage != obstacle
                if obstacle is not None and not false and detected == "-":
                    detected = h.halt_kind
                false_halts += false
                visual += false and h.halt_kind == "visual"
                if halts_out is not None:
                    s, p = r.snippet, r.final_pose
                    rec = {
                        "map": path, "from": a, "to": b, "false": false, "kind": h.halt_kind,
                        "reason": h.reason,
                        "pose": p.as_list(), "target": [s.target.x, s.target.y, s.target.level],
                        "passage": s.target_passage, "segment": s.passage_segment,
                    }  # fmt: skip
                    halts_out.write(json.dumps(rec) + "\n")
                    halts_out.flush()
            rows.append(
                {
                    "map": Path(path).name,
                    "from": m.areas[a].label,
                    "to": m.areas[b].label,
                    "floors": "cross" if m.areas[a].level != m.areas[b].level else "same",
                    "obstacle": obstacle or "-",
                    "status": ep.status,
                    "halts": ep.halts,
                    "false_halts": false_halts,
                    "false_visual": visual,
                    "detected": detected if obstacle is not None else "n/a",
                    "steps": ep.steps,
                    "s": round(time.perf_counter() - began, 1),
                }
            )
            print(json.dumps(rows[-1]), flush=True)
    if halts_out is not None:
        halts_out.close()
    print(
        "\n| map | from | to | floors | obstacle | status | halts | false | false visual | "
        "detected by | steps |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        print(
            f"| {row['map']} | {row['from']} | {row['to']} | {row['floors']} | {row['obstacle']} | "
            f"{row['status']} | {row['halts']} | {row['false_halts']} | {row['false_visual']} | "
            f"{row['detected']} | {row['steps']} |"
        )
    n = len(rows)
    total = sum(r["false_halts"] for r in rows)
    vis = sum(r["false_visual"] for r in rows)
    ok = sum(r["status"] == "succeeded" for r in rows)
    print(
        f"\n{n} episodes, {ok} succeeded, {total} false halts ({total / max(n, 1):.2f} per "
        f"episode), {vis} of them visual"
    )
    with_obstacle = [r for r in rows if r["obstacle"] != "-"]
    if with_obstacle:
        seen = sum(r["detected"] == "visual" for r in with_obstacle)
        bumped = sum(r["detected"] == "collision" for r in with_obstacle)
        print(
            f"obstacle detected at its passage: {seen} of {len(with_obstacle)} by the visual term,"
            f" {bumped} by the collision term"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
