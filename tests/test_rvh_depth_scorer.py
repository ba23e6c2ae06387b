"""DepthGeometryScorer on analytically rendered depth images, and on simulator frames."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest

from haltnav_agent.errors import UserError
from haltnav_agent.rvh.depth_scorer import DepthGeometryScorer
from haltnav_agent.rvh.geometry import CameraModel
from haltnav_agent.types import Pose, Snippet, Target

W, H, CAM_H = 320, 240, 0.88

# A vertical quad: ground segment (x0, y0) -> (x1, y1) in map metres, from z_lo to z_hi.
Quad = tuple[float, float, float, float, float, float]


def render_depth(pose: Pose, quads: list[Quad], hfov: float = 79.0) -> npt.NDArray[np.float32]:
    """Z-depth of a floor plane plus vertical quads seen by a level camera (ray casting)."""
    cam = CameraModel(W, H, hfov, CAM_H)
    sx, sy, _, _ = cam.rays()
    # Ray direction per unit z, in map coordinates: forward (1) and left (-sx) rotated by yaw.
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    dx = c * 1.0 - s * (-sx)
    dy = s * 1.0 + c * (-sx)
    depth = np.full((H, W), np.inf, dtype=np.float64)
    with np.errstate(divide="ignore"):
        floor = np.where(sy > 0, CAM_H / sy, np.inf)
    depth = np.minimum(depth, floor)
    for x0, y0, x1, y1, z_lo, z_hi in quads:
        ex, ey = x1 - x0, y1 - y0
        # Solve pose + z * (dx, dy) = (x0, y0) + u * (ex, ey).
        den = dx * (-ey) - dy * (-ex)
        with np.errstate(divide="ignore", invalid="ignore"):
            z = ((x0 - pose.x) * (-ey) - (y0 - pose.y) * (-ex)) / den
            u = (dx * (y0 - pose.y) - dy * (x0 - pose.x)) / den
        h = CAM_H - sy * z
        hit = (z > 0) & (u >= 0) & (u <= 1) & (h >= z_lo) & (h <= z_hi)
        depth = np.where(hit, np.minimum(depth, z), depth)
    depth[~np.isfinite(depth)] = 0.0
    return depth.astype(np.float32)


def wall_with_door(door_x: float, half_w: float, closed: bool) -> list[Quad]:
    """A wall along x = door_x with an opening of 2 * half_w around y = 0; far wall at +6 m."""
    quads: list[Quad] = [
        (door_x, -20.0, door_x, -half_w, 0.0, 2.8),
        (door_x, half_w, door_x, 20.0, 0.0, 2.8),
        (door_x + 6.0, -20.0, door_x + 6.0, 20.0, 0.0, 2.8),
    ]
    if closed:
        quads.append((door_x, -half_w, door_x, half_w, 0.0, 2.0))
    return quads


def box(cx: float, cy: float, side: float, height: float) -> list[Quad]:
    """The four faces of an axis-aligned box."""
    a = side / 2
    pts = [(cx - a, cy - a), (cx + a, cy - a), (cx + a, cy + a), (cx - a, cy + a)]
    return [(*pts[i], *pts[(i + 1) % 4], 0.0, height) for i in range(4)]


def door_snippet(door_x: float, half_w: float) -> Snippet:
    return Snippet(
        instruction="go through the door",
        target=Target(door_x + 0.6, 0.0),
        target_passage="p1",
        passage_segment=((door_x, -half_w), (door_x, half_w)),
    )


RGB = np.zeros((H, W, 3), dtype=np.uint8)


@pytest.mark.parametrize("dist", [1.0, 2.0, 3.5])
@pytest.mark.parametrize("yaw_deg", [-25.0, 0.0, 25.0])
def test_open_door_is_clear_and_closed_door_blocked(dist: float, yaw_deg: float) -> None:
    scorer = DepthGeometryScorer()
    # The robot looks at the door from `dist` metres, its heading `yaw_deg` off the door axis.
    pose = Pose(0.0, 0.0, yaw=math.radians(yaw_deg))
    snip = door_snippet(dist, 0.45)
    open_s = scorer.score(RGB, render_depth(pose, wall_with_door(dist, 0.45, False)), snip, pose)
    closed = scorer.score(RGB, render_depth(pose, wall_with_door(dist, 0.45, True)), snip, pose)
    assert open_s.status == "ok" and closed.status == "ok"
    assert open_s.score >= 0.5, open_s.explanation
    assert closed.score < 0.5, closed.explanation
    # Near the edge of the view part of the window is unseen and counts as free.
    assert closed.evidence["free_width_m"] <= closed.evidence["unseen_width_m"] + 0.05
    assert closed.evidence["nearest_obstacle_m"] == pytest.approx(dist, abs=0.1)
    assert "blocked" in closed.explanation and "free of 0.5 m needed" in closed.explanation


def test_approach_from_an_angle_off_the_door_normal() -> None:
    # Robot 2.5 m away, 30 degrees off the door's normal, facing the door midpoint.
    pose = Pose(-2.5 * math.cos(math.radians(30)), -2.5 * math.sin(math.radians(30)))
    pose = Pose(pose.x, pose.y, yaw=math.radians(30))
    snip = door_snippet(0.0, 0.45)
    scorer = DepthGeometryScorer()
    open_s = scorer.score(RGB, render_depth(pose, wall_with_door(0.0, 0.45, False)), snip, pose)
    closed = scorer.score(RGB, render_depth(pose, wall_with_door(0.0, 0.45, True)), snip, pose)
    assert open_s.score >= 0.5, open_s.explanation
    assert closed.score < 0.5, closed.explanation


def corridor_to(door_x: float, half: float) -> list[Quad]:
    """Side walls at y = +-half from x = 0.6 up to the door wall."""
    return [(0.6, -half, door_x, -half, 0.0, 2.6), (0.6, half, door_x, half, 0.0, 2.6)]


@pytest.mark.parametrize(("side", "height"), [(0.5, 0.5), (0.4, 1.7), (0.3, 0.6)])
def test_obstacle_in_the_corridor_blocks(side: float, height: float) -> None:
    # A 1 m corridor to the door: beside the obstacle less than the needed 0.45 m is left.
    pose = Pose(0.0, 0.0)
    snip = door_snippet(3.0, 0.45)
    quads = wall_with_door(3.0, 0.45, False) + corridor_to(3.0, 0.5) + box(1.8, 0.0, side, height)
    res = DepthGeometryScorer().score(RGB, render_depth(pose, quads), snip, pose)
    assert res.score < 0.5, res.explanation
    assert res.evidence["nearest_obstacle_m"] == pytest.approx(1.8 - side / 2, abs=0.1)
    assert res.explanation.startswith("blocked 1.")
    open_s = DepthGeometryScorer().score(
        RGB,
        render_depth(pose, wall_with_door(3.0, 0.45, False) + corridor_to(3.0, 0.5)),
        snip,
        pose,
    )
    assert open_s.score >= 0.5, open_s.explanation


def test_obstacle_the_robot_drives_round_does_not_block() -> None:
    # In an open room a box on the straight line to the door leaves a way round it: the robot
    # drives that way, so the passage is not blocked (a halt would invalidate an open door).
    pose = Pose(0.0, 0.0)
    snip = door_snippet(3.5, 0.45)
    quads = wall_with_door(3.5, 0.45, False) + box(1.5, 0.0, 0.5, 0.8)
    res = DepthGeometryScorer().score(RGB, render_depth(pose, quads), snip, pose)
    assert res.score >= 0.5, res.explanation
    assert res.evidence["way_m"] > 3.5 - 0.3
    # Closed, the door still blocks, though the box hides part of it.
    closed = wall_with_door(3.5, 0.45, True) + box(1.5, 0.0, 0.5, 0.8)
    assert DepthGeometryScorer().score(RGB, render_depth(pose, closed), snip, pose).score < 0.5


def test_wall_corner_between_robot_and_door_is_driven_round() -> None:
    # The real-map false halt: the robot drives up a corridor (walls x = -0.6 and x = 0.6, up to
    # y = 3) towards a door in the top wall of the room it opens into, left of the corridor's
    # end; the straight line to the door's midpoint grazes the corridor's left wall end, the way
    # the robot drives (up, then left) does not. A little further up it sees the closed door.
    quads: list[Quad] = [
        (-0.6, -5.0, -0.6, 3.0, 0.0, 2.6),
        (0.6, -5.0, 0.6, 3.0, 0.0, 2.6),
        (-6.0, 3.0, -0.6, 3.0, 0.0, 2.6),  # the room's bottom wall, left of the corridor
        (0.6, 3.0, 6.0, 3.0, 0.0, 2.6),
        (-6.0, 5.0, -2.3, 5.0, 0.0, 2.6),  # the room's top wall, with the door at x -2.3..-1.4
        (-1.4, 5.0, 6.0, 5.0, 0.0, 2.6),
        (-6.0, 9.0, 6.0, 9.0, 0.0, 2.6),  # far wall beyond the door
    ]
    door: Quad = (-2.3, 5.0, -1.4, 5.0, 0.0, 2.0)
    snip = Snippet(
        instruction="through the door",
        target=Target(-1.85, 5.6),
        target_passage="top",
        passage_segment=((-2.3, 5.0), (-1.4, 5.0)),
    )
    scorer = DepthGeometryScorer()
    for y in (2.3, 2.7):
        pose = Pose(-0.1, y, yaw=math.atan2(5.0 - y, -1.85 + 0.1))
        open_s = scorer.score(RGB, render_depth(pose, quads), snip, pose)
        assert open_s.score >= 0.5, open_s.explanation
    closed = scorer.score(RGB, render_depth(pose, [*quads, door]), snip, pose)
    assert closed.score < 0.5, closed.explanation


def test_door_hidden_behind_a_wall_is_not_judged_blocked() -> None:
    # A wall stub 1.4 m wide stands 1.5 m before the door and hides it: the robot will drive
    # round the stub, and nothing it sees says the door is blocked.
    pose = Pose(0.0, 0.0)
    snip = door_snippet(3.5, 0.45)
    stub: Quad = (2.0, -0.9, 2.0, 0.5, 0.0, 2.6)
    for closed in (False, True):
        quads = [*wall_with_door(3.5, 0.45, closed), stub]
        res = DepthGeometryScorer().score(RGB, render_depth(pose, quads), snip, pose)
        assert res.score >= 0.5, res.explanation


def test_obstacle_beside_the_corridor_or_behind_the_robot_does_not_block() -> None:
    pose = Pose(0.0, 0.0)
    snip = door_snippet(3.0, 0.45)
    quads = wall_with_door(3.0, 0.45, False) + box(1.5, 1.4, 0.5, 0.8) + box(-1.5, 0.0, 0.5, 0.8)
    res = DepthGeometryScorer().score(RGB, render_depth(pose, quads), snip, pose)
    assert res.score >= 0.5, res.explanation


def test_obstacle_beyond_the_open_door_is_ignored() -> None:
    pose = Pose(0.0, 0.0)
    snip = door_snippet(2.0, 0.45)
    quads = wall_with_door(2.0, 0.45, False) + box(3.5, 0.0, 0.5, 0.8)
    res = DepthGeometryScorer().score(RGB, render_depth(pose, quads), snip, pose)
    assert res.score >= 0.5, res.explanation


def test_narrow_opening_blocks_a_wide_robot() -> None:
    pose = Pose(0.0, 0.0)
    snip = door_snippet(2.0, 0.45)
    depth = render_depth(pose, wall_with_door(2.0, 0.45, False))
    assert DepthGeometryScorer(robot_width_m=0.5).score(RGB, depth, snip, pose).score >= 0.5
    assert DepthGeometryScorer(robot_width_m=1.0).score(RGB, depth, snip, pose).score < 0.5


def test_range_depth_is_converted() -> None:
    pose = Pose(0.0, 0.0)
    snip = door_snippet(2.0, 0.45)
    z = render_depth(pose, wall_with_door(2.0, 0.45, True))
    sx, sy, _, _ = CameraModel(W, H).rays()
    rng = (z * np.sqrt(1 + sx * sx + sy * sy)).astype(np.float32)
    a = DepthGeometryScorer().score(RGB, z, snip, pose)
    b = DepthGeometryScorer(depth_kind="range").score(RGB, rng, snip, pose)
    assert a.evidence["nearest_obstacle_m"] == pytest.approx(b.evidence["nearest_obstacle_m"])
    assert a.score == pytest.approx(b.score)


def test_unavailable_without_depth_or_when_passage_behind() -> None:
    scorer = DepthGeometryScorer()
    snip = door_snippet(2.0, 0.45)
    no_depth = scorer.score(RGB, None, snip, Pose(0.0, 0.0))
    assert no_depth.status == "unavailable" and no_depth.score == 0.5
    behind = scorer.score(RGB, np.zeros((H, W), np.float32), snip, Pose(0.0, 0.0, yaw=math.pi))
    assert behind.status == "unavailable"


@pytest.mark.parametrize("robot_y", [0.0, -1.2])
def test_no_verdict_from_behind_the_passage_line(robot_y: float) -> None:
    # A door at x = 0 leads east into a 2 m box whose back wall is at x = 2; the robot stands in
    # the room east of the box (x = 3.5), facing the box's back wall and the door behind it,
    # in the door's span or beside it. It cannot see the door from there: no verdict, not
    # "blocked". From the side the leg enters by, the same scorer still judges a closed door.
    scorer = DepthGeometryScorer()
    snip = door_snippet(0.0, 0.5)
    lift = [(0.0, -1.0, 2.0, -1.0, 0.0, 2.8), (2.0, -1.0, 2.0, 1.0, 0.0, 2.8)]
    lift += [(2.0, 1.0, 0.0, 1.0, 0.0, 2.8), (0.0, 0.5, 0.0, 1.0, 0.0, 2.8)]
    lift += [(0.0, -1.0, 0.0, -0.5, 0.0, 2.8)]
    pose = Pose(3.5, robot_y, yaw=math.pi)
    res = scorer.score(RGB, render_depth(pose, lift), snip, pose)
    assert res.status == "unavailable" and res.score == 0.5, res.explanation
    assert res.evidence["unavailable"] == "behind_passage"
    closed = [*lift, (0.0, -0.5, 0.0, 0.5, 0.0, 2.0)]
    front = Pose(-2.0, 0.0)
    judged = scorer.score(RGB, render_depth(front, closed), snip, front)
    assert judged.status == "ok" and judged.score < 0.5, judged.explanation


def test_nan_and_zero_depth_count_as_free() -> None:
    depth = np.zeros((H, W), np.float32)
    depth[:, ::3] = np.nan
    res = DepthGeometryScorer().score(RGB, depth, door_snippet(2.0, 0.45), Pose(0.0, 0.0))
    assert res.status == "ok" and res.score == 1.0


def test_target_leg_without_passage() -> None:
    pose = Pose(0.0, 0.0)
    snip = Snippet(instruction="go to the fridge", target=Target(3.0, 0.0))
    # The fridge (goal object) just behind the target point must not count; a box on the way does.
    goal_obj = box(3.4, 0.0, 0.6, 1.8)
    free = DepthGeometryScorer().score(RGB, render_depth(pose, goal_obj), snip, pose)
    blocked = DepthGeometryScorer().score(
        RGB, render_depth(pose, goal_obj + box(1.5, 0.0, 0.5, 0.5)), snip, pose
    )
    assert free.score >= 0.5 and blocked.score < 0.5


def test_bad_arguments_are_named() -> None:
    with pytest.raises(UserError, match="robot_width_m"):
        DepthGeometryScorer(robot_width_m=0.0)
    with pytest.raises(UserError, match="depth_kind"):
        DepthGeometryScorer(depth_kind="disparity")  # type: ignore[arg-type]


# ---- on simulator frames ------------------------------------------------------------------------


def test_precision_and_recall_on_labelled_simulator_frames() -> None:
    from haltnav_agent.executor.sim.obstacles import obstacle_from_dict
    from haltnav_agent.executor.sim.simulator import Simulator
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.resources import bundled_map
    from haltnav_agent.rvh.evaluation import evaluate_scorer
    from haltnav_agent.synth.frameset import FrameSetSpec, generate_frames

    spec = FrameSetSpec(maps=("home_apartment", "office_floor"), n_frames=40, seed=3)
    frames = list(generate_frames(spec))
    assert len(frames) == 40
    blocked = sum(f.label.blocked for f in frames)
    assert 15 <= blocked <= 25  # both classes well represented
    assert {f.label.category for f in frames} >= {"closed_door", "box", "people", "clear"}
    scorer = DepthGeometryScorer()
    report = evaluate_scorer(scorer, frames, threshold=0.5)
    assert report.n == 40 and report.not_ok == 0
    # The frame set labels an obstacle on the straight line to the passage blocked; the scorer
    # judges the way the robot drives, so the truth for those is the simulator's own geodesic:
    # blocked when the obstacle lengthens the robot's shortest path by more than the detour.
    sims: dict[str, Simulator] = {}
    agree = truly_blocked = caught = 0
    for f in frames:
        lb = f.label
        truth = lb.blocked
        if lb.obstacle is not None and lb.obstacle.get("placement") == "on_the_way":
            sim = sims.setdefault(lb.map, Simulator(load_map(bundled_map(lb.map))))
            start, goal = (lb.pose[0], lb.pose[1], lb.pose[2]), tuple(lb.target)
            before = sim.geodesic_distance(start, goal)
            oid = sim.add_obstacle(
                obstacle_from_dict({k: v for k, v in lb.obstacle.items() if k != "placement"})
            )
            truth = not sim.geodesic_distance(start, goal) <= before + scorer.detour_m
            sim.remove_obstacle(oid)
        x, y, level, yaw = lb.pose
        snip = Snippet(lb.instruction, Target(*lb.target), lb.passage, lb.passage_segment)
        said = scorer.score(f.rgb, f.depth, snip, Pose(x, y, level, yaw)).score < 0.5
        agree += said == truth
        truly_blocked += truth
        caught += truth and said
    assert truly_blocked >= 5  # the closed doors at least
    assert caught / truly_blocked >= 0.95
    assert agree / len(frames) >= 0.95


@pytest.mark.parametrize(("along", "off"), [(3.0, 0.9), (2.0, 0.5), (1.0, 0.9), (0.5, 0.5)])
def test_door_in_the_side_wall_of_a_corridor(along: float, off: float) -> None:
    # A 1.8 m corridor along x (walls y = 0 and y = 1.8) with a 0.9 m door in the y = 0 wall at
    # x = 0; the robot drives along the corridor, `off` metres from that wall, and looks at the
    # door from up to 81 degrees off its normal: the straight line to the midpoint would graze
    # the wall, so the scorer checks the way as the robot drives it (line up, then turn in).
    quads: list[Quad] = [
        (-20.0, 0.0, -0.45, 0.0, 0.0, 2.6),
        (0.45, 0.0, 20.0, 0.0, 0.0, 2.6),
        (-20.0, 1.8, 20.0, 1.8, 0.0, 2.6),
        (-20.0, -4.0, 20.0, -4.0, 0.0, 2.6),  # the far wall of the room behind the door
    ]
    door: Quad = (-0.45, 0.0, 0.45, 0.0, 0.0, 2.0)
    pose = Pose(along, off, yaw=math.atan2(-off, -along))
    snip = Snippet(
        instruction="turn into the room",
        target=Target(0.0, -0.6),
        target_passage="side",
        passage_segment=((-0.45, 0.0), (0.45, 0.0)),
    )
    scorer = DepthGeometryScorer()
    open_s = scorer.score(RGB, render_depth(pose, quads), snip, pose)
    closed = scorer.score(RGB, render_depth(pose, [*quads, door]), snip, pose)
    assert open_s.score >= 0.5, open_s.explanation
    assert closed.score < 0.5, closed.explanation
    if math.degrees(math.atan2(along, off)) > 50:
        # The way found is about as long as the robot drives it (the grid's octagonal metric).
        assert open_s.evidence["way_m"] >= math.hypot(along, off) - 0.2


def test_a_door_seen_along_its_wall_gets_no_verdict_open_or_shut() -> None:
    # fixid's F1-24: the robot 0.38 m off the corridor wall saw the 0.8 m door 3.5 m ahead in
    # five image columns and called it "blocked 2.9 m ahead, 0.0 m free" while it stood open
    # (the only door of the goal room: the episode ended no_route). This clean corridor is
    # judged right even so; below three sampled columns (jamb, gap, jamb) no verdict.
    quads: list[Quad] = [
        (-20.0, 0.0, -0.4, 0.0, 0.0, 2.6),
        (0.4, 0.0, 20.0, 0.0, 0.0, 2.6),
        (-20.0, 1.8, 20.0, 1.8, 0.0, 2.6),
        (-20.0, -4.0, 20.0, -4.0, 0.0, 2.6),
    ]
    door: Quad = (-0.4, 0.0, 0.4, 0.0, 0.0, 2.0)
    pose = Pose(3.5, 0.38, yaw=math.atan2(-0.38, -3.5))
    snip = Snippet("turn into the room", Target(0.0, -0.6), "side", ((-0.4, 0.0), (0.4, 0.0)))
    scorer = DepthGeometryScorer()
    for world in (quads, [*quads, door]):
        res = scorer.score(RGB, render_depth(pose, world), snip, pose)
        assert res.status == "unavailable" and res.evidence["unavailable"] == "edge_on"
        assert res.score == 0.5, res.explanation
    # Turned towards it from closer, the same door is judged, open and shut.
    near = Pose(0.6, 0.9, yaw=math.atan2(-0.9, -0.6))
    assert scorer.score(RGB, render_depth(near, quads), snip, near).score >= 0.5
    assert scorer.score(RGB, render_depth(near, [*quads, door]), snip, near).score < 0.5


def test_robot_by_a_wall_corner_facing_past_the_way_is_not_judged_blocked() -> None:
    # Semantic-map bench task 003: just through a door, the robot stands 0.45 m from the
    # corner of a room (x >= -0.36, y <= -0.27) and faces along the room's side wall; the door
    # it heads for is 3 m away in the corridor's far wall (x = -2.9). The way that keeps its
    # clearance from the corner leaves past the left edge of the view. Before, cells outside
    # the view were never passable, so it was "blocked 0.4 m ahead, 0.3 m free" (a false halt
    # that invalidated the door twice and ended the episode no_route).
    quads: list[Quad] = [
        (-0.36, -0.27, 4.0, -0.27, 0.0, 2.6),  # the room's top wall
        (-0.36, -0.27, -0.36, -5.0, 0.0, 2.6),  # its side wall, along the corridor
        (-2.9, 2.0, -2.9, -0.6, 0.0, 2.6),  # the corridor's far wall, the door at y -0.6..-1.5
        (-2.9, -1.5, -2.9, -5.0, 0.0, 2.6),
        (-6.0, 2.0, -6.0, -5.0, 0.0, 2.6),  # the room behind the door
    ]
    door: Quad = (-2.9, -0.6, -2.9, -1.5, 0.0, 2.0)
    snip = Snippet(
        instruction="through the door",
        target=Target(-3.4, -1.05),
        target_passage="west",
        passage_segment=((-2.9, -0.6), (-2.9, -1.5)),
    )
    pose = Pose(0.0, 0.0, yaw=-2.29)
    scorer = DepthGeometryScorer()
    open_s = scorer.score(RGB, render_depth(pose, quads), snip, pose)
    assert open_s.score >= 0.5, open_s.explanation
    strict = DepthGeometryScorer(look_round_m=0.0).score(RGB, render_depth(pose, quads), snip, pose)
    assert strict.score < 0.5, strict.explanation  # the cells outside the view make the way
    closed = scorer.score(RGB, render_depth(pose, [*quads, door]), snip, pose)
    assert closed.score < 0.5, closed.explanation
