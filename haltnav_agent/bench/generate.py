"""Builds task sets from any osmAG map: easy, medium and obstacle tasks, fixed by a seed.

Goals are the map's rooms (every leaf area that is not a corridor, stairs, an elevator or a
structure, and has a passage); where a room holds placed objects, the goal is one of them.
Tasks are *sampled* (a goal, then a start one door away for an easy task or anywhere in the
goal's connected part of the map for a medium one) and each sample is checked on its own, so the
work grows with the tasks asked for, not with the number of room pairs. A kept task starts and
ends where the simulator lets the robot stand, its goal is reachable in the simulator, and its
O obstacle (a door on the planned route) leaves a way that the simulator can drive.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from haltnav_agent.agent.compose import SimWorld, sim_world
from haltnav_agent.bench.instructions import instructions_for_route
from haltnav_agent.bench.tasks import BenchTask, ObstacleSpec, map_reference, save_tasks
from haltnav_agent.errors import NoRoute
from haltnav_agent.executor.sim.placing import standing_point, stands_at
from haltnav_agent.osmag.classify import is_door
from haltnav_agent.osmag.model import MapObject, OsmAGMap
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.osmag.text import area_kind
from haltnav_agent.planning.route import Route, RoutePlanner, detour_exists
from haltnav_agent.resources import bundled_map, bundled_maps

__all__ = [
    "ATTEMPTS_PER_TASK",
    "BUILTIN_SUITE_SIZES",
    "MapTasks",
    "TaskFile",
    "builtin_suite_path",
    "generate_real_suite",
    "generate_map_tasks",
    "generate_suite",
    "generate_tasks",
    "make_task_file",
    "real_suite_path",
]

# Tasks per real building in the built-in suite: few, as their episodes are long.
REAL_SUITE_PER_MAP = 4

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
# Samples drawn per task asked for, at most: what bounds the work on a map with few valid pairs.
ATTEMPTS_PER_TASK = 12
# Samples without an O variant passed over before one is kept: most tasks get an O setting.
_SKIP_WITHOUT_O = 2
# Doors of a route tried as the O obstacle (each try rebuilds the simulator's free grid).
_OBSTACLE_TRIES = 3
_NOT_GOALS = frozenset({"corridor", "stairs", "elevator", "structure"})
_NOT_STARTS = frozenset({"stairs", "elevator", "structure"})

XYL = tuple[float, float, str | None]


@dataclass(frozen=True)
class MapTasks:
    """The tasks generated for one map.

    Attributes:
        status: ``ok`` (as many as asked), ``short`` (fewer: the samples ran out) or ``none``.
        map: What the tasks record as their map.
        tasks: The tasks.
        asked: How many were asked for.
        attempts: Samples drawn.
        reason: Why there are fewer than asked (empty when ``ok``).
    """

    status: Literal["ok", "short", "none"]
    map: str
    tasks: tuple[BenchTask, ...]
    asked: int
    attempts: int
    reason: str = ""


def builtin_suite_path() -> Path:
    """Where the checked-in built-in suite lives (inside the package data)."""
    return Path(__file__).resolve().parent / "suites" / "builtin.jsonl"


def real_suite_path() -> Path:
    """The built-in suite's tasks on real buildings (their maps are found by file name)."""
    return builtin_suite_path().with_name("real.jsonl")


def _usable(m: OsmAGMap, excluded: frozenset[str]) -> list[str]:
    return [a.id for a in m.leaf_areas() if area_kind(a) not in excluded and m.passages_of(a.id)]


def _components(m: OsmAGMap, ids: Sequence[str]) -> dict[str, int]:
    """A connected-part number for every area, over the map's passages (breadth-first)."""
    part: dict[str, int] = {}
    for n, seed in enumerate(ids):
        if seed in part:
            continue
        part[seed] = n
        frontier = [seed]
        while frontier:
            nxt = []
            for a in frontier:
                for b in m.neighbours(a):
                    if b in m.areas and b not in part:
                        part[b] = n
                        nxt.append(b)
            frontier = nxt
    return part


def _physically_passable(world: SimWorld, obstacle: ObstacleSpec, start: XYL, goal: XYL) -> bool:
    """Whether the simulator still has a way with the obstacle in place (not only the planner).

    A box, a group of people or signs take more room than the doorway they stand in and can
    also block a neighbouring door, or stand where the robot starts; such tasks would have no
    O episode at all.
    """
    world.clear_obstacles()
    world.place_obstacle(obstacle.kind, obstacle.passage, area=obstacle.area)
    try:
        sim = world.simulator
        if sim.world.collides(start[0], start[1], start[2], sim.robot_radius):
            return False
        return bool(math.isfinite(sim.geodesic_distance(start, goal)))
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
    # Doors (not wide openings) on the route whose closing leaves a way, a few at most.
    doors = [p for p in passages if is_door(m.passage(p))]
    rng.shuffle(doors)
    for pid in doors[:_OBSTACLE_TRIES]:
        if detour_exists(planner, pid, start, goal):
            kind = rng.choice(OBSTACLE_KINDS)
            side = m.passage(pid).areas[0]
            spec = ObstacleSpec(kind=kind, passage=pid, area=None if kind == "door" else side)  # type: ignore[arg-type]
            if check is None or check(spec):
                return spec
    return None


def _goal_object(m: OsmAGMap, goal: str, rng: random.Random) -> str | None:
    objects = sorted(m.areas[goal].objects, key=lambda o: (len(m.object_index[o.casefold()]), o))
    if not objects:
        return None
    # The most distinctive object where one is unique on the map, else any of them.
    return objects[0] if len(m.object_index[objects[0].casefold()]) == 1 else rng.choice(objects)


def _object_point(
    objects: Sequence[MapObject], goal: str, name: str | None, near: tuple[float, float]
) -> XYL | None:
    """Where the goal object stands in the simulated world.

    The one in the goal area nearest the goal point: a room may hold two of a name.
    """
    same = [o for o in objects if name is not None and o.area == goal and o.name == name]
    if not same:
        return None
    o = min(same, key=lambda o: math.hypot(o.x - near[0], o.y - near[1]))
    return (round(o.x, 3), round(o.y, 3), o.level)


class _Sampler:
    """Draws (start, goal) samples on one map and turns the good ones into tasks."""

    def __init__(self, world: SimWorld, rng: random.Random, record_as: str) -> None:
        self.world, self.rng, self.record_as = world, rng, record_as
        m = world.map
        self.goals = _usable(m, _NOT_GOALS)
        starts = _usable(m, _NOT_STARTS)
        self.start_set = set(starts)
        part = _components(m, starts + self.goals)
        self.part_of = part
        self.by_part: dict[int, list[str]] = {}
        for s in starts:
            self.by_part.setdefault(part[s], []).append(s)
        self.tried: set[tuple[str, str]] = set()

    def draw(self, easy: bool) -> tuple[str, str] | None:
        m, rng = self.world.map, self.rng
        goal = rng.choice(self.goals)
        if easy:
            cands = [a for a in m.neighbours(goal) if a in self.start_set and a != goal]
        else:
            cands = self.by_part.get(self.part_of[goal], [])
        if not cands:
            return None
        start = rng.choice(cands)
        if start == goal or (start, goal) in self.tried:
            return None
        self.tried.add((start, goal))
        return start, goal

    def task(self, start: str, goal: str, route: Route) -> BenchTask | None:
        world, rng = self.world, self.rng
        m, sim = world.map, world.simulator
        world.clear()
        s_area, g_area = m.areas[start], m.areas[goal]
        s_xy = standing_point(sim, s_area)
        g_xy = standing_point(sim, g_area)
        if s_xy is None or g_xy is None:
            return None
        s_xyl: XYL = (s_xy[0], s_xy[1], s_area.level)
        g_xyl: XYL = (g_xy[0], g_xy[1], g_area.level)
        obj = _goal_object(m, goal, rng)
        obj_at = _object_point(sim.world.objects, goal, obj, g_xy)
        yaw = round(rng.uniform(-math.pi, math.pi), 3)

        def check(spec: ObstacleSpec) -> bool:
            return _physically_passable(world, spec, s_xyl, g_xyl)

        obstacle = _obstacle(world.planner, m, start, goal, route.passages, rng, check)
        # A way with the obstacle in place is a way without it; only O-less tasks need a check.
        if obstacle is None and not math.isfinite(sim.geodesic_distance(s_xyl, g_xyl)):
            return None
        # Rounding to the millimetre must not push the robot into a wall.
        sx, sy = round(s_xy[0], 3), round(s_xy[1], 3)
        if not stands_at(sim, s_area, sx, sy):
            sx, sy = s_xy
        instr = instructions_for_route(m, route.areas, route.passages, s_xy, obj)
        return BenchTask(
            task_id="",
            map=self.record_as,
            map_hash=m.content_hash,
            difficulty="easy" if len(route.passages) == 1 else "medium",
            start=(sx, sy, s_area.level, yaw),
            start_area=start,
            goal_area=goal,
            goal_object=obj,
            goal_object_point=obj_at,
            goal_point=(round(g_xy[0], 3), round(g_xy[1], 3), g_area.level),
            instructions=instr,
            obstacle=obstacle,
            route_areas=tuple(route.areas),
            route_cost_m=round(route.cost_m, 3),
        )


def generate_map_tasks(
    map_ref: str | Path | SimWorld,
    n: int,
    *,
    seed: int = 0,
    map_name: str | None = None,
) -> MapTasks:
    """``n`` tasks on one map: about a third easy (the goal one door away), the rest medium.

    Args:
        map_ref: A map file, a bundled map name, or a world over a loaded map.
        n: Tasks to emit.
        seed: Fixes the samples, objects, start headings and obstacles.
        map_name: What the tasks record as their map (the file's stem by default).
    """
    if isinstance(map_ref, SimWorld):
        world, stem = map_ref, map_name or "map"
    else:
        path = bundled_map(map_ref)
        world, stem = sim_world(load_map(path)), path.stem
    record_as = map_name or stem
    # The random stream follows the map file's name, not the path the tasks record.
    rng = random.Random(f"{seed}:{stem}")
    sampler = _Sampler(world, rng, record_as)
    if not sampler.goals:
        why = "the map has no room with a passage (only corridors, stairs, elevators or structures)"
        return MapTasks("none", record_as, (), n, 0, why)
    easy_quota = max(1, n // 3) if n > 0 else 0
    chosen: list[BenchTask] = []
    n_easy = attempts = easy_misses = skipped = 0
    budget = ATTEMPTS_PER_TASK * max(n, 0)
    while len(chosen) < n and attempts < budget:
        attempts += 1
        # Easy samples keep pace with the quota until it is met, or until they keep failing
        # (on some maps few rooms open onto another usable area): then medium tasks fill up.
        easy_open = n_easy < easy_quota and easy_misses < budget // 3
        want_easy = easy_open and n_easy * n <= easy_quota * len(chosen)
        medium_room = len(chosen) - n_easy < n - (easy_quota if easy_open else n_easy)
        if not want_easy and not medium_room:
            want_easy = easy_open
        pair = sampler.draw(want_easy)
        route = None
        if pair is not None:
            try:
                route = world.planner.route(*pair)
            except NoRoute:
                route = None
        if route is not None and not route.passages:
            route = None  # start and goal are one place (overlapping copies): no task
        is_easy = route is not None and len(route.passages) == 1
        fits = (is_easy and easy_open) or (not is_easy and not want_easy and medium_room)
        task = sampler.task(*pair, route) if pair is not None and route and fits else None
        if task is None:
            easy_misses += want_easy
            continue
        if task.obstacle is None and skipped < _SKIP_WITHOUT_O:
            skipped += 1
            continue
        skipped = 0
        n_easy += is_easy
        chosen.append(task)
    world.clear()
    prefix = Path(record_as).stem  # a recorded path names its tasks by the file's stem
    tasks = tuple(
        t.model_copy(update={"task_id": f"{prefix}-{i:03d}"}) for i, t in enumerate(chosen)
    )
    if len(tasks) >= n:
        return MapTasks("ok", record_as, tasks, n, attempts)
    reason = (
        f"{attempts} samples gave {len(tasks)} of {n} tasks: too few room pairs on this map "
        "have a route whose start and goal the simulator can stand the robot in"
    )
    return MapTasks("short" if tasks else "none", record_as, tasks, n, attempts, reason)


def generate_tasks(
    map_ref: str | Path, n: int, *, seed: int = 0, map_name: str | None = None
) -> list[BenchTask]:
    """The tasks of :func:`generate_map_tasks` (possibly fewer than ``n``) as a list."""
    return list(generate_map_tasks(map_ref, n, seed=seed, map_name=map_name).tasks)


@dataclass(frozen=True)
class TaskFile:
    """What ``bench-tasks`` made: a task file over several maps.

    Attributes:
        status: ``written``; ``partial`` (written, but some map gave no task at all); or
            ``none`` (no map gave a task, nothing was written).
        path: The task file.
        maps: Each map's result, in the order given.
    """

    status: Literal["written", "partial", "none"]
    path: Path
    maps: tuple[MapTasks, ...]

    @property
    def tasks(self) -> tuple[BenchTask, ...]:
        """Every task written."""
        return tuple(t for mt in self.maps for t in mt.tasks)


def make_task_file(
    maps: Sequence[str | Path], per_map: int, out: str | Path, *, seed: int = 0
) -> TaskFile:
    """Generate ``per_map`` tasks on each map and write them to ``out`` (JSON Lines).

    A map file is recorded by its path relative to ``out``'s folder (and its content hash),
    so that the task file and the map can move together; a bundled map by its name.

    Raises:
        UserError: A map is neither a file nor a bundled map.
        MapError: A map cannot be read.
        OutputError: ``out`` cannot be written.
    """
    results = []
    for ref in maps:
        path = bundled_map(ref)
        record_as = map_reference(path, out) if Path(ref).is_file() else path.stem
        results.append(generate_map_tasks(path, per_map, seed=seed, map_name=record_as))
    if not any(r.tasks for r in results):
        return TaskFile("none", Path(out), tuple(results))
    written = save_tasks((t for r in results for t in r.tasks), out)
    status: Literal["written", "partial"] = (
        "partial" if any(not r.tasks for r in results) else "written"
    )
    return TaskFile(status, written, tuple(results))


def generate_suite(sizes: dict[str, int] | None = None, *, seed: int = 0) -> list[BenchTask]:
    """The built-in suite: tasks over every bundled map in ``sizes`` (default sizes)."""
    sizes = sizes or BUILTIN_SUITE_SIZES
    known = {p.stem for p in bundled_maps()}
    tasks: list[BenchTask] = []
    for name, n in sizes.items():
        if name in known:
            tasks.extend(generate_tasks(name, n, seed=seed))
    return tasks


def generate_real_suite(
    maps: Sequence[str | Path], per_map: int = REAL_SUITE_PER_MAP, *, seed: int = 0
) -> list[BenchTask]:
    """The built-in suite's real-building tasks: ``per_map`` on each map file.

    Each is recorded by its file name: the maps are not shipped, and
    :mod:`haltnav_agent.bench.suite` finds them.
    """
    tasks: list[BenchTask] = []
    for ref in maps:
        path = bundled_map(ref)
        tasks.extend(generate_tasks(path, per_map, seed=seed, map_name=path.name))
    return tasks
