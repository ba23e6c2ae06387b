"""Measure object goals: "find the <object>" with the objects hidden (search) and mapped.

For every bundled map, ``--per-map`` objects are drawn (seeded) with a start room that does not
hold them. Each is run twice from the same start pose with the ``sim`` detector and its default
noise: once with ``hide_objects`` (the dispatcher's map knows no objects: the robot searches)
and once with the objects mapped (it should go straight there). Success is the paper's rule:
STOP within 3.0 m of the object. The oracle minimum of rooms searched is the position of the
first candidate room that holds the object.

``--via library`` (default) runs the model-free reference episode
(:func:`~haltnav_agent.agent.object_search.find_object`); ``--via dispatcher`` runs the same
tasks through the dispatcher (a Navigator with the route-following LLM, the full monitor and
the ``sim`` detector): the words "find the <object>" go to ``find_places``, ``set_goal`` takes
the rooms to search and each is searched with ``dispatch_snippet(mode="search")``. Success there
also needs the dispatcher's ``finish(success=true)``; its rooms searched are the rooms the
episode searched, and SPL's shortest path is the geodesic from the start to the nearest of the
object's reach points (the floor in front of it, plus the gap to it), as the benchmark measures.

Usage:
    PYTHONPATH=. python tools/measure_object_search.py [--per-map 5] [--seed 0]
        [--via library|dispatcher] [--maps NAME ...]
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import sys
import time
from typing import Any

from haltnav_agent.agent.compose import SimSession, build_sim_session, sim_world
from haltnav_agent.agent.loop import LoopConfig
from haltnav_agent.agent.navigator import NavigatorConfig
from haltnav_agent.agent.object_goal import distance_to_object, object_reach
from haltnav_agent.agent.object_search import SUCCESS_RADIUS_M, find_object, search_candidates
from haltnav_agent.detect.sim import SimObjectDetector
from haltnav_agent.executor.executor import Executor
from haltnav_agent.executor.policies.builtin import BuiltinPolicy
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.osmag.placement import start_pose
from haltnav_agent.resources import bundled_maps
from haltnav_agent.types import Pose


def _dispatcher(
    session: SimSession, name: str, start: Any, holders: set[str], order: list[str]
) -> dict[str, object]:
    """One "find the <name>" episode through the dispatcher."""
    session.planner.reset_belief()  # each setting starts knowing nothing found
    t0 = time.perf_counter()
    ep = session.navigator.run(f"find the {name}", start=start)
    objects = session.simulator.world.objects
    dist = distance_to_object(objects, name, ep.final_pose)
    searched = list(ep.rooms_searched or ())
    hit = next((i + 1 for i, a in enumerate(order) if a in holders), None)
    sim = session.simulator
    # The nearest of the object's copies (a map may hold several).
    reaches = [
        object_reach(session.map, objects, name, (o.x, o.y)) for o in objects if o.name == name
    ]
    here = (start.x, start.y, start.level)
    lstar = min(
        (sim.geodesic_distance(here, r[0]) + r[1] for r in reaches if r and r[2].name == name),
        default=0.0,
    )
    # The dispatcher's STOP is finish(success=true), as the benchmark counts it.
    ok = ep.success and dist is not None and dist <= SUCCESS_RADIUS_M
    return {
        "status": ep.status,
        "success": ok,
        "spl": (lstar / max(lstar, ep.path_length_m)) if ok and lstar > 0 else 0.0,
        "distance_to_object_m": None if dist is None else round(dist, 3),
        "rooms_searched": len(searched),
        "oracle_rooms": hit,
        "steps": ep.steps,
        "search_steps": ep.search_steps,
        "detections": ep.detections,
        "mapped": not searched,
        "llm_calls": ep.llm_calls,
        "seconds": round(time.perf_counter() - t0, 1),
    }


def _draws(
    full: OsmAGMap, names: list[str], per_map: int, rng: random.Random
) -> list[tuple[str, set[str], Pose]]:
    """Objects to find, each with the rooms holding it and a start in a room that does not."""
    out = []
    for name in rng.sample(names, min(per_map, len(names))):
        holders = {o.area for o in full.objects if o.name == name}
        rooms = [
            a.id
            for a in full.leaf_areas()
            if a.area_type == "room" and a.id not in holders and full.passages_of(a.id)
        ]
        out.append((name, holders, start_pose(full, rng.choice(rooms))))
    return out


def run_dispatcher(
    map_name: str, per_map: int, seed: int, width: int, height: int, max_iterations: int = 60
) -> list[dict[str, object]]:
    """The same draw of tasks as :func:`run`, through the dispatcher."""
    rng = random.Random(f"{seed}:{map_name}")
    opts = {"width": width, "height": height}
    config = NavigatorConfig(loop=LoopConfig(max_iterations=max_iterations))
    sessions = {
        setting: build_sim_session(
            map_name,
            hide_objects=setting == "hidden",
            seed=seed,
            sim_options=opts,
            config=config,
        )  # fmt: skip
        for setting in ("hidden", "mapped")
    }
    full = sessions["mapped"].map
    names = sorted({o.name for o in full.objects})
    rows = []
    for name, holders, start in _draws(full, names, per_map, rng):
        row: dict[str, object] = {"map": map_name, "object": name, "start": start.as_list()}
        for setting, session in sessions.items():
            order = search_candidates(session.map, session.planner, start, name)
            row[setting] = _dispatcher(session, name, start, holders, order)
            if setting == "mapped":
                row[setting]["oracle_rooms"] = 0  # type: ignore[index]
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


def run(map_name: str, per_map: int, seed: int, width: int, height: int) -> list[dict[str, object]]:
    rng = random.Random(f"{seed}:{map_name}")
    hidden = sim_world(map_name, hide_objects=True, width=width, height=height)
    full = hidden.full_map
    assert full is not None
    names = sorted({o.name for o in full.objects})
    rows = []
    for name, holders, start in _draws(full, names, per_map, rng):
        row: dict[str, object] = {"map": map_name, "object": name, "start": start.as_list()}
        for setting, world in (("hidden", hidden), ("mapped", None)):
            w = world or sim_world(map_name, width=width, height=height)
            w.clear()
            det = SimObjectDetector(w.simulator.world.objects, seed=seed)
            ex = Executor(w.simulator, BuiltinPolicy(seed=seed))
            ex.reset(start)
            order = search_candidates(w.map, w.planner, start, name)
            t0 = time.perf_counter()
            ep = find_object(w.map, w.planner, ex, det, name)
            dist = ep.distance_to(w.simulator.world.objects)
            oracle = next((i + 1 for i, a in enumerate(order) if a in holders), None)
            row[setting] = {
                "status": ep.status,
                "success": ep.stop_called and dist is not None and dist <= SUCCESS_RADIUS_M,
                "distance_to_object_m": None if dist is None else round(dist, 3),
                "rooms_searched": len(ep.rooms_searched),
                "oracle_rooms": oracle if setting == "hidden" else 0,
                "steps": ep.steps,
                "search_steps": ep.search_steps,
                "detections": ep.detections,
                "mapped": ep.mapped,
                "seconds": round(time.perf_counter() - t0, 1),
            }
            w.planner.belief.objects.clear()  # each setting starts knowing nothing found
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--per-map", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--width", type=int, default=160)
    ap.add_argument("--height", type=int, default=120)
    ap.add_argument("--maps", nargs="*", default=None)
    ap.add_argument("--via", choices=("library", "dispatcher"), default="library")
    ap.add_argument(
        "--max-iterations", type=int, default=60, help="The dispatcher's model calls (I_max)."
    )
    args = ap.parse_args(argv)
    maps = args.maps or [p.stem for p in bundled_maps()]
    rows = [
        r
        for m in maps
        for r in (
            run_dispatcher(m, args.per_map, args.seed, args.width, args.height, args.max_iterations)
            if args.via == "dispatcher"
            else run(m, args.per_map, args.seed, args.width, args.height)
        )
    ]
    for setting in ("hidden", "mapped"):
        res = [r[setting] for r in rows]
        ok = [x for x in res if x["success"]]  # type: ignore[index]
        print(
            f"{setting}: success {len(ok)}/{len(res)} = {len(ok) / max(len(res), 1):.1%}; "
            f"mean rooms searched {statistics.mean(x['rooms_searched'] for x in res):.2f}"  # type: ignore[index]
            + (
                f" (oracle {statistics.mean(x['oracle_rooms'] or 0 for x in res):.2f})"  # type: ignore[index]
                if setting == "hidden"
                else ""
            )
            + f"; mean steps {statistics.mean(x['steps'] for x in res):.0f}"  # type: ignore[index]
            + (
                f"; SPL {statistics.mean(x['spl'] for x in res):.3f}"  # type: ignore[index]
                if args.via == "dispatcher"
                else ""
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
