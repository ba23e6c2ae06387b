"""The compared methods, all built from the same parts, and how one episode of each runs.

- ``haltnav``: dispatcher + executor + full RVH monitor (collision window and visual scorer).
- ``haltnav_no_monitor``: the same without the monitor (the ablation that pushes into obstacles).
- ``haltnav_collision``: with the collision term only (bottom-up halting).
- ``map_free_oracle``: the local policy alone with the whole instruction and no osmAG: it is
  given the goal point (an oracle a VLN model does not have) but no rooms or doors to route
  through. Labelled as an oracle in every report.

Every method runs in a world profile (:mod:`haltnav_agent.executor.sim.profiles`): ``ideal`` is
the simulator as it is; any other puts a
:class:`~haltnav_agent.executor.sim.noisy.NoisyBackend` between the methods and the simulator,
so they see the estimate and noisy images while the metrics measure the true trajectory.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from haltnav_agent.bench.halt_causes import CauseTagger, Scene, false_by_cause
from haltnav_agent.bench.metrics import EpisodeTrace, score_episode
from haltnav_agent.bench.tasks import BenchTask, EpisodeSpec, ObstacleSpec
from haltnav_agent.errors import UserError
from haltnav_agent.executor.sim.placing import beside_passage, block_passage
from haltnav_agent.executor.sim.profiles import Profile, get_profile
from haltnav_agent.osmag.model import MapObject, OsmAGMap
from haltnav_agent.planning.budget import StepBudget
from haltnav_agent.protocols import LLMBackend
from haltnav_agent.types import Halt, Pose, Snippet, Target

if TYPE_CHECKING:
    from haltnav_agent.agent.navigator import Navigator

__all__ = [
    "METHODS",
    "MethodSpec",
    "Observe",
    "clear_obstacles",
    "dispatcher_stopped",
    "inject_obstacle",
    "run_episode_spec",
]


Observe = Callable[["Navigator", str], object]
"""Watches a benchmark episode: called with its navigator and episode key before it runs."""


@dataclass(frozen=True)
class MethodSpec:
    """How a method is assembled.

    Attributes:
        monitor: RVH preset (``full``, ``collision``, ``none``).
        map_free: Run the local policy alone toward the goal, without the dispatcher.
        description: For reports.
    """

    monitor: str
    map_free: bool
    description: str


METHODS: dict[str, MethodSpec] = {
    "haltnav": MethodSpec("full", False, "dispatcher + executor + full monitor"),
    "haltnav_no_monitor": MethodSpec("none", False, "dispatcher + executor, no monitor"),
    "haltnav_collision": MethodSpec("collision", False, "dispatcher + executor, collision only"),
    "map_free_oracle": MethodSpec(
        "none", True, "ORACLE: local policy alone, handed the goal point, no osmAG"
    ),
}


def dispatcher_stopped(status: str) -> bool:
    """Whether a dispatcher episode that ended with ``status`` counts as a STOP for the metrics.

    Only ``finish(success=true)`` (status ``succeeded``) is the VLN STOP, the claim "I am at
    the goal". A dispatcher that gives up (``failed``, ``no_route``) or runs out of a budget
    made no such claim, so SR (STOP-gated) is 0 even where the robot came to rest within the
    radius; OS still counts where it got to.
    """
    return status == "succeeded"


def inject_obstacle(sim: Any, m: OsmAGMap, obs: ObstacleSpec) -> None:
    """Put a task's O-setting obstacle into the simulator (see ``placing.block_passage``)."""
    block_passage(sim, m, obs.kind, obs.passage, area=obs.area)


def clear_obstacles(sim: Any) -> None:
    """Remove every injected obstacle (``SimWorld.clear_obstacles`` for a bare simulator)."""
    for oid in list(sim.obstacles):
        sim.remove_obstacle(oid)


def _episode_seed(spec: EpisodeSpec) -> int:
    """A seed per episode, stable across processes (``hash`` is salted per process)."""
    digest = hashlib.sha256(f"{spec.seed}/{spec.key}".encode()).digest()
    return int.from_bytes(digest[:8], "little")


def _place_clutter(
    sim: Any,
    m: OsmAGMap,
    t: BenchTask,
    rng: np.random.Generator,
    prof: Profile,
    start: Pose,
    goal: tuple[float, float, str | None],
) -> list[str]:
    """With the profile's chance, a passable box beside one door on the route (none: ideal)."""
    if prof.world.clutter_p <= 0.0 or rng.random() >= prof.world.clutter_p:
        return []
    from haltnav_agent.executor.sim.noisy import route_passages

    passages = route_passages(m, t.route_areas)
    order = [int(i) for i in rng.permutation(len(passages))]
    keeps = ((start.x, start.y, start.level), goal)
    for i in order:
        pid = passages[i]
        if m.passage(pid).width < 0.8:
            continue  # a narrow door has no room to spare: the box would block it
        side = 1.0 if rng.random() < 0.5 else -1.0
        area = m.passage(pid).areas[int(rng.integers(2))] if len(m.passage(pid).areas) > 1 else None
        oid = beside_passage(sim, m, pid, side=side, area=area, keeps=keeps)
        if oid is not None:
            return [oid]
    return []


def _recovery_cost(policy: Any) -> dict[str, int]:
    """Steps and re-scans a policy spent recovering (none for a policy without recovery)."""
    rec = getattr(policy, "recovery", None)
    steps, rescans = getattr(rec, "total_steps", 0), getattr(rec, "total_rescans", 0)
    return {"recovery_steps": int(steps), "rescans": int(rescans)}


def _blocked(spec: EpisodeSpec, t: BenchTask) -> str | None:
    return t.obstacle.passage if (spec.setting == "O" and t.obstacle is not None) else None


def _is_false(passage: str | None, blocked: str | None) -> bool:
    """A halt where the way was passable: every halt in B; in O, one before another passage.

    In O a halt on a leg to a point (no passage) may be the task's obstacle inside an area, so
    it is not counted false.
    """
    return blocked is None or passage not in (None, blocked)


def _false_causes(
    causes: Sequence[str], passages: Sequence[str | None], blocked: str | None
) -> list[str]:
    """The causes of the false halts only: the by-cause columns add up to the false halts."""
    return [c for c, pid in zip(causes, passages, strict=True) if _is_false(pid, blocked)]


def _false_halts(halts: list[Halt], spec: EpisodeSpec, t: BenchTask) -> int:
    """The false halts of an episode (:func:`_is_false`)."""
    blocked = _blocked(spec, t)
    return sum(1 for h in halts if _is_false(h.passage, blocked))


def _object_target(
    m: OsmAGMap, objects: Sequence[MapObject], t: BenchTask
) -> tuple[tuple[float, float, str | None] | None, float, tuple[float, float] | None]:
    """Where an object goal is reached: ``(stand point, gap to the object, object xy)``.

    See :func:`~haltnav_agent.agent.object_goal.object_reach`. ``(None, 0.0, None)`` for a
    room goal, or an object the world does not hold (in the goal area, for a task without the
    object's point).
    """
    from haltnav_agent.agent.object_goal import object_reach

    if t.goal_object is None:
        return None, 0.0, None
    # Suites made before tasks carried the object's point: the one in the goal area.
    near = t.goal_object_point or t.goal_point
    in_goal = (
        [o for o in objects if o.area == t.goal_area] if t.goal_object_point is None else objects
    )
    hit = object_reach(m, in_goal, t.goal_object, (near[0], near[1]))
    if hit is None:
        return None, 0.0, None
    reach, gap, o = hit
    return reach, gap, (o.x, o.y)


def _scene_of(backend: Any, sim: Any, clutter: list[str]) -> Callable[[], Scene]:
    """The true scene now: robot, walkers, clutter and the task's obstacles (doors left out)."""

    def scene() -> Scene:
        walkers = tuple((w.x, w.y) for w in getattr(backend, "walkers", ()))
        walker_ids = {w.obstacle_id for w in getattr(backend, "walkers", ())}
        pts: dict[str, tuple[float, float]] = {
            oid: (float(o.x), float(o.y))
            for oid, o in sim.obstacles.items()
            if hasattr(o, "x") and oid not in walker_ids
        }
        return Scene(
            robot=sim.pose, walkers=walkers,
            clutter=tuple(pts[o] for o in clutter if o in pts),
            obstacles=tuple(xy for o, xy in pts.items() if o not in clutter),
        )  # fmt: skip

    return scene


def run_episode_spec(
    spec: EpisodeSpec,
    *,
    llm: str | LLMBackend = "route",
    llm_options: Mapping[str, Any] | None = None,
    max_steps: int = 3000,
    keep_trajectory: bool = True,
    snippet_budget: StepBudget | None = None,
    scorer: str | None = None,
    scorer_options: Mapping[str, Any] | None = None,
    profile: str | Profile = "ideal",
    policy: str = "builtin",
    observe: Observe | None = None,
    hide_objects: bool = False,
    detector: str = "sim",
    detector_options: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Run one episode and score it; returns the episode record (JSON-ready).

    ``scorer`` (a registry name, with ``scorer_options``) replaces the full monitor's default
    visual scorer; methods whose monitor uses none ignore it. ``profile`` is the world profile
    (a name or a :class:`Profile`); ``policy`` the local policy by registry name or URL.
    ``observe`` is called with the navigator and the episode key before a dispatcher episode
    runs (map-free methods have no navigator and are not observed). ``hide_objects`` keeps the
    objects in the world but not in the dispatcher's map (it searches with ``detector``, a
    registry name with ``detector_options``). An object goal's SR, SPL, OS and NE are measured
    to the object (:func:`_object_target`), a room goal's to the task's goal point.
    """
    from haltnav_agent.agent.compose import build_llm, build_monitor, build_policy, shared_world
    from haltnav_agent.agent.navigator import Navigator, NavigatorConfig
    from haltnav_agent.executor.executor import Executor
    from haltnav_agent.registry import OBJECT_DETECTORS

    if spec.method not in METHODS:
        raise UserError(f"unknown method {spec.method!r}; choose from {', '.join(METHODS)}")
    method = METHODS[spec.method]
    world = shared_world(spec.task.map, hide_objects)
    m, sim, planner = world.map, world.simulator, world.planner
    world.clear()
    t = spec.task
    start = Pose(t.start[0], t.start[1], t.start[2], t.start[3])
    goal_xyl = (t.goal_point[0], t.goal_point[1], t.goal_point[2])
    # An object goal is reached at the floor in front of it, ``gap`` short of the object.
    reach_xyl, gap, object_xy = _object_target(world.full_map or m, sim.world.objects, t)
    prof = get_profile(profile)
    rng = np.random.default_rng(_episode_seed(spec))
    late_door: str | None = None
    if spec.setting == "O" and t.obstacle is not None:
        obs = t.obstacle
        if obs.kind == "door" and not prof.is_ideal and rng.random() < prof.world.late_door_p:
            late_door = sim.close_passage(obs.passage)
        else:
            world.place_obstacle(obs.kind, obs.passage, area=obs.area)
    clutter = _place_clutter(sim, m, t, rng, prof, start, goal_xyl)
    # L* is measured on the setting's own map: a door that closes later counts as closed.
    lstar = sim.geodesic_distance((start.x, start.y, start.level), reach_xyl or goal_xyl) + gap
    backend: Any = sim
    if not prof.is_ideal:
        from haltnav_agent.executor.sim.noisy import NoisyBackend, route_passages

        backend = NoisyBackend(
            sim, prof, seed=int(rng.integers(2**31)),
            route_passages=route_passages(m, t.route_areas),
        )  # fmt: skip
        if late_door is not None:
            sim.remove_obstacle(late_door)
            backend.close_passage_when_near(t.obstacle.passage if t.obstacle else "")
    local_policy = build_policy(policy, seed=spec.seed)
    began = time.perf_counter()
    counters: dict[str, Any]
    grounded_area: str | None = None
    if method.map_free:
        obs0 = backend.reset(start)
        ex = Executor(backend, local_policy, monitor=None)
        snippet = Snippet(
            instruction=spec.instruction,
            target=Target(*goal_xyl),
            from_area=t.start_area,
            to_area=t.goal_area,
            arrive_radius=1.0,
            max_steps=min(max_steps, 500),
        )
        res = ex.run(snippet, start_observation=obs0)
        poses = list(res.trajectory)
        # The executor ends the episode on arrival as a policy's STOP would; a STOP elsewhere
        # ("stopped") is a STOP too. Budgets and failures end without one.
        stop = res.stop_called or res.status in ("arrived", "stopped")
        counters = {
            "status": res.status, "steps": res.steps, "collisions": res.collisions, "halts": 0,
            "replans": 0, "invalidated": 0, "llm_calls": 0, "tokens": 0,
        }  # fmt: skip
        halts: list[Halt] = []
        causes: list[str] = []
        false_causes: list[str] = []
    else:
        cfg = NavigatorConfig(max_total_steps=max_steps)
        if snippet_budget is not None:
            cfg = replace(cfg, snippet_budget=snippet_budget)
        with_scorer = scorer if method.monitor == "full" else None
        monitor = build_monitor(method.monitor, scorer=with_scorer, scorer_options=scorer_options)
        finder = OBJECT_DETECTORS.build(
            detector,
            optional={"objects": sim.world.objects, "seed": _episode_seed(spec)},
            **dict(detector_options or {}),
        )
        blocked = _blocked(spec, t)
        tagger = None if monitor is None else CauseTagger(
            monitor, _scene_of(backend, sim, clutter),
            lambda pid: m.passages[pid].midpoint if pid in m.passages else None, blocked,
        )  # fmt: skip
        nav = Navigator(
            m, backend, local_policy, build_llm(llm, m, llm_options), tagger, planner=planner,
            config=cfg, detector=finder,
        )  # fmt: skip
        if observe is not None:
            observe(nav, spec.key)
        ep = nav.run(spec.instruction, start=start)
        poses = list(ep.trajectory)
        stop = dispatcher_stopped(ep.status)
        grounded_area = ep.goal_area
        counters = {
            "status": ep.status, "steps": ep.steps, "collisions": ep.collisions,
            "halts": ep.halts, "replans": ep.replans, "invalidated": len(ep.invalidated),
            "llm_calls": ep.llm_calls, "tokens": ep.tokens,
            "rooms_searched": None if ep.rooms_searched is None else len(ep.rooms_searched),
            "object_found": ep.object_found, "detections": ep.detections,
            "search_steps": ep.search_steps,
        }  # fmt: skip
        halts = [r.halt for r in ep.snippet_results if r.halt is not None]
        causes = list(tagger.causes) if tagger is not None else []
        if tagger is not None:
            false_causes = _false_causes(tagger.causes, tagger.passages, blocked)
    seconds = time.perf_counter() - began
    noisy: dict[str, Any] = {}
    if backend is not sim:
        # The metrics measure where the robot really went, on the setting's static map.
        poses = list(backend.true_trajectory)
        backend.finish()
        noisy = {"relocalisations": backend.fixes, "late_door_closed": bool(backend.closed_late)}
        if late_door is not None and not backend.closed_late and t.obstacle is not None:
            sim.close_passage(t.obstacle.passage)
    target = reach_xyl or goal_xyl
    dist = [sim.geodesic_distance((p.x, p.y, p.level), target) + gap for p in poses]
    trace = EpisodeTrace(
        positions=[(p.x, p.y) for p in poses],
        distances=dist,
        stop_called=stop,
        shortest_path_m=lstar,
        goal_xy=object_xy or (goal_xyl[0], goal_xyl[1]),
        counters=counters,
    )
    record: dict[str, Any] = {
        "key": spec.key, "method": spec.method, "task_id": t.task_id, "map": t.map,
        "difficulty": t.difficulty, "level": spec.level, "setting": spec.setting,
        "obstacle": t.obstacle.kind if (t.obstacle and spec.setting == "O") else None,
        "obstacle_passage": t.obstacle.passage if (t.obstacle and spec.setting == "O") else None,
        "goal_point": list(goal_xyl),
        "goal_object": t.goal_object if reach_xyl is not None else None,
        "hide_objects": hide_objects,
        "stop_called": stop, "seconds": round(seconds, 3), **score_episode(trace),
        # Whether the dispatcher's goal was the task's (None: a method that grounds nothing).
        "grounded_area": grounded_area,
        "grounded": None if method.map_free else grounded_area == t.goal_area,
        "profile": prof.label, "clutter": len(clutter),
        "halt_kinds": [h.halt_kind for h in halts],
        "false_halts": _false_halts(halts, spec, t),
        "halt_causes": causes,
        "false_halt_causes": false_by_cause(false_causes),
        **_recovery_cost(local_policy),
        **noisy,
    }  # fmt: skip
    if keep_trajectory:
        step = max(1, len(poses) // 200)
        record["trajectory"] = [
            [round(p.x, 2), round(p.y, 2), p.level] for p in poses[::step] + poses[-1:]
        ]
    return record
