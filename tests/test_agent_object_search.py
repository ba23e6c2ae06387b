"""Object goals without a model: straight to a known object, else room by room, then remembered."""

from __future__ import annotations

import math

from haltnav_agent.agent.object_search import find_object
from haltnav_agent.detect.sim import SimObjectDetector
from haltnav_agent.executor.executor import Executor
from haltnav_agent.executor.policies.builtin import BuiltinPolicy
from haltnav_agent.executor.sim.simulator import Simulator
from haltnav_agent.osmag.model import MapObject
from haltnav_agent.planning.planner import Planner
from haltnav_agent.types import Pose
from tests.sim_support import two_rooms

FRIDGE = MapObject("fridge", "B", 7.4, 3.0, None, "fridge", yaw=math.pi / 2)


def _run(planner: Planner, known: bool) -> tuple:
    m = two_rooms()
    if known:
        from dataclasses import replace

        m = replace(m, objects=(FRIDGE,))
    sim = Simulator(two_rooms(), width=64, height=48, objects=(FRIDGE,))
    det = SimObjectDetector((FRIDGE,), seed=0)
    ex = Executor(sim, BuiltinPolicy(seed=0))
    ex.reset(Pose(1.0, 1.0, None, 0.0))
    with sim:
        ep = find_object(m, planner, ex, det, "fridge")
    return ep, ep.distance_to((FRIDGE,))


def test_an_unmapped_object_is_searched_for_room_by_room_and_then_remembered() -> None:
    planner = Planner(two_rooms())
    ep, dist = _run(planner, known=False)
    assert ep.status == "found" and ep.stop_called and not ep.mapped
    assert ep.rooms_searched == ("A", "B")  # the robot's own room first, then the next
    assert ep.notes == ("not in office_1, trying X-COR-1",)
    assert dist is not None and dist <= 1.5
    (seen,) = planner.belief.entries()
    assert (seen.kind, seen.target, seen.evidence.source) == ("object_seen", "B|fridge", "detector")
    again, dist2 = _run(planner, known=False)  # the belief knows it now: no search
    assert again.mapped and again.rooms_searched == () and again.status == "found"


def test_a_mapped_object_takes_no_search() -> None:
    ep, dist = _run(Planner(two_rooms()), known=True)
    assert ep.status == "found" and ep.mapped and ep.rooms_searched == ()
    assert ep.search_steps == 0 and dist is not None and dist <= 1.0
