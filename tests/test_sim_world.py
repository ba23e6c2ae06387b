"""The simulated world: walls, door openings, levels, obstacles and disc motion."""

from __future__ import annotations

import math

import numpy as np
import pytest

from haltnav_agent.errors import UnknownPassage, UserError
from haltnav_agent.executor.sim.obstacles import (
    BoxSpec,
    DoorSpec,
    PeopleSpec,
    WetFloorSignSpec,
    obstacle_from_dict,
)
from haltnav_agent.executor.sim.walls import wall_areas
from haltnav_agent.executor.sim.world import World
from haltnav_agent.osmag import load_map
from haltnav_agent.types import Pose
from tests.sim_support import REAL_MAPS, make_map, rect, two_levels, two_rooms


def walls_on_line(world: World, level: str | None, x: float) -> np.ndarray:
    g = world.levels[level]
    on = np.isclose(g.segs[:, 0], x) & np.isclose(g.segs[:, 2], x) & g.full
    return g.segs[on]


def test_shared_wall_is_kept_once_with_a_door_gap_and_two_faces() -> None:
    w = World(two_rooms())
    g = w.levels[None]
    segs = walls_on_line(w, None, 4.0)
    spans = sorted((min(s[1], s[3]), max(s[1], s[3])) for s in segs)
    # Two wall pieces either side of the door, each with a 5 cm frame post in the gap.
    walls = [sp for sp in spans if sp[1] - sp[0] > 0.1]
    assert walls == [pytest.approx((0.0, 1.5)), pytest.approx((2.5, 4.0))]
    on = np.isclose(g.segs[:, 0], 4.0) & np.isclose(g.segs[:, 2], 4.0) & g.full
    lengths = np.abs(g.segs[on, 3] - g.segs[on, 1])
    big = on.nonzero()[0][lengths > 0.1]
    assert all(g.mat_left[i] != g.mat_right[i] for i in big)
    assert "P" in g.openings and g.openings["P"].framed


def test_outer_walls_close_the_rooms() -> None:
    w = World(two_rooms())
    total = sum(
        math.hypot(s[2] - s[0], s[3] - s[1])
        for s, full in zip(w.levels[None].segs, w.levels[None].full, strict=True)
        if full
    )
    # Perimeter 24 m plus the shared wall 4 m, minus the 1 m door, plus posts (2 x 5 cm).
    assert total == pytest.approx(24.0 + 4.0 - 1.0 + 0.1, abs=1e-6)


def test_passage_off_the_vertices_and_slightly_off_the_edge_still_opens() -> None:
    m = make_map(
        [
            ("A", "r", None, "room", rect(0, 0, 4, 4)),
            ("B", "s", None, "room", rect(4.2, 0, 8, 4)),
        ],
        [("P", "A", "B", ((4.1, 1.0), (4.1, 2.0)), None)],
    )
    w = World(m)
    assert "P" in w.levels[None].openings
    for x in (4.0, 4.2):
        spans = sorted(
            (min(s[1], s[3]), max(s[1], s[3]))
            for s in walls_on_line(w, None, x)
            if abs(s[3] - s[1]) > 0.1
        )
        assert spans == [pytest.approx((0.0, 1.0)), pytest.approx((2.0, 4.0))]


def test_passage_between_non_adjacent_vertices_opens_the_stretch_between() -> None:
    a = [(0, 0), (4, 0), (4, 1), (4, 1.5), (4, 2), (4, 4), (0, 4)]
    b = [(4, 0), (8, 0), (8, 4), (4, 4), (4, 2), (4, 1.5), (4, 1)]
    m = make_map(
        [("A", "r", None, "room", a), ("B", "s", None, "room", b)],
        [("P", "A", "B", ((4.0, 1.0), (4.0, 2.0)), None)],
    )
    spans = sorted(
        (min(s[1], s[3]), max(s[1], s[3]))
        for s in walls_on_line(World(m), None, 4.0)
        if abs(s[3] - s[1]) > 0.1
    )
    assert spans == [pytest.approx((0.0, 1.0)), pytest.approx((2.0, 4.0))]


def test_corridor_to_corridor_boundary_is_open_without_a_frame() -> None:
    m = make_map(
        [
            ("C1", "A-COR-1", None, "room", rect(0, 0, 4, 2)),
            ("C2", "A-COR-2", None, "room", rect(4, 0, 8, 2)),
        ],
        [("P", "C1", "C2", ((4.0, 0.0), (4.0, 2.0)), None)],
    )
    w = World(m)
    assert not w.levels[None].openings["P"].framed
    assert len(walls_on_line(w, None, 4.0)) == 0
    assert not w.collides(4.0, 1.0, None, 0.2)


def test_levels_have_their_own_walls_and_links() -> None:
    w = World(two_levels())
    assert tuple(w.levels) == ("1", "2")
    # The elevator exists on level 1 only: its walls are not on level 2.
    e_wall = [s for s in w.levels["1"].segs if np.isclose(s[1], 6.0) and np.isclose(s[3], 6.0)]
    assert e_wall and not [
        s for s in w.levels["2"].segs if np.isclose(s[1], 6.0) and np.isclose(s[3], 6.0)
    ]
    kinds = {link.passage_id: link.kind for link in w.links}
    assert kinds == {"V": "vertical", "X": "boundary"}


def test_areas_without_a_level_are_left_out_of_multi_level_worlds() -> None:
    m = make_map(
        [
            ("A", "r", "1", "room", rect(0, 0, 4, 4)),
            ("O", "outline", None, "structure", rect(-10, -10, 10, 10)),
        ],
        [],
    )
    assert [a.id for a in wall_areas(m, "1")] == ["A"]


def test_resolve_level_checks_and_infers() -> None:
    w = World(two_levels())
    assert w.resolve_level(2.0, 5.0, None) == "1"
    assert w.resolve_level(2.0, 2.0, "2") == "2"
    with pytest.raises(UserError, match="level '7' is not in the map"):
        w.resolve_level(2.0, 2.0, "7")


def test_obstacles_get_ids_and_can_be_removed() -> None:
    w = World(two_rooms())
    v0 = w.version
    a = w.add_obstacle(BoxSpec(2.0, 2.0))
    b = w.add_obstacle(PeopleSpec(6.0, 2.0, count=4))
    c = w.add_obstacle(WetFloorSignSpec(1.0, 1.0), obstacle_id="sign")
    d = w.close_passage("P")
    assert (a, c) == ("box-1", "sign") and b.startswith("people-") and d.startswith("door-")
    assert set(w.obstacles) == {a, b, c, d} and w.version == v0 + 4
    assert w.closed_passages() == {"P"}
    assert len(w.prims(None).circles) == 4
    w.remove_obstacle(b)
    assert b not in w.obstacles and len(w.prims(None).circles) == 0
    with pytest.raises(UserError, match="no obstacle with id 'nope'"):
        w.remove_obstacle("nope")
    with pytest.raises(UserError, match="already used"):
        w.add_obstacle(BoxSpec(3.0, 3.0), obstacle_id="sign")
    with pytest.raises(UnknownPassage):
        w.close_passage("Q")
    assert set(w.obstacles) == {a, c, d}


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"kind": "crate", "x": 1}, "not one of"),
        ({"kind": "box", "x": 1, "y": 1, "colour": "red"}, "unknown field"),
        ({"kind": "box", "x": 1}, "box obstacle"),
    ],
)
def test_obstacle_from_dict_rejects_bad_input(data: dict[str, object], message: str) -> None:
    with pytest.raises(UserError, match=message):
        obstacle_from_dict(data)


def test_obstacle_from_dict_and_spec_validation() -> None:
    spec = obstacle_from_dict({"kind": "box", "x": 1, "y": 2, "size": [0.5, 0.4, 0.3]})
    assert spec == BoxSpec(1.0, 2.0, size=(0.5, 0.4, 0.3))
    assert obstacle_from_dict({"kind": "door", "passage_id": "P"}) == DoorSpec("P")
    w = World(two_rooms())
    with pytest.raises(UserError, match="1 to 4 people"):
        w.add_obstacle(PeopleSpec(1.0, 1.0, count=5))
    with pytest.raises(UserError, match="box size must be positive"):
        w.add_obstacle(BoxSpec(1.0, 1.0, size=(0.0, 1.0, 1.0)))
    assert not w.obstacles


def test_move_stops_at_walls_and_slides_along_them() -> None:
    w = World(two_rooms())
    r = 0.2
    start = Pose(3.6, 0.5, None, 0.0)
    blocked = w.move(start, 0.25, r, sliding=False)
    assert blocked.status == "blocked" and blocked.collided and blocked.pose == start
    free = w.move(Pose(3.0, 0.5, None, 0.0), 0.25, r, sliding=False)
    assert free.status == "moved" and free.pose.x == pytest.approx(3.25)
    slid = w.move(Pose(3.7, 0.5, None, math.radians(30)), 0.25, r, sliding=True)
    assert slid.status == "slid" and slid.collided
    assert slid.pose.x <= 4.0 - r + 1e-9 and slid.pose.y > 0.5


def test_fast_motion_cannot_tunnel_through_a_wall() -> None:
    w = World(two_rooms())
    res = w.move(Pose(3.0, 0.5, None, 0.0), 3.0, 0.2, sliding=True)
    assert res.collided and res.pose.x < 4.0 - 0.2 + 1e-9


def test_collides_with_each_obstacle_kind() -> None:
    w = World(two_rooms())
    w.add_obstacle(BoxSpec(1.0, 1.0, size=(0.6, 0.6, 0.4)))
    w.add_obstacle(PeopleSpec(3.0, 3.0, count=1))
    w.add_obstacle(WetFloorSignSpec(1.0, 3.0))
    assert w.collides(1.0, 1.0, None, 0.2)
    assert w.collides(1.45, 1.0, None, 0.2)
    assert not w.collides(1.6, 1.0, None, 0.2)
    assert w.collides(3.0, 3.3, None, 0.2)
    assert w.collides(1.0, 3.2, None, 0.2)
    assert not w.collides(2.0, 2.0, None, 0.2)


@pytest.mark.parametrize(
    "name", ["shanghaitech_merge_2.fixid.osm", "shanghaitech_merge_v1.semantic.osm"]
)
def test_real_map_opens_every_door_passage(name: str) -> None:
    m = load_map(REAL_MAPS / name)
    w = World(m)
    opened = {p for g in w.levels.values() for p in g.openings}
    usable = {p.id for p in m.passages.values() if not p.vertical}
    assert usable <= opened
    # merge_v1.semantic's only cross-level door, -125420, is no link (see the next test).
    assert {link.kind for link in w.links} == ({"boundary"} if "fixid" in name else set())


def test_a_cross_level_door_with_floor_on_both_levels_is_no_link() -> None:
    # merge_v1.semantic's -125420 joins the level-1 corridor E1d-F2-COR-01 to the level-0 copy
    # of the lift E2-P4, over the level-1 door -125392. As a link it took a robot walking into
    # the lift on level 1 down to level 0 (a run from inside E2-P3 on the fixed file looped).
    # merge_2.fixid's lifts exist on level 1 only, so its level-2 doors into them still ride.
    sem = World(load_map(REAL_MAPS / "shanghaitech_merge_v1.semantic.osm"))
    assert "-125420" not in {link.passage_id for link in sem.links}
    pose = Pose(-58.1, 10.85, "1", 0.0)  # in the corridor, facing the lift's door
    for _ in range(6):
        pose = sem.move(pose, 0.25, 0.2, sliding=True).pose
    assert pose.x > -57.0 and pose.level == "1"
    lift = sem.area_at(pose.x, pose.y, pose.level)
    assert lift is not None and lift.id == "-125319"  # E2-P4 on level 1
    fixid = World(load_map(REAL_MAPS / "shanghaitech_merge_2.fixid.osm"))
    assert {"-179125", "-179126"} <= {link.passage_id for link in fixid.links}


def test_duplicated_area_is_one_area_in_the_world() -> None:
    # Issue 13 item 3: membership used to return the passage-less copy -125430.
    m = load_map(REAL_MAPS / "shanghaitech_merge_v1.semantic.osm")
    w = World(m)
    hit = w.area_at(-48.97, -0.84, "1")
    assert hit is not None and hit.id == "-125429"
    assert "-125430" not in {a.id for a in wall_areas(m, "1")}


def test_a_zero_width_door_builds_a_world_without_frames() -> None:
    # write_osm of a map whose vertical links lost their level tags gives such passages.
    w = World(two_rooms(door=(2.0, 2.0)))
    g = w.levels[None]
    assert not np.isnan(g.segs).any()
    assert "P" not in g.openings or not g.openings["P"].framed


def _objects_world() -> World:
    from haltnav_agent.osmag.model import MapObject

    objs = (
        MapObject("fridge", "A", 1.0, 2.0, None, "fridge"),
        MapObject("rug", "A", 3.0, 3.0, None, "rug"),
        MapObject("chandelier", "A", 3.0, 1.0, None, "chandelier"),
    )
    return World(two_rooms(), objects=objs)


def test_objects_stand_in_the_world_solid_unless_hung_high_or_driven_over() -> None:
    w = _objects_world()
    assert len(w.object_shapes()) == 3
    assert w.collides(1.0, 2.0, None, 0.2)  # the fridge
    assert not w.collides(3.0, 3.0, None, 0.2)  # the rug
    assert not w.collides(3.0, 1.0, None, 0.2)  # under the chandelier
    fridge = next(s for k, s in w.object_shapes().items() if k.endswith("fridge"))
    assert fridge.seg_z[:, 1].max() == pytest.approx(1.8)  # a fridge is tall
    assert w.obstacles == {}  # objects are not injected obstacles


def test_a_map_object_on_a_counter_stands_on_a_counter_height_box() -> None:
    from haltnav_agent.osmag.model import MapObject

    w = World(two_rooms(), objects=(MapObject("microwave", "A", 1.0, 2.0, None, "microwave"),))
    (shape,) = w.object_shapes().values()
    assert len(shape.footprints) == 2
    assert shape.seg_z[:4, 1].max() == pytest.approx(0.9)  # the counter
    assert shape.seg_z[4:, 0].min() == pytest.approx(0.9)  # the microwave on it
