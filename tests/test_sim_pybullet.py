"""The pybullet renderer draws the same world as the numpy one."""

from __future__ import annotations

import builtins
import math
from typing import Any

import numpy as np
import pytest

from haltnav_agent.errors import DependencyMissing
from haltnav_agent.executor.sim.obstacles import BoxSpec, PeopleSpec
from haltnav_agent.executor.sim.raycast import Raycaster
from haltnav_agent.executor.sim.simulator import Simulator
from haltnav_agent.executor.sim.world import World
from haltnav_agent.osmag import load_map
from haltnav_agent.resources import bundled_map
from haltnav_agent.types import Pose
from tests.sim_support import rooms_of_each_kind, two_rooms

pytest.importorskip("pybullet")

from haltnav_agent.executor.sim.pybullet_backend import PybulletRenderer  # noqa: E402


def agree(a: np.ndarray, b: np.ndarray) -> float:
    both = (a > 0) & (b > 0)
    assert both.mean() > 0.9
    return float(np.median(np.abs(a[both] - b[both])))


@pytest.fixture
def office() -> World:
    return World(load_map(bundled_map("office_floor")))


def test_wall_view_depth_agrees_with_numpy() -> None:
    world = World(rooms_of_each_kind())
    pb = PybulletRenderer(world)
    try:
        for pose in (Pose(1.0, 2.0, None, 0.0), Pose(2.5, 1.2, None, 0.7)):
            a, b = Raycaster(world).render(pose), pb.render(pose)
            assert b.rgb.shape == (240, 320, 3) and b.rgb.dtype == np.uint8
            assert b.depth.dtype == np.float32
            assert agree(a.depth, b.depth) < 0.1
            # The centre pixel looks at the same wall.
            assert abs(float(b.depth[120, 160]) - float(a.depth[120, 160])) < 0.1
    finally:
        pb.close()


def test_doors_and_obstacles_follow_the_world(office: World) -> None:
    pb = PybulletRenderer(office)
    np_r = Raycaster(office)
    pose = Pose(13.5, 7.3, "3", -math.pi / 2)
    try:
        open_view = pb.render(pose)
        door = office.close_passage("-200047")
        office.add_obstacle(PeopleSpec(9.0, 6.9, count=3))
        office.add_obstacle(BoxSpec(5.0, 7.3))
        closed = pb.render(pose)
        assert abs(float(closed.depth[120, 160]) - 1.3) < 0.1
        assert agree(np_r.render(pose).depth, closed.depth) < 0.1
        assert float(open_view.depth[120, 160]) > 2.0
        office.remove_obstacle(door)
        assert abs(float(pb.render(pose).depth[120, 160]) - float(open_view.depth[120, 160])) < 1e-3
        side = Pose(1.0, 7.0, "3", 0.0)
        assert agree(np_r.render(side).depth, pb.render(side).depth) < 0.1
    finally:
        pb.close()
        pb.close()


def test_simulator_can_use_pybullet() -> None:
    with Simulator(two_rooms(), renderer="pybullet", width=80, height=60) as sim:
        obs = sim.reset(Pose(2.0, 2.0, None, 0.0))
        assert obs.rgb.shape == (60, 80, 3)
        assert sim.render(Pose(2.0, 2.0, None, 0.0)).renderer == "pybullet"


def test_missing_pybullet_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    real = builtins.__import__

    def fake(name: str, *args: Any, **kw: Any) -> Any:
        if name == "pybullet":
            raise ImportError("no pybullet")
        return real(name, *args, **kw)

    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(DependencyMissing, match=r"haltnav-agent\[pybullet\]"):
        PybulletRenderer(World(two_rooms()))


def test_pybullet_draws_map_objects() -> None:
    from haltnav_agent.osmag.model import MapObject

    fridge = MapObject("fridge", "A", 2.5, 2.0, None, "fridge")
    with Simulator(two_rooms(), renderer="pybullet", width=64, height=48, objects=(fridge,)) as sim:
        depth = sim.reset(Pose(0.8, 2.0, None, 0.0)).depth
    assert float(depth[24, 32]) == pytest.approx(1.35, abs=0.1)
