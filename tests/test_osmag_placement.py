"""Robot placement: points clear of an area's walls and start poses in them."""

from __future__ import annotations

import math

import pytest

from haltnav_agent.osmag.model import Area
from haltnav_agent.osmag.placement import clear_point, free_point

SQUARE = Area("a", None, None, "room", ((0, 0), (4, 0), (4, 4), (0, 4)), ())
# An L whose centroid (3.22, 3.22) lies outside it, in the notch.
ELL = Area("l", None, None, "room", ((0, 0), (10, 0), (10, 2), (2, 2), (2, 10), (0, 10)), ())


def test_clear_point_moves_off_walls() -> None:
    assert clear_point(SQUARE, 2.0, 2.0) == (2.0, 2.0)
    x, y = clear_point(SQUARE, 0.1, 2.0)
    assert x == pytest.approx(0.47, abs=0.03) and y == pytest.approx(2.0, abs=0.05)


def test_free_point_is_the_clear_point_nearest_the_centroid() -> None:
    assert free_point(SQUARE) == SQUARE.centroid
    cx, cy = ELL.centroid
    x, y = free_point(ELL)
    # Straight across from the centroid onto the vertical arm, 0.45 m (+2 cm) inside its wall.
    assert x == pytest.approx(2.0 - 0.47, abs=0.005) and y == pytest.approx(cy, abs=0.005)
    assert math.dist((x, y), (cx, cy)) < 1.7


def test_start_pose_faces_the_given_point() -> None:
    from haltnav_agent.osmag.model import OsmAGMap
    from haltnav_agent.osmag.placement import start_pose

    m = OsmAGMap(areas={"a": SQUARE}, passages={}, nodes={}, origin=(0.0, 0.0))
    assert start_pose(m, "a").yaw == 0.0
    pose = start_pose(m, "a", face=(2.0, 4.0))
    assert (pose.x, pose.y) == (2.0, 2.0) and pose.yaw == pytest.approx(math.pi / 2)
