"""The physics engine on a bundled map: approaches, frames with and without obstacles, labels."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest

from haltnav_agent.errors import UserError
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.planning import Planner
from haltnav_agent.resources import bundled_map
from haltnav_agent.synth.bottlenecks import bottleneck_reason, find_approaches
from haltnav_agent.synth.physics import PhysicsConfig, run_physics
from haltnav_agent.synth.types import TrainingFrame

MAP = "home_apartment"


@pytest.fixture(scope="module")
def frames() -> list[TrainingFrame]:
    out: list[TrainingFrame] = []
    cfg = PhysicsConfig(frames=90, seed=1, distances=(0.8, 1.7, 3.0), width=160, height=120)
    summary = run_physics([MAP], out.append, cfg)
    assert summary.status == "complete" and summary.frames == len(out) == 90
    assert summary.approaches[MAP] > 0
    return out


def test_bottlenecks_are_narrow_or_change_area_kind() -> None:
    m = load_map(bundled_map(MAP))
    aps = find_approaches(m, Planner(m), MAP, np.random.default_rng(0), max_routes=30)
    assert aps
    for ap in aps:
        assert ap.reason == bottleneck_reason(m, ap.passage)
        assert ap.passage.width < 1.5 or ap.reason == "area_change"
        assert ap.snippet.target_passage == ap.passage.id
        assert ap.from_area.id in ap.passage.areas and ap.to_area.id in ap.passage.areas
        # The walked path ends at the passage it approaches.
        assert math.dist(ap.path[-1], ap.passage.midpoint) < 0.05
    assert len({(a.passage.id, a.from_area.id) for a in aps}) == len(aps)


def test_frames_come_clear_and_obstructed(frames: list[TrainingFrame]) -> None:
    labels = Counter(f.label for f in frames)
    assert labels["halt"] > 10 and labels["no_halt"] > 10
    assert {f.obstacle_kind for f in frames if f.label == "halt"} <= {
        "door",
        "box",
        "people",
        "wet_floor_sign",
    }
    assert all(f.obstacle_kind == "none" for f in frames if f.placement == "none")
    assert all(f.label == "halt" for f in frames if f.placement == "blocking")
    # A closed door always closes the way; hard negatives beside the way mostly do not.
    assert all(f.label == "halt" for f in frames if f.obstacle_kind == "door")
    aside = [f for f in frames if f.extra["variant"] == "aside"]
    assert aside and sum(f.label == "no_halt" for f in aside) >= 0.7 * len(aside)
    assert {f.extra["variant"] for f in frames} >= {"clear", "block", "aside"}
    for f in frames:
        assert f.rgb.shape == (120, 160, 3) and f.rgb.dtype == np.uint8
        assert f.depth is not None and f.depth.shape == (120, 160)
        assert f.source == "physics" and f.scene.startswith(f"{MAP}:")


def test_obstructed_frames_pair_with_clear_ones(frames: list[TrainingFrame]) -> None:
    by_id = {f.frame_id: f for f in frames}
    pairs = 0
    for f in frames:
        if f.placement == "blocking":
            clear = by_id.get(f.frame_id.rsplit("_", 1)[0] + "_clear")
            if clear is None:
                continue
            pairs += 1
            assert clear.pose == f.pose and clear.label == "no_halt"
            changed = np.any(clear.rgb != f.rgb, axis=2)
            assert changed.mean() >= 0.005
            assert f.depth is not None and clear.depth is not None
            # The obstacle stands in front of what was there: depth only gets nearer.
            assert np.all(f.depth[changed] <= clear.depth[changed] + 1e-3)
    assert pairs >= 5


def test_frames_carry_the_plan_context(frames: list[TrainingFrame]) -> None:
    m = load_map(bundled_map(MAP))
    for f in frames:
        ctx = f.context
        assert ctx.target_passage in m.passages
        assert ctx.route_areas and ctx.instruction
        assert ctx.from_area in ctx.route_areas and ctx.to_area in ctx.route_areas
        assert ctx.passage_segment == m.passages[ctx.target_passage].segment
        dist, bearing = f.passage_distance_bearing
        assert dist is not None and bearing is not None
        assert 0.5 < dist < 4.5 and abs(bearing) < math.radians(40)
        assert f.extra["distance_nominal_m"] in (0.8, 1.7, 3.0)


def test_same_seed_same_frames() -> None:
    cfg = PhysicsConfig(frames=12, seed=4, distances=(1.2, 2.5), width=96, height=72)
    a: list[TrainingFrame] = []
    b: list[TrainingFrame] = []
    run_physics([MAP], a.append, cfg)
    run_physics([MAP], b.append, cfg)
    assert [f.frame_id for f in a] == [f.frame_id for f in b]
    assert all(
        np.array_equal(x.rgb, y.rgb) and x.label == y.label for x, y in zip(a, b, strict=True)
    )


def test_bad_configs_are_named() -> None:
    with pytest.raises(UserError, match="unknown obstacle kinds"):
        run_physics([MAP], lambda f: None, PhysicsConfig(kinds=("piano",)))
    with pytest.raises(UserError, match="at least one map"):
        run_physics([], lambda f: None)
    with pytest.raises(UserError, match="neither a file nor a bundled map"):
        run_physics(["no_such_map"], lambda f: None)


def test_label_rule_follows_the_straight_way() -> None:
    from haltnav_agent.executor.sim.obstacles import BoxSpec
    from haltnav_agent.executor.sim.simulator import Simulator
    from haltnav_agent.synth.bottlenecks import inward_normal
    from haltnav_agent.synth.physics import _Scene
    from haltnav_agent.types import Pose

    m = load_map(bundled_map(MAP))
    aps = find_approaches(m, Planner(m), MAP, np.random.default_rng(0), max_routes=30)
    sc = _Scene(Simulator(m, width=64, height=48), 0.3, 0.25)
    ap = next(a for a in aps if sc.passable(a))
    (mx, my), (nx, ny) = ap.passage.midpoint, inward_normal(ap.passage, ap.from_area)
    yaw = math.atan2(-ny, -nx)
    pose = Pose(mx + 1.6 * nx, my + 1.6 * ny, ap.level, yaw)
    assert not sc.sim.world.collides(pose.x, pose.y, pose.level, 0.2)
    assert sc.passable(ap, pose)
    door = sc.sim.close_passage(ap.passage.id)
    assert not sc.passable(ap, pose) and not sc.passable(ap)
    sc.sim.remove_obstacle(door)
    across = sc.sim.add_obstacle(
        BoxSpec(mx + 0.9 * nx, my + 0.9 * ny, ap.level, (1.0, 0.4, 0.8), yaw + math.pi / 2)
    )
    assert not sc.passable(ap, pose)
    sc.sim.remove_obstacle(across)
    assert sc.passable(ap, pose)
