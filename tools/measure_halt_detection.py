"""Frame-level detection rate of a scorer at the passages of a map, with the benchmark's obstacles.

For every non-vertical passage and each side of it, the robot stands ``--back`` metres before the
midpoint on the passage normal, facing it, with a clear line of sight. The simulator renders the
view with the passage open (a halt there is false) and blocked by each of the O setting's obstacle
kinds (``placing.block_passage``: a closed door, a box across the opening, people, wet-floor
signs; a miss is a blocked passage seen as clear). Whether the obstacle truly blocks the
passage is the simulator's own geodesic: it does when it lengthens the robot's shortest path to
just beyond the passage by more than the scorer's detour (three people or signs in a wide door
leave room beside them). Each cell is ``halted on truly blocked / truly blocked`` and, after
``+``, halts where the robot could get by.

    PYTHONPATH=$PWD python tools/measure_halt_detection.py ../shared/maps/real/*.osm office_floor
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import Counter

from haltnav_agent.executor.sim.placing import PassageFrame, block_passage
from haltnav_agent.executor.sim.simulator import Simulator
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.resources import bundled_map
from haltnav_agent.rvh.depth_scorer import DepthGeometryScorer
from haltnav_agent.types import Pose, Snippet, Target

DETOUR_M = 1.5  # the new scorer's default detour; the truth must not depend on the scorer
KINDS = ("door", "box", "people", "wet_floor_sign")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("maps", nargs="+")
    ap.add_argument("--back", type=float, nargs="+", default=[1.5, 2.5])
    ap.add_argument("--max-passages", type=int, default=60)
    args = ap.parse_args(argv)
    scorer = DepthGeometryScorer()
    print(
        "| map | views | open judged clear | door | box | people | wet_floor_sign | all blocked |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for ref in args.maps:
        m = load_map(bundled_map(ref))
        sim = Simulator(m)
        n_views, clear_ok = 0, 0
        hits: Counter[str] = Counter()
        truly: Counter[str] = Counter()
        extra: Counter[str] = Counter()
        passages = [p for p in m.passages.values() if not p.vertical and p.width >= 0.6]
        for p in sorted(passages, key=lambda p: p.id)[: args.max_passages]:
            level = m.areas[p.areas[0]].level
            for sign in (1.0, -1.0):
                frame = PassageFrame.of(p, level=level)
                for back in args.back:
                    x, y = frame.at(sign * back)
                    if sim.world.area_at(x, y, level) is None or sim.world.collides(
                        x, y, level, 0.3
                    ):
                        continue
                    sight = [frame.at(sign * back * k / 10.0) for k in range(2, 10)]
                    if any(sim.world.collides(a, b, level, 0.05) for a, b in sight):
                        continue
                    yaw = math.atan2(frame.my - y, frame.mx - x)
                    pose = Pose(x, y, level, yaw)
                    tx, ty = frame.at(-sign * 0.6)
                    snip = Snippet("through", Target(tx, ty, level), p.id, p.segment)
                    view = sim.render(pose)
                    base = sim.geodesic_distance((x, y, level), (tx, ty, level))
                    if not math.isfinite(base):
                        continue
                    n_views += 1
                    clear_ok += scorer.score(view.rgb, view.depth, snip, pose).score >= 0.5
                    for kind in KINDS:
                        before = set(sim.obstacles)
                        block_passage(sim, m, kind, p.id)
                        view = sim.render(pose)
                        length = sim.geodesic_distance((x, y, level), (tx, ty, level))
                        for oid in set(sim.obstacles) - before:
                            sim.remove_obstacle(oid)
                        halted = scorer.score(view.rgb, view.depth, snip, pose).score < 0.5
                        blocked = not length <= base + DETOUR_M
                        truly[kind] += blocked
                        hits[kind] += halted and blocked
                        extra[kind] += halted and not blocked
        rates = " | ".join(f"{hits[k]}/{truly[k]} +{extra[k]}" for k in KINDS)
        total = f"{sum(hits.values())}/{sum(truly.values())} +{sum(extra.values())}"
        print(
            f"| {ref.split('/')[-1]} | {n_views} | {clear_ok}/{n_views} | {rates} | {total} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
