"""Benchmark the built-in policy in the built-in simulator, and its arrive rate over room pairs.

Drives the baseline (planner route, snippets, no monitor, no LLM) between rooms of bundled maps
and reports:

- end-to-end simulator steps per second with the built-in policy (render + policy + motion),
- the policy's own time per step (``act``) and the simulator's (``step``), median and p95,
- the arrive rate, collisions and steps over the room pairs driven.

    python tools/bench_policy.py                         # office_floor, 20 sampled pairs
    python tools/bench_policy.py --maps all --pairs all  # every room pair of every bundled map
    python tools/bench_policy.py --json
    python tools/bench_policy.py --maps home_villa --pairs all --wrong-turn-p 0.1 --drift-deg 10

Rates are per second of CPU time (``time.process_time``, the process pinned to one core where the
OS allows), so other load on a shared machine distorts them less; wall-clock rates are printed
too. Nothing here is asserted by tests.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import random
import statistics
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from haltnav_agent.agent.compose import drive_route
from haltnav_agent.executor.policies.builtin import BuiltinPolicy, NoiseModel
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.resources import bundled_map, bundled_maps
from haltnav_agent.types import Observation, Pose, Snippet


@dataclass
class Timed:
    """Wall-clock samples of the policy's and the backend's calls."""

    act_s: list[float] = field(default_factory=list)
    step_s: list[float] = field(default_factory=list)
    act_cpu: float = 0.0
    step_cpu: float = 0.0


class TimedPolicy:
    def __init__(self, inner: BuiltinPolicy, t: Timed) -> None:
        self.inner, self.t = inner, t

    @property
    def last_reason(self) -> str:
        return self.inner.last_reason

    def reset(self, instruction: str) -> None:
        self.inner.reset(instruction)

    def act(self, observation: Observation, snippet: Snippet) -> Sequence[int]:
        t0, c0 = time.perf_counter(), time.process_time()
        out = self.inner.act(observation, snippet)
        self.t.act_s.append(time.perf_counter() - t0)
        self.t.act_cpu += time.process_time() - c0
        return out


class TimedBackend:
    def __init__(self, inner: Any, t: Timed) -> None:
        self.inner, self.t = inner, t

    @property
    def action_space(self) -> Any:
        return self.inner.action_space

    def reset(self, pose: Pose) -> Observation:
        out: Observation = self.inner.reset(pose)
        return out

    def step(self, action: int) -> Observation:
        t0, c0 = time.perf_counter(), time.process_time()
        out: Observation = self.inner.step(action)
        self.t.step_s.append(time.perf_counter() - t0)
        self.t.step_cpu += time.process_time() - c0
        return out


def room_pairs(m: OsmAGMap, pairs: str, seed: int) -> list[tuple[str, str]]:
    """Ordered pairs of connected rooms; ``all`` or a sample that still covers every room."""
    rooms = [a.id for a in m.leaf_areas() if a.area_type == "room" and m.passages_of(a.id)]
    every = [(a, b) for a, b in itertools.permutations(rooms, 2)]
    if pairs == "all":
        return every
    n = int(pairs)
    rng = random.Random(seed)
    rng.shuffle(every)
    # Every room appears as a start or a goal at least once, then fill up to n.
    chosen: list[tuple[str, str]] = []
    seen: set[str] = set()
    for a, b in every:
        if a not in seen or b not in seen:
            chosen.append((a, b))
            seen.update((a, b))
    for p in every:
        if len(chosen) >= n:
            break
        if p not in chosen:
            chosen.append(p)
    return chosen


def bench_map(name: str, pairs: str, seed: int, noise: NoiseModel | None = None) -> dict[str, Any]:
    from haltnav_agent.executor.sim import Simulator
    from haltnav_agent.planning import Planner

    m = load_map(bundled_map(name))
    planner = Planner(m)
    t = Timed()
    results = []
    wall = cpu = 0.0
    for a, b in room_pairs(m, pairs, seed):
        sim = TimedBackend(Simulator(m), t)
        t0, c0 = time.perf_counter(), time.process_time()
        r = drive_route(
            m,
            a,
            b,
            policy=TimedPolicy(BuiltinPolicy(noise=noise, seed=seed), t),
            backend=sim,
            planner=planner,
        )
        wall += time.perf_counter() - t0
        cpu += time.process_time() - c0
        results.append((a, b, r))
    steps = sum(r.steps for _, _, r in results)
    failures = [
        {"from": m.areas[a].label, "to": m.areas[b].label, "status": r.status, "msg": r.message}
        for a, b, r in results
        if r.status != "arrived" or r.collisions
    ]
    return {
        "map": name,
        "pairs": len(results),
        "arrived": sum(r.status == "arrived" for _, _, r in results),
        "arrived_without_collision": sum(
            r.status == "arrived" and r.collisions == 0 for _, _, r in results
        ),
        "collisions": sum(r.collisions for _, _, r in results),
        "steps": steps,
        "wall_s": round(wall, 2),
        "cpu_s": round(cpu, 2),
        "steps_per_cpu_s": round(steps / cpu, 1) if cpu else None,
        "steps_per_wall_s": round(steps / wall, 1) if wall else None,
        "policy_steps_per_cpu_s": round(len(t.act_s) / t.act_cpu, 1) if t.act_cpu else None,
        "policy_ms_median": _ms(statistics.median(t.act_s)) if t.act_s else None,
        "policy_ms_p95": _ms(_p95(t.act_s)) if t.act_s else None,
        "sim_steps_per_cpu_s": round(len(t.step_s) / t.step_cpu, 1) if t.step_cpu else None,
        "sim_ms_median": _ms(statistics.median(t.step_s)) if t.step_s else None,
        "failures": failures,
    }


def _ms(s: float) -> float:
    return round(s * 1000.0, 2)


def _p95(xs: list[float]) -> float:
    ys = sorted(xs)
    return ys[min(len(ys) - 1, int(0.95 * len(ys)))]


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", default="office_floor", help="comma-separated stems, or 'all'")
    ap.add_argument("--pairs", default="20", help="room pairs per map: a number or 'all'")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--wrong-turn-p", type=float, default=0.0, help="noise: wrong turns")
    ap.add_argument("--drift-deg", type=float, default=0.0, help="noise: passage belief drift")
    ap.add_argument("--early-stop-p", type=float, default=0.0, help="noise: early stops")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[-1]})
    names = [p.stem for p in bundled_maps()] if args.maps == "all" else args.maps.split(",")
    noise = NoiseModel(args.wrong_turn_p, args.drift_deg, args.early_stop_p)
    out = [bench_map(n, args.pairs, args.seed, noise) for n in names]
    if args.json:
        json.dump(out, sys.stdout, indent=2)
        print()
        return 0
    for r in out:
        rate = 100.0 * r["arrived"] / max(r["pairs"], 1)
        print(
            f"{r['map']:<20} pairs {r['pairs']:>4}  arrived {r['arrived']:>4} ({rate:5.1f}%)  "
            f"clean {r['arrived_without_collision']:>4}  "
            f"collisions {r['collisions']:>3}  steps {r['steps']:>6}\n"
            f"    end to end {r['steps_per_cpu_s']} steps/CPU-s ({r['steps_per_wall_s']} wall); "
            f"policy {r['policy_steps_per_cpu_s']} steps/CPU-s, {r['policy_ms_median']} ms median "
            f"(p95 {r['policy_ms_p95']}); sim {r['sim_steps_per_cpu_s']} steps/CPU-s"
        )
        for f in r["failures"][:10]:
            print(f"    {f['from']} -> {f['to']}: {f['status']}: {f['msg']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
