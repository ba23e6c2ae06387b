"""Where the simulator lets a robot stand: ``standing_point`` and ``stands_at``."""

from __future__ import annotations

from haltnav_agent.agent.compose import sim_world
from haltnav_agent.executor.sim.placing import standing_point, stands_at
from haltnav_agent.osmag.placement import free_point
from haltnav_agent.types import Pose
from tests.bench_support import write_building


def test_a_room_whose_clear_point_is_free_keeps_it(tmp_path) -> None:
    world = sim_world(write_building(tmp_path / "b.osm"))
    lab = world.map.areas["-12"]
    assert standing_point(world.simulator, lab) == free_point(lab)


def test_a_wall_the_outline_does_not_show_moves_the_point_off_it(tmp_path) -> None:
    world = sim_world(write_building(tmp_path / "b.osm"))
    sim, office = world.simulator, world.map.areas["-11"]
    # The outline's clear point is the column's centre: the reset refuses it.
    assert not stands_at(sim, office, *free_point(office))
    xy = standing_point(sim, office)
    assert xy is not None and stands_at(sim, office, *xy)
    sim.reset(Pose(xy[0], xy[1], office.level, 0.0))
    assert sim.world.area_at(xy[0], xy[1], office.level).id == "-11"


def test_an_area_too_small_to_stand_in_has_no_point(tmp_path) -> None:
    world = sim_world(write_building(tmp_path / "b.osm"))
    assert standing_point(world.simulator, world.map.areas["-14"]) is None
