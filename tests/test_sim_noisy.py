"""The simulator seen through a world profile: estimate vs truth, re-localisation, walkers."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from haltnav_agent.executor.sim.noisy import NoisyBackend, route_passages
from haltnav_agent.executor.sim.placing import beside_passage
from haltnav_agent.executor.sim.profiles import (
    ActuationNoise,
    OdometryNoise,
    Profile,
    WorldEvents,
    get_profile,
    sample_motion,
)
from haltnav_agent.executor.sim.simulator import Simulator
from haltnav_agent.types import Action, Pose
from tests.sim_support import two_rooms

ODO = Profile("odo", odometry=OdometryNoise(0.01, 0.01, 0.01, 0.01, fix_sigma_m=0.05))


def _sim(**kw: object) -> Simulator:
    return Simulator(two_rooms(door=(1.0, 3.0)), width=48, height=36, **kw)  # type: ignore[arg-type]


def test_ideal_profile_changes_nothing() -> None:
    sim, ref = _sim(), _sim()
    nb = NoisyBackend(sim, "ideal", seed=0)
    a = nb.reset(Pose(1.0, 2.0, None, 0.0))
    b = ref.reset(Pose(1.0, 2.0, None, 0.0))
    for act in (Action.FORWARD, Action.TURN_LEFT, Action.FORWARD):
        a, b = nb.step(act), ref.step(act)
    assert a.pose == b.pose and np.array_equal(a.depth, b.depth)
    assert np.array_equal(a.rgb, b.rgb) and nb.true_trajectory[-1] == b.pose


def test_the_robot_is_told_its_estimate_and_the_metrics_get_the_truth() -> None:
    nb = NoisyBackend(_sim(), ODO, seed=1)
    nb.reset(Pose(0.8, 2.0, None, 0.0))
    for _ in range(8):
        obs = nb.step(Action.FORWARD)
        obs = nb.step(Action.TURN_LEFT)
        obs = nb.step(Action.TURN_RIGHT)
    truth = nb.true_pose
    assert obs.pose == nb.pose != truth  # the observation carries the drifting estimate
    assert nb.true_trajectory[-1] == truth and len(nb.true_trajectory) == 25
    assert math.hypot(obs.pose.x - truth.x, obs.pose.y - truth.y) > 1e-3
    assert nb.fixes == 0  # still in room A: nothing to re-localise against


def test_crossing_a_door_relocalises_to_the_residual_error() -> None:
    prof = replace(ODO, odometry=replace(ODO.odometry, alpha3=0.05))  # drifts fast
    nb = NoisyBackend(_sim(), prof, seed=2)
    nb.reset(Pose(1.0, 2.0, None, 0.0))
    errs = []
    for _ in range(16):  # 4 m east: through the door at x = 4
        obs = nb.step(Action.FORWARD)
        t = nb.true_pose
        errs.append(math.hypot(obs.pose.x - t.x, obs.pose.y - t.y))
    assert nb.fixes == 1
    crossed = next(i for i, p in enumerate(nb.true_trajectory) if p.x > 4.0) - 1
    assert errs[crossed] < 0.25 and max(errs[:crossed]) > errs[crossed]
    assert obs.info["area"] == "B"  # the estimate's area


def test_actuation_noise_moves_the_robot_off_the_commanded_step() -> None:
    prof = Profile("act", actuation=get_profile("harsh").actuation)
    nb = NoisyBackend(_sim(), prof, seed=3)
    nb.reset(Pose(1.0, 2.0, None, 0.0))
    nb.step(Action.FORWARD)
    t = nb.true_pose
    assert (t.x, t.y, t.yaw) != pytest.approx((1.25, 2.0, 0.0), abs=1e-4)
    assert nb.pose == t  # no odometry noise: the estimate is the truth


def test_a_noisy_step_into_a_wall_is_blocked_and_flagged() -> None:
    sim = _sim()
    sim.reset(Pose(0.3, 2.0, None, math.pi))
    motion = get_profile("realistic").actuation
    obs = sim.step(
        Action.FORWARD, motion=sample_motion(motion, 0.25, 0.0, np.random.default_rng(0))
    )
    assert obs.collided and obs.pose.x == pytest.approx(0.3)
    yaw0 = obs.pose.yaw
    turned = sim.step(
        Action.TURN_LEFT,
        motion=sample_motion(ActuationNoise(), 0.0, 0.26, np.random.default_rng(0)),
    )
    assert not turned.collided and turned.pose.yaw == pytest.approx(
        math.remainder(yaw0 + 0.26, 2 * math.pi)
    )


def test_walkers_walk_the_route_pause_in_doorways_and_give_way() -> None:
    m = two_rooms(door=(1.0, 3.0))
    sim = Simulator(m, width=48, height=36)
    events = WorldEvents(
        walking_people=1, walk_speed_m_s=1.0, step_seconds=0.5, doorway_pause_steps=3
    )
    nb = NoisyBackend(sim, Profile("walk", world=events), seed=4, route_passages=["P"])
    nb.reset(Pose(7.0, 2.0, None, math.pi))
    assert len(nb.walkers) == 1 and "walker-0" in sim.obstacles
    w = nb.walkers[0]
    assert (w.x, w.y) == pytest.approx((4.0, 2.0))  # the route's only doorway
    for _ in range(6):
        nb.step(Action.TURN_LEFT)
    # Standing in the doorway for 3 steps, then walking back to it (the only waypoint).
    assert all(math.hypot(w.x - 7.0, w.y - 2.0) > 0.5 for w in nb.walkers)
    nb.finish()
    assert "walker-0" not in sim.obstacles and not nb.walkers


def test_a_walker_never_steps_onto_the_robot() -> None:
    m = two_rooms(door=(1.0, 3.0))
    sim = Simulator(m, width=48, height=36)
    events = WorldEvents(
        walking_people=1, walk_speed_m_s=1.0, step_seconds=0.5, doorway_pause_steps=0
    )
    nb = NoisyBackend(sim, Profile("walk", world=events), seed=5, route_passages=["P"])
    nb.reset(Pose(4.7, 2.0, None, math.pi))
    nb.walkers[0].waypoints = [(6.0, 2.0)]  # straight through the robot
    for _ in range(5):
        nb.step(Action.TURN_LEFT)
        w = nb.walkers[0]
        assert math.hypot(w.x - 4.7, w.y - 2.0) > sim.robot_radius + 0.26


def test_a_walker_kept_waiting_by_a_robot_that_stands_still_steps_aside_and_walks_on() -> None:
    m = two_rooms(door=(1.0, 3.0))
    sim = Simulator(m, width=48, height=36)
    events = WorldEvents(
        walking_people=1, walk_speed_m_s=1.0, step_seconds=0.5, doorway_pause_steps=0
    )
    nb = NoisyBackend(sim, Profile("walk", world=events), seed=5, route_passages=["P"])
    nb.reset(Pose(6.0, 2.0, None, math.pi))  # the robot holds still in the east room
    w = nb.walkers[0]
    w.x, w.y, w.waypoints = 4.6, 2.0, [(7.5, 2.0)]  # its way runs through the robot
    seen = []
    for _ in range(8):
        nb.step(Action.STOP)
        seen.append((w.x, w.y))
        assert math.hypot(w.x - 6.0, w.y - 2.0) > sim.robot_radius + 0.26
    # It stepped off the robot's line and got past it instead of waiting for ever.
    assert max(abs(y - 2.0) for _, y in seen) > 0.5 and seen[-1][0] > 6.5


def test_a_walker_on_a_one_door_route_walks_through_the_door_not_stands_in_it() -> None:
    m = two_rooms(door=(1.0, 3.0))
    sim = Simulator(m, width=48, height=36)
    events = WorldEvents(
        walking_people=1, walk_speed_m_s=1.0, step_seconds=0.5, doorway_pause_steps=2
    )
    nb = NoisyBackend(sim, Profile("walk", world=events), seed=4, route_passages=["P"])
    nb.reset(Pose(1.0, 0.6, None, 0.0))
    w = nb.walkers[0]
    at_door = 0
    for _ in range(40):
        nb.step(Action.STOP)
        at_door += math.hypot(w.x - 4.0, w.y - 2.0) < 0.3
    # It spends a few pauses in the doorway, most of its time in the rooms on either side.
    assert at_door < 20
    centres = [m.areas[a].centroid for a in m.passages["P"].areas]
    assert w.waypoints and all(p in [*centres, (4.0, 2.0)] for p in w.waypoints)


def test_a_door_closes_when_the_robot_comes_near() -> None:
    sim = _sim()
    nb = NoisyBackend(sim, "ideal", seed=6)
    nb.reset(Pose(0.5, 2.0, None, 0.0))
    nb.close_passage_when_near("P", within_m=1.5)
    nb.step(Action.FORWARD)
    assert not sim.world.closed_passages()
    for _ in range(8):
        nb.step(Action.FORWARD)
    assert sim.world.closed_passages() == {"P"} and nb.closed_late == ["P"]


def test_a_box_beside_a_door_leaves_the_way_open() -> None:
    m = two_rooms(door=(1.0, 3.0))
    sim = Simulator(m, width=48, height=36)
    keeps = ((1.0, 2.0, None), (7.0, 2.0, None))
    before = sim.geodesic_distance(*keeps)
    oid = beside_passage(sim, m, "P", side=1.0, area="A", keeps=keeps)
    assert oid is not None and math.isfinite(sim.geodesic_distance(*keeps))
    box = sim.obstacles[oid]
    assert box.x == pytest.approx(3.2) and box.y == pytest.approx(3.05)  # 0.8 m into A, at a jamb
    assert sim.geodesic_distance(*keeps) - before < 1.5
    narrow = two_rooms(door=(1.8, 2.2))  # no room beside a 0.4 m door: the box is taken back
    s2 = Simulator(narrow, width=48, height=36)
    assert beside_passage(s2, narrow, "P", area="A", keeps=keeps) is None and not s2.obstacles


def test_route_passages_follow_the_route() -> None:
    assert route_passages(two_rooms(), ["A", "B"]) == ["P"]
    assert route_passages(two_rooms(), ["A"]) == []
