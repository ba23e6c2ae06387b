"""Benchmark the built-in simulator: renderer frames per second and simulator steps per second.

Usage::

    python tools/bench_sim.py [--map office_floor] [--frames 500] [--steps 2000] [--json]

Poses are random free cells of the geodesic grid (seeded). The process is pinned to one CPU
core where the OS allows it, so the numbers are single-core numbers, and rates are per second
of CPU time (``time.process_time``), so other load on a shared machine distorts them less.
Results are printed, not asserted: timings depend on the machine.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import random
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from haltnav_agent.errors import DependencyMissing
from haltnav_agent.executor.sim.camera import Camera
from haltnav_agent.executor.sim.raycast import Raycaster
from haltnav_agent.executor.sim.simulator import Simulator
from haltnav_agent.executor.sim.world import World
from haltnav_agent.osmag import OsmAGMap, load_map
from haltnav_agent.resources import bundled_map
from haltnav_agent.types import Action, Pose

REAL = Path(__file__).resolve().parents[2] / "shared" / "maps" / "real"


def pin_one_core() -> str:
    if hasattr(os, "sched_setaffinity"):
        cores = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cores[-1]})
        return f"pinned to core {cores[-1]}"
    return "not pinned (no sched_setaffinity)"


def load(ref: str) -> OsmAGMap:
    try:
        return load_map(bundled_map(ref))
    except Exception:  # noqa: BLE001 - fall back to the vendored real map
        return load_map(REAL / "shanghaitech_merge_2.fixid.osm")


def random_poses(sim: Simulator, n: int, seed: int) -> list[Pose]:
    rng = random.Random(seed)
    out = []
    levels = list(sim.world.levels)
    for _ in range(n):
        level = rng.choice(levels)
        grid, free = sim.geodesic.free_mask(level)
        ys, xs = np.nonzero(free)
        k = rng.randrange(len(ys))
        x, y = grid.centre(int(ys[k]), int(xs[k]))
        out.append(Pose(x, y, level, rng.uniform(-math.pi, math.pi)))
    return out


def fps(render: Any, poses: list[Pose], warmup: int = 20) -> tuple[float, float]:
    """``(per CPU second, per wall second)``: the first counts other load on the machine less."""
    for p in poses[:warmup]:
        render(p)
    t, w = time.process_time(), time.perf_counter()
    for p in poses:
        render(p)
    return len(poses) / (time.process_time() - t), len(poses) / (time.perf_counter() - w)


def steps_per_second(sim: Simulator, start: Pose, n: int, seed: int) -> dict[str, float]:
    rng = random.Random(seed)
    sim.reset(start)
    collisions = 0
    t = time.process_time()
    steps = 0
    for _ in range(n):
        # Mostly forward, turning more after a bump: a crude wall-follower.
        a = Action.FORWARD if rng.random() < 0.7 else rng.choice([2, 3])
        obs = sim.step(a)
        steps += 1
        if obs.collided:
            collisions += 1
            for _ in range(rng.randrange(2, 8)):
                sim.step(Action.TURN_LEFT)
                steps += 1
    dt = time.process_time() - t
    return {"steps_per_s": steps / dt, "collision_rate": collisions / n}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--map", default="office_floor")
    ap.add_argument("--frames", type=int, default=500)
    ap.add_argument("--pybullet-frames", type=int, default=60)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    pinned = pin_one_core()
    m = load(args.map)
    sim = Simulator(m)
    poses = random_poses(sim, args.frames, args.seed)
    world = World(m)
    res: dict[str, Any] = {
        "map": m.source or args.map,
        "resolution": "320x240 RGB-D, HFOV 79",
        "cpu": platform.processor() or platform.machine(),
        "pinning": pinned,
        "levels": len(world.levels),
        "wall_segments": int(sum(len(g.segs) for g in world.levels.values())),
    }
    res["numpy_fps"], res["numpy_fps_wall"] = fps(Raycaster(world, Camera()).render, poses)
    res["numpy_fps_plain_floor"], _ = fps(Raycaster(world, floor_texture=False).render, poses)
    try:
        from haltnav_agent.executor.sim.pybullet_backend import PybulletRenderer

        t0 = time.perf_counter()
        pb = PybulletRenderer(world)
        res["pybullet_build_s"] = time.perf_counter() - t0
        res["pybullet_fps"], res["pybullet_fps_wall"] = fps(
            pb.render, poses[: args.pybullet_frames], warmup=5
        )
        pb.close()
    except DependencyMissing as exc:
        res["pybullet_fps"] = None
        res["pybullet_note"] = exc.message
    t0 = time.perf_counter()
    sim.geodesic.field(poses[0])
    res["geodesic_field_s"] = time.perf_counter() - t0
    res.update(steps_per_second(sim, poses[0], args.steps, args.seed))
    sim.close()
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        for k, v in res.items():
            print(f"{k:>24}: {v:.1f}" if isinstance(v, float) else f"{k:>24}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
