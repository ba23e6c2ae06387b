"""The built-in simulator as a Backend: actions, collisions, obstacles, levels, errors."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from haltnav_agent.errors import ExecutorError, UserError
from haltnav_agent.executor.sim.motion import _closest
from haltnav_agent.executor.sim.obstacles import BoxSpec, PeopleSpec
from haltnav_agent.executor.sim.simulator import Simulator
from haltnav_agent.protocols import Backend
from haltnav_agent.types import Action, ActionSpace, Observation, Pose
from tests.sim_support import two_levels, two_rooms


def drive(sim: Simulator, actions: list[int]) -> Observation:
    obs = None
    for a in actions:
        obs = sim.step(a)
    assert obs is not None
    return obs


def turn_around() -> list[int]:
    return [Action.TURN_LEFT] * 12


def test_is_a_backend_and_observes_rgbd() -> None:
    sim = Simulator(two_rooms(), width=64, height=48)
    assert isinstance(sim, Backend)
    obs = sim.reset(Pose(2.0, 2.0, None, 0.0))
    assert obs.rgb.shape == (48, 64, 3) and obs.rgb.dtype == np.uint8
    assert obs.depth.shape == (48, 64) and obs.depth.dtype == np.float32
    assert obs.step == 0 and not obs.collided and obs.info["area"] == "A"
    assert obs.hfov_deg == 79.0
    assert sim.step(Action.STOP).step == 1


def test_actions_move_and_turn_as_specified() -> None:
    sim = Simulator(two_rooms())
    sim.reset(Pose(1.0, 1.0, None, 0.0))
    assert sim.step(Action.STOP).pose == Pose(1.0, 1.0, None, 0.0)
    left = sim.step(Action.TURN_LEFT).pose
    assert left.yaw == pytest.approx(math.radians(15))
    fwd = sim.step(Action.FORWARD).pose
    assert (fwd.x, fwd.y) == pytest.approx(
        (1.0 + 0.25 * math.cos(left.yaw), 1.0 + 0.25 * math.sin(left.yaw))
    )
    right = sim.step(Action.TURN_RIGHT).pose
    assert right.yaw == pytest.approx(0.0)
    assert sim.step(np.int64(1)).pose.x == pytest.approx(fwd.x + 0.25)


def test_custom_action_space_sizes() -> None:
    sim = Simulator(two_rooms(), action_space=ActionSpace(forward_m=0.5, turn_deg=30.0))
    sim.reset(Pose(1.0, 1.0, None, 0.0))
    assert sim.step(Action.FORWARD).pose.x == pytest.approx(1.5)
    assert sim.step(Action.TURN_LEFT).pose.yaw == pytest.approx(math.radians(30))


def test_invalid_action_names_the_code_and_keeps_the_state() -> None:
    sim = Simulator(two_rooms())
    sim.reset(Pose(1.0, 1.0, None, 0.0))
    for bad in (7, -1, True, "1", 1.5):
        with pytest.raises(UserError, match=r"allowed codes are 0, 1, 2, 3"):
            sim.step(bad)  # type: ignore[arg-type]
    assert sim.pose == Pose(1.0, 1.0, None, 0.0)
    assert sim.step(Action.STOP).step == 1


def test_tilt_actions_are_refused_up_front() -> None:
    with pytest.raises(UserError, match=r"\[4, 5\]"):
        Simulator(two_rooms(), action_space=ActionSpace(allowed=(0, 1, 2, 3, 4, 5)))


def test_step_before_reset_and_bad_resets() -> None:
    sim = Simulator(two_rooms())
    with pytest.raises(ExecutorError, match="reset"):
        sim.step(Action.FORWARD)
    with pytest.raises(UserError, match="touches a wall"):
        sim.reset(Pose(3.9, 1.0, None, 0.0))
    with pytest.raises(UserError, match="not inside any area"):
        sim.reset(Pose(20.0, 1.0, None, 0.0))
    with pytest.raises(UserError, match="level"):
        sim.reset(Pose(1.0, 1.0, "9", 0.0))
    sim.add_obstacle(BoxSpec(1.0, 1.0))
    with pytest.raises(UserError, match="obstacle"):
        sim.reset(Pose(1.0, 1.0, None, 0.0))


def test_collision_stops_motion() -> None:
    sim = Simulator(two_rooms())
    sim.reset(Pose(3.0, 0.5, None, 0.0))
    obs = drive(sim, [Action.FORWARD] * 4)
    assert obs.collided and obs.info["move"] == "blocked"
    assert obs.pose.x == pytest.approx(3.75) and obs.pose.y == pytest.approx(0.5)


def test_sliding_follows_the_wall() -> None:
    sim = Simulator(two_rooms(), sliding=True)
    sim.reset(Pose(3.5, 0.5, None, math.radians(60)))
    obs = drive(sim, [Action.FORWARD] * 4)
    assert obs.pose.x <= 4.0 - 0.2 + 1e-9 and obs.collided
    assert obs.pose.y > 0.5 + 4 * 0.25 * math.sin(math.radians(60)) * 0.9
    stuck = Simulator(two_rooms())
    stuck.reset(Pose(3.5, 0.5, None, math.radians(60)))
    assert drive(stuck, [Action.FORWARD] * 4).pose.x < 3.8


def test_obstacles_block_and_unblock() -> None:
    sim = Simulator(two_rooms())
    box = sim.add_obstacle(BoxSpec(2.0, 1.0, size=(0.4, 0.4, 0.4)))
    assert set(sim.obstacles) == {box}
    sim.reset(Pose(1.0, 1.0, None, 0.0))
    obs = drive(sim, [Action.FORWARD] * 4)
    assert obs.collided and obs.pose.x < 1.6
    sim.remove_obstacle(box)
    obs = drive(sim, [Action.FORWARD] * 4)
    assert not obs.collided and obs.pose.x > 1.9


def test_closed_door_keeps_the_robot_in_its_room() -> None:
    sim = Simulator(two_rooms(), sliding=True)
    sim.reset(Pose(2.0, 2.0, None, 0.0))
    sim.close_passage("P")
    obs = drive(sim, [Action.FORWARD] * 20)
    assert obs.pose.x < 4.0 and obs.info["area"] == "A"
    assert sim.geodesic_distance(sim.pose, (6.0, 2.0)) == math.inf


def test_open_door_lets_the_robot_through() -> None:
    sim = Simulator(two_rooms())
    sim.reset(Pose(2.0, 2.0, None, 0.0))
    obs = drive(sim, [Action.FORWARD] * 12)
    assert not obs.collided and obs.info["area"] == "B"
    assert sim.geodesic_distance(obs.pose, (6.0, 2.0)) < 1.2


def test_people_block_the_corridor() -> None:
    sim = Simulator(two_rooms())
    sim.add_obstacle(PeopleSpec(6.0, 2.0, count=1))
    sim.reset(Pose(4.6, 2.0, None, 0.0))
    obs = drive(sim, [Action.FORWARD] * 6)
    assert obs.collided and obs.pose.x < 6.0 - 0.42


def test_stairs_pad_changes_level_on_entry() -> None:
    sim = Simulator(two_levels())
    obs = sim.reset(Pose(5.0, 2.0, "1", 0.0))
    levels = []
    for _ in range(7):
        obs = sim.step(Action.FORWARD)
        levels.append(obs.pose.level)
    # The pad round (7, 2) has radius 0.6: entered at x = 6.5.
    assert levels == ["1", "1", "1", "1", "1", "2", "2"]
    assert obs.info["level_changed"] is False and obs.info["area"] == "S2"
    # Leave the pad eastwards (x > 7.6) and step back in: down again.
    obs = drive(sim, [Action.FORWARD] * 4 + turn_around())
    assert obs.pose.level == "2" and obs.pose.x == pytest.approx(7.75)
    obs = sim.step(Action.FORWARD)
    assert obs.pose.level == "1" and obs.info["level_changed"] is True


def test_closed_door_on_the_stairs_pad_disables_it() -> None:
    sim = Simulator(two_levels())
    sim.close_passage("V")
    sim.reset(Pose(5.0, 2.0, "1", 0.0))
    obs = drive(sim, [Action.FORWARD] * 11)
    assert obs.pose.level == "1" and obs.pose.x == pytest.approx(7.75) and not obs.collided


def test_cross_level_boundary_passage_works_like_an_elevator() -> None:
    sim = Simulator(two_levels())
    sim.reset(Pose(2.0, 3.0, "2", math.pi / 2))
    obs = drive(sim, [Action.FORWARD] * 4)
    assert obs.pose.level == "1" and obs.info.get("via_passage") == "X"
    assert obs.info["area"] == "E1"
    # Out again on level 1: the ride continues to the lower hall.
    obs = drive(sim, turn_around() + [Action.FORWARD] * 6)
    assert obs.pose.level == "1" and obs.info["area"] == "H1"
    # In and out from the lower hall: up to the upper hall.
    obs = drive(sim, turn_around() + [Action.FORWARD] * 6)
    assert obs.pose.level == "1" and obs.info["area"] == "E1"
    obs = drive(sim, turn_around() + [Action.FORWARD] * 6)
    assert obs.pose.level == "2" and obs.info["area"] == "H2"


def test_turning_round_in_the_doorway_after_a_ride_up_does_not_ride_down() -> None:
    # Issue 13 item 2: on a real map the next door lay behind the elevator, the policy stepped
    # back over the cross-level passage and rode down again, forever.
    sim = Simulator(two_levels())
    sim.reset(Pose(2.0, 5.0, "1", -math.pi / 2))  # in the elevator on level 1
    obs = drive(sim, [Action.FORWARD] * 6)
    assert obs.pose.level == "2" and obs.info["area"] == "H2" and obs.pose.y == pytest.approx(3.5)
    obs = drive(sim, turn_around() + [Action.FORWARD] * 3)  # back over y = 4
    assert obs.pose.y == pytest.approx(4.25) and obs.pose.level == "2"
    obs = drive(sim, turn_around() + [Action.FORWARD] * 8)
    assert obs.pose.level == "2" and obs.info["area"] == "H2"
    # Farther from the passage than the elevator's far side: the ride is forgotten, and
    # walking in again rides down as the first time.
    obs = drive(sim, [Action.FORWARD] * 8)
    assert obs.pose.y < 1.0
    obs = drive(sim, turn_around() + [Action.FORWARD] * 15)
    assert obs.pose.level == "1" and obs.info["area"] == "E1"


def test_random_walk_never_enters_walls() -> None:
    sim = Simulator(two_rooms(), sliding=True, width=32, height=24)
    sim.add_obstacle(BoxSpec(6.0, 1.0))
    sim.reset(Pose(1.0, 1.0, None, 0.3))
    rng = random.Random(7)
    segs = sim.world.prims(None).collision.segs
    for _ in range(400):
        a = rng.choice([1, 1, 1, 2, 3])
        pose = sim.step(a).pose
        _, _, d = _closest((pose.x, pose.y), segs)
        assert d.min() > 0.2 - 1e-6
        assert sim.world.area_at(pose.x, pose.y, None) is not None


def test_render_any_pose_without_moving() -> None:
    sim = Simulator(two_rooms())
    sim.reset(Pose(1.0, 1.0, None, 0.0))
    frame = sim.render(Pose(6.0, 2.0, None, math.pi))
    assert frame.pose.level is None and frame.renderer == "numpy"
    assert frame.rgb.shape == (240, 320, 3)
    assert sim.pose == Pose(1.0, 1.0, None, 0.0)


def test_unknown_renderer_is_a_user_error() -> None:
    with pytest.raises(UserError, match="numpy, pybullet"):
        Simulator(two_rooms(), renderer="vulkan")


def test_objects_are_seen_in_the_depth_image_and_hidden_maps_keep_them_in_the_world() -> None:
    from haltnav_agent.agent.compose import sim_world
    from haltnav_agent.osmag.model import MapObject
    from haltnav_agent.types import Pose

    fridge = MapObject("fridge", "A", 2.5, 2.0, None, "fridge")
    with Simulator(two_rooms(), width=64, height=48, objects=(fridge,)) as sim:
        with_fridge = sim.reset(Pose(0.8, 2.0, None, 0.0)).depth
    with Simulator(two_rooms(), width=64, height=48, objects=()) as sim:
        empty = sim.reset(Pose(0.8, 2.0, None, 0.0)).depth
    mid = with_fridge.shape[0] // 2
    # The fridge's face is 1.35 m ahead; without it the view runs through the door to x = 8.
    assert float(with_fridge[mid, 32]) == pytest.approx(1.35, abs=0.1)
    assert float(empty[mid, 32]) == pytest.approx(7.2, abs=0.1)

    world = sim_world("home_apartment", hide_objects=True)
    assert world.map.objects == () and not world.map.object_index
    assert world.full_map is not None and world.full_map.objects
    assert len(world.simulator.world.object_shapes()) == len(world.full_map.objects)
    assert world.map.content_hash == world.full_map.content_hash
