"""Searching a room: look around, cover the floor, approach and STOP, or end "not found"."""

from __future__ import annotations

import math

from haltnav_agent.detect.sim import SimObjectDetector
from haltnav_agent.executor.executor import Executor
from haltnav_agent.executor.policies.builtin import BuiltinPolicy
from haltnav_agent.executor.search import search_area
from haltnav_agent.executor.sim.simulator import Simulator
from haltnav_agent.osmag.model import MapObject
from haltnav_agent.types import Pose
from tests.sim_support import make_map, rect

# An L-shaped room: the west leg hides what stands at the end of the south leg from its door.
L_ROOM = [(0, 0), (10, 0), (10, 2), (2, 2), (2, 8), (0, 8)]


def _world(
    objects: tuple[MapObject, ...], room: list[tuple[float, float]] = L_ROOM
) -> tuple[Simulator, Executor]:
    m = make_map(
        [("L", "hall", None, "room", room), ("B", "box", None, "room", rect(-4, 6, 0, 8))],
        [("P", "L", "B", ((0.0, 6.6), (0.0, 7.5)), None)],
    )
    sim = Simulator(m, width=96, height=72, objects=objects)
    ex = Executor(sim, BuiltinPolicy(seed=0))
    ex.reset(Pose(1.0, 7.0, None, -math.pi / 2))
    return sim, ex


def _quiet(objects: tuple[MapObject, ...], **kw: float) -> SimObjectDetector:
    opts = {"miss_rate": 0.0, "far_miss_rate": 0.0, "false_positive_rate": 0.0} | kw
    return SimObjectDetector(objects, **opts)  # type: ignore[arg-type]


def test_search_covers_the_room_finds_the_object_round_the_corner_and_stops_beside_it() -> None:
    fridge = MapObject("fridge", "L", 9.5, 1.0, None, "fridge", yaw=math.pi / 2)
    sim, ex = _world((fridge,))
    with sim:
        res = search_area(ex, _quiet((fridge,)), sim.world.map.areas["L"], "fridge")
    assert res.status == "found" and res.stop_called
    assert math.hypot(res.final_pose.x - 9.5, res.final_pose.y - 1.0) <= 1.0 + 0.45
    assert res.viewpoints_visited >= 2  # not visible from the start: it had to move on
    assert res.detection is not None and res.detections >= 1


def test_not_found_ends_cleanly_having_seen_the_whole_floor() -> None:
    sim, ex = _world(())
    with sim:
        res = search_area(ex, _quiet(()), sim.world.map.areas["L"], "fridge", max_steps=2000)
    assert res.status == "not_found" and not res.stop_called
    assert res.coverage == 1.0 and res.viewpoints_visited == res.viewpoints + 1
    assert "no fridge in hall" in res.message and "whole floor" in res.message
    assert res.steps == len(res.trajectory) - 1


def test_false_alarms_are_checked_and_dropped() -> None:
    sim, ex = _world((), [(0, 5), (3, 5), (3, 8), (0, 8)])
    with sim:
        noisy = _quiet((), false_positive_rate=0.1, seed=1)
        res = search_area(ex, noisy, sim.world.map.areas["L"], "fridge", max_steps=2000)
    assert res.status == "not_found"
    assert res.false_alarms and "false alarm" in res.message and res.coverage == 1.0
