"""The numpy raycaster: depth against known geometry, occlusion, looks and orientation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from haltnav_agent.executor.sim.camera import Camera
from haltnav_agent.executor.sim.obstacles import BoxSpec, PeopleSpec, WetFloorSignSpec
from haltnav_agent.executor.sim.raycast import Raycaster
from haltnav_agent.executor.sim.world import World
from haltnav_agent.osmag import load_map
from haltnav_agent.types import Pose
from tests.sim_support import REAL_MAPS, rooms_of_each_kind, two_rooms

CAM = Camera()
TOL = 0.05


def expected_box_depth(
    pose: Pose, box: tuple[float, float, float, float], ceiling: float, cam: Camera = CAM
) -> np.ndarray:
    """Per-pixel z-buffer depth inside an empty axis-aligned room, computed independently."""
    x0, y0, x1, y1 = box
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    out = np.zeros((cam.height, cam.width))
    for col in range(cam.width):
        k = (col - cam.cx) / cam.focal
        dx, dy = c + k * s, s - k * c
        ts = []
        for wall_x in (x0, x1):
            if abs(dx) > 1e-12:
                t = (wall_x - pose.x) / dx
                if t > 0 and y0 - 1e-9 <= pose.y + t * dy <= y1 + 1e-9:
                    ts.append(t)
        for wall_y in (y0, y1):
            if abs(dy) > 1e-12:
                t = (wall_y - pose.y) / dy
                if t > 0 and x0 - 1e-9 <= pose.x + t * dx <= x1 + 1e-9:
                    ts.append(t)
        t_wall = min(ts)
        for row in range(cam.height):
            v = (row - cam.cy) / cam.focal
            if v > 0 and cam.height_m / v < t_wall:
                out[row, col] = cam.height_m / v
            elif v < 0 and (ceiling - cam.height_m) / -v < t_wall:
                out[row, col] = (ceiling - cam.height_m) / -v
            else:
                out[row, col] = t_wall
    out[out > cam.max_depth] = 0.0
    return out


@pytest.mark.parametrize(
    "pose",
    [Pose(1.0, 2.0, None, 0.0), Pose(2.5, 1.2, None, 0.7), Pose(3.1, 3.3, None, -2.6)],
)
def test_depth_matches_known_room_geometry(pose: Pose) -> None:
    world = World(rooms_of_each_kind())
    frame = Raycaster(world).render(pose)
    assert frame.depth.dtype == np.float32 and frame.depth.shape == (240, 320)
    assert frame.rgb.dtype == np.uint8 and frame.rgb.shape == (240, 320, 3)
    want = expected_box_depth(pose, (0, 0, 4, 4), ceiling=3.0)
    err = np.abs(frame.depth - want)
    # Pixel-exact except where a row straddles the wall/floor edge.
    assert np.mean(err < TOL) > 0.995
    horizon = slice(110, 130)
    assert np.all(err[horizon] < TOL)


def test_fronto_parallel_wall_has_one_depth_across_the_image() -> None:
    frame = Raycaster(World(rooms_of_each_kind())).render(Pose(1.0, 2.0, None, 0.0))
    centre = frame.depth[100:140, 140:180]
    assert np.all(np.abs(centre - 3.0) < 1e-3)


def test_closed_door_shows_at_the_door_face_and_reopens() -> None:
    world = World(two_rooms())
    r = Raycaster(world)
    pose = Pose(2.0, 2.0, None, 0.0)
    col = slice(150, 170)
    rows = slice(60, 140)
    assert np.all(np.abs(r.render(pose).depth[rows, col] - 6.0) < TOL)
    door = world.close_passage("P")
    closed = r.render(pose)
    assert np.all(np.abs(closed.depth[rows, col] - 2.0) < TOL)
    # The leaf is brown: red channel clearly above blue.
    leaf = closed.rgb[100:180, col].reshape(-1, 3).astype(int)
    assert np.mean(leaf[:, 0] - leaf[:, 2]) > 40
    world.remove_obstacle(door)
    assert np.all(np.abs(r.render(pose).depth[rows, col] - 6.0) < TOL)


def test_box_occludes_below_its_top_and_the_wall_shows_above() -> None:
    world = World(rooms_of_each_kind())
    world.add_obstacle(BoxSpec(2.5, 2.0, size=(0.4, 0.4, 0.5)))
    frame = Raycaster(world).render(Pose(1.0, 2.0, None, 0.0))
    col = 160
    cam = CAM
    top_near = math.ceil(cam.cy + cam.focal * (cam.height_m - 0.5) / 1.3)
    top_far = cam.cy + cam.focal * (cam.height_m - 0.5) / 1.7
    d = frame.depth[:, col]
    assert np.all(np.abs(d[top_near + 1 :] - 1.3) < TOL)
    assert np.all(np.abs(d[: int(top_far) - 1][60:] - 3.0) < TOL)
    # Between the two, the top surface: the plane z = 0.5 seen from 0.88 m.
    rows = np.arange(int(top_far) + 1, top_near)
    plane = (cam.height_m - 0.5) * cam.focal / (rows - cam.cy)
    assert np.all(np.abs(d[rows] - plane) < TOL)


def test_every_low_obstacle_in_a_column_is_drawn_and_the_wall_behind_too() -> None:
    world = World(rooms_of_each_kind())
    heights = [0.2, 0.35, 0.5, 0.65, 0.8]
    for i, h in enumerate(heights):
        world.add_obstacle(BoxSpec(2.0 + 0.3 * i, 2.0, size=(0.1, 1.0, h)))
    frame = Raycaster(world).render(Pose(0.3, 2.0, None, 0.0))
    d = frame.depth[:, 160]
    cam = CAM
    # Each box shows just below its top edge, above the nearer, lower one.
    for i, h in enumerate(heights):
        face = 2.0 + 0.3 * i - 0.05 - 0.3
        row = math.ceil(cam.cy + cam.focal * (cam.height_m - h) / face) + 1
        assert abs(d[row] - face) < TOL, (i, row, d[row])
    assert abs(d[100] - 3.7) < TOL


def test_looks_differ_between_room_kinds() -> None:
    r = Raycaster(World(rooms_of_each_kind()))
    means = [
        r.render(Pose(x + 1.0, 2.0, None, 0.0)).rgb.reshape(-1, 3).mean(axis=0)
        for x in (0.0, 10.0, 20.0)
    ]
    for i in range(3):
        for j in range(i + 1, 3):
            assert np.abs(means[i] - means[j]).sum() > 20


def test_turning_left_moves_things_right_and_the_image_is_upright() -> None:
    world = World(rooms_of_each_kind())
    world.add_obstacle(WetFloorSignSpec(3.0, 2.6))
    r = Raycaster(world)

    def sign_column(yaw: float) -> float:
        rgb = r.render(Pose(1.0, 2.0, None, yaw)).rgb.astype(int)
        yellow = (rgb[..., 0] > 200) & (rgb[..., 1] > 160) & (rgb[..., 2] < 80)
        assert yellow.any()
        return float(np.nonzero(yellow)[1].mean())

    straight = sign_column(0.0)
    # The sign stands to the robot's left (north), so it is in the left half of the image.
    assert straight < 160
    assert sign_column(math.radians(15)) > straight + 10
    frame = r.render(Pose(0.3, 2.0, None, 0.0))
    # Floor at the bottom (nearer towards the bottom edge), ceiling at the top.
    d = frame.depth[:, 160]
    assert d[-1] < d[220] < d[200] < d[100] == pytest.approx(3.7)
    assert d[0] < d[4] < d[100]


def test_people_and_signs_have_their_colours() -> None:
    world = World(rooms_of_each_kind())
    world.add_obstacle(PeopleSpec(2.5, 2.0, count=1, seed=4))
    rgb = Raycaster(world).render(Pose(1.0, 2.0, None, 0.0)).rgb.astype(int)
    skin = (rgb[..., 0] > 140) & (rgb[..., 0] > rgb[..., 2] + 30) & (rgb[..., 1] > 90)
    assert skin[:120, 130:190].any()


def test_depth_beyond_range_is_zero_or_clipped() -> None:
    world = World(rooms_of_each_kind())
    near = Camera(max_depth=2.0)
    far_zero = Raycaster(world, near).render(Pose(0.5, 2.0, None, 0.0))
    assert np.all(far_zero.depth[110:130, 150:170] == 0.0)
    clipped = Raycaster(world, Camera(max_depth=2.0, beyond="clip")).render(
        Pose(0.5, 2.0, None, 0.0)
    )
    assert np.all(clipped.depth[110:130, 150:170] == pytest.approx(2.0))
    assert clipped.depth.max() == pytest.approx(2.0)


def test_frames_are_copies_of_the_reused_buffers() -> None:
    r = Raycaster(World(rooms_of_each_kind()))
    a = r.render(Pose(1.0, 2.0, None, 0.0))
    keep = a.depth.copy()
    r.render(Pose(2.0, 1.0, None, 2.0))
    assert np.array_equal(a.depth, keep)


def test_floor_texture_can_be_turned_off() -> None:
    world = World(rooms_of_each_kind())
    pose = Pose(1.0, 2.0, None, 0.3)
    plain = Raycaster(world, floor_texture=False).render(pose)
    tiled = Raycaster(world).render(pose)
    assert np.array_equal(plain.depth, tiled.depth)
    assert not np.array_equal(plain.rgb[200:], tiled.rgb[200:])


def test_real_map_renders_with_depth() -> None:
    world = World(load_map(REAL_MAPS / "shanghaitech_merge_2.fixid.osm"))
    frame = Raycaster(world).render(Pose(-120.0, 0.0, "1", 0.0))
    assert (frame.depth > 0).mean() > 0.9
    assert frame.rgb.std() > 10
