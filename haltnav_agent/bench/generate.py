"""Builds task sets from any osmAG map: easy, medium and obstacle tasks, fixed by a seed.

Every emitted task is checked: its goal is reachable in the B setting, its three instructions
ground to the goal area, and its O obstacle (a door on the shortest route) leaves a detour.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Sequence
from pathlib import Path

from haltnav_agent.agent.compose import SimWorld, sim_world
from haltnav_agent.bench.instructions import instructions_for_route
from haltnav_agent.bench.tasks import BenchTask, ObstacleSpec
from haltnav_agent.errors import NoRoute
from haltnav_agent.grounding import ground
from haltnav_agent.osmag.classify import is_door
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.osmag.placement import free_point
from haltnav_agent.osmag.text import area_kind
from haltnav_agent.planning.route import RoutePlanner, detour_exists
from haltnav_agent.resources import bundled_map, bundled_maps

__all__ = ["BUILTIN_SUITE_SIZES", "builtin_suite_path", "generate_suite", "generate_tasks"]

# Physical tasks per bundled map in the built-in suite (>= 150 in all).
BUILTIN_SUITE_SIZES: dict[str, int] = {
    "office_floor": 56,
    "home_villa": 36,
    "home_bungalow_l": 28,
    "home_townhouse": 20,
    "home_apartment": 16,
    "home_studio_loft": 6,
}
OBSTACLE_KINDS: tuple[str, ...] = ("door", "door", "box", "people", "wet_floor_sign")


def builtin_suite_path() -> Path:
    """Where the checked-in built-in suite lives (inside the package data)."""
    return Path(__file__).resolve().parent / "suites" / "builtin.jsonl"


def _rooms(m: OsmAGMap) -> list[str]:
    return [
        a.id for a in m.leaf_areas() if area_kind(a) == "room" and m.passages_of(a.id) and a.objects
    ]


def _physically_passable(
    world: SimWorld,
    obstacle: ObstacleSpec,
    start: tuple[float, float, str | None],
    goal: tuple[float, float, str | None],
) -> bool:
    """Whether the simulator still has a way with the obstacle in place (not only the planner).

    A box, a group of people or signs take more room than the doorway they stand in and can
    also block a neighbouring door; such tasks would have no detour at all.
    """
    world.clear_obstacles()
    world.place_obstacle(obstacle.kind, obstacle.passage, area=obstacle.area)
    try:
        return bool(math.isfinite(world.simulator.geodesic_distance(start, goal)))
    finally:
        world.clear_obstacles()


def _obstacle(
    planner: RoutePlanner,
    m: OsmAGMap,
    start: str,
    goal: str,
    passages: Sequence[str],
    rng: random.Random,
    check: Callable[[ObstacleSpec], bool] | None = None,
) -> ObstacleSpec | None:
    # Doors (not wide openings) on the route, nearest the goal first, whose closing leaves a way.
    doors = [p for p in passages if is_door(m.passage(p))]
    rng.shuffle(doors)
    for pid in doors:
        if detour_exists(planner, pid, start, goal):
            kind = rng.choice(OBSTACLE_KINDS)
            side = m.passage(pid).areas[0]
            spec = ObstacleSpec(kind=kind, passage=pid, area=None if kind == "door" else side)  # type: ignore[arg-type]
            if check is None or check(spec):
                return spec
    return None


def _grounded_area(m: OsmAGMap, text: str) -> str | None:
    place = ground(m, text).place
    return place.area_id if place is not None else None


def generate_tasks(
    map_ref: str | Path, n: int, *, seed: int = 0, map_name: str | None = None
) -> list[BenchTask]:
    """``n`` tasks on one map: about a third easy (adjacent room), the rest medium.

    Args:
        map_ref: A map file or bundled map name.
        n: Tasks to emit.
        seed: Fixes the choice of pairs, objects, start headings and obstacles.
        map_name: What the tasks record as their map (the bundled name by default).
    """
    path = bundled_map(map_ref)
    world = sim_world(load_map(path))
    m, planner = world.map, world.planner
    rng = random.Random(f"{seed}:{path.stem}")
    rooms = _rooms(m)
    pairs = [(a, b) for a in rooms for b in rooms if a != b]
    rng.shuffle(pairs)
    candidates: list[BenchTask] = []
    for start, goal in pairs:
        try:
            route = planner.route(start, goal)
        except NoRoute:
            continue
        area = m.areas[goal]
        objects = sorted(area.objects, key=lambda o: (len(m.object_index[o.casefold()]), o))
        obj = objects[0] if len(m.object_index[objects[0].casefold()]) == 1 else rng.choice(objects)
        sx, sy = free_point(m.areas[start])
        instr = instructions_for_route(m, route.areas, route.passages, (sx, sy), obj)
        if any(_grounded_area(m, text) != goal for text in instr.values()):
            continue  # an instruction that does not ground to the goal is no fair task
        gx, gy = free_point(area)
        yaw = round(rng.uniform(-math.pi, math.pi), 3)
        s_xyl = (sx, sy, m.areas[start].level)
        g_xyl = (gx, gy, area.level)

        def check(
            spec: ObstacleSpec,
            s_xyl: tuple[float, float, str | None] = s_xyl,
            g_xyl: tuple[float, float, str | None] = g_xyl,
        ) -> bool:
            return _physically_passable(world, spec, s_xyl, g_xyl)

        candidates.append(
            BenchTask(
                task_id="",
                map=map_name or path.stem,
                difficulty="easy" if len(route.passages) == 1 else "medium",
                start=(round(sx, 3), round(sy, 3), m.areas[start].level, yaw),
                start_area=start,
                goal_area=goal,
                goal_object=obj,
                goal_point=(round(gx, 3), round(gy, 3), area.level),
                instructions=instr,
                obstacle=_obstacle(planner, m, start, goal, route.passages, rng, check),
                route_areas=tuple(route.areas),
                route_cost_m=round(route.cost_m, 3),
            )
        )
    # About a third easy; tasks with an O variant first, then the others to fill up.
    easy_quota = max(1, n // 3)
    ranked = sorted(candidates, key=lambda t: t.obstacle is None)  # stable: keeps the shuffle
    easy = [t for t in ranked if t.difficulty == "easy"][:easy_quota]
    medium = [t for t in ranked if t.difficulty == "medium"][: n - len(easy)]
    chosen = sorted(easy + medium, key=candidates.index)
    prefix = map_name or path.stem
    return [t.model_copy(update={"task_id": f"{prefix}-{i:03d}"}) for i, t in enumerate(chosen)]


def generate_suite(sizes: dict[str, int] | None = None, *, seed: int = 0) -> list[BenchTask]:
    """The built-in suite: tasks over every bundled map in ``sizes`` (default sizes)."""
    sizes = sizes or BUILTIN_SUITE_SIZES
    known = {p.stem for p in bundled_maps()}
    tasks: list[BenchTask] = []
    for name, n in sizes.items():
        if name in known:
            tasks.extend(generate_tasks(name, n, seed=seed))
    return tasks
