"""The simulator's object detector: field of view, range, occlusion against depth, and noise."""

from __future__ import annotations

import math

import pytest

from haltnav_agent.detect.sim import SimObjectDetector
from haltnav_agent.executor.sim.simulator import Simulator
from haltnav_agent.osmag.model import MapObject
from haltnav_agent.protocols import ObjectDetector
from haltnav_agent.registry import OBJECT_DETECTORS
from haltnav_agent.types import Pose
from tests.sim_support import two_rooms

FRIDGE_A = MapObject("fridge", "A", 3.0, 2.0, None, "fridge")
FRIDGE_B = MapObject("fridge", "B", 6.5, 0.8, None, "fridge")


def _seen(obj: MapObject, pose: Pose, **noise: float) -> list:
    opts = {"miss_rate": 0.0, "far_miss_rate": 0.0, "false_positive_rate": 0.0} | noise
    det = SimObjectDetector((obj,), **opts)  # type: ignore[arg-type]
    with Simulator(two_rooms(), width=96, height=72, objects=(obj,)) as sim:
        obs = sim.reset(pose)
    return list(det.detect(obs, ["fridge"]).detections)


def test_an_object_in_view_is_detected_with_its_bearing_and_a_map_position() -> None:
    (d,) = _seen(FRIDGE_A, Pose(0.8, 2.0, None, 0.0))
    assert d.name == "fridge" and abs(d.bearing) < 0.05
    assert d.located and math.hypot(d.x - 3.0, d.y - 2.0) < 0.5  # its front face, 0.35 m short
    (left,) = _seen(FRIDGE_A, Pose(0.8, 2.0, None, -0.5))
    assert left.bearing == pytest.approx(0.5, abs=0.08)  # turned right: the fridge is to the left


def test_an_object_outside_the_field_of_view_or_range_is_not_detected() -> None:
    assert _seen(FRIDGE_A, Pose(0.8, 2.0, None, math.pi)) == []  # behind the camera
    assert _seen(FRIDGE_A, Pose(0.8, 2.0, None, 1.2)) == []  # 69 degrees off, outside 79 deg
    far = SimObjectDetector((FRIDGE_A,), max_range_m=1.5, miss_rate=0.0, false_positive_rate=0.0)
    with Simulator(two_rooms(), width=96, height=72, objects=(FRIDGE_A,)) as sim:
        assert far.detect(sim.reset(Pose(0.8, 2.0, None, 0.0)), ["fridge"]).detections == ()


def test_an_object_behind_a_wall_is_not_detected() -> None:
    # Facing it straight along y = 0.8, where the wall at x = 4 has no door (1.5 to 2.5 m).
    assert _seen(FRIDGE_B, Pose(1.0, 0.8, None, 0.0)) == []
    (d,) = _seen(FRIDGE_B, Pose(4.6, 0.8, None, 0.0))  # the same fridge from its own room
    assert math.hypot(d.x - 6.5, d.y - 0.8) < 0.5


def test_noise_misses_and_invents_detections_as_seeded() -> None:
    assert _seen(FRIDGE_A, Pose(0.8, 2.0, None, 0.0), miss_rate=1.0) == []
    fps = _seen(FRIDGE_B, Pose(1.0, 0.8, None, 0.0), false_positive_rate=1.0)
    assert len(fps) == 1 and 0.5 <= fps[0].confidence <= 0.8
    again = _seen(FRIDGE_B, Pose(1.0, 0.8, None, 0.0), false_positive_rate=1.0)
    assert again == fps


def test_the_sim_detector_is_registered_and_satisfies_the_protocol() -> None:
    det = OBJECT_DETECTORS.build("sim", objects=(FRIDGE_A,))
    assert isinstance(det, ObjectDetector)
