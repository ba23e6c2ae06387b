"""Objects with positions: object nodes parsed and written back, tag-only names placed."""

from __future__ import annotations

from shapely.geometry import LineString, Polygon

from haltnav_agent.osmag.model import OBJECTS_TAG
from haltnav_agent.osmag.objects import (
    AISLE_M,
    DOOR_CLEARANCE_M,
    class_of,
    footprint,
    place_objects,
)
from haltnav_agent.osmag.parse import parse_osm
from haltnav_agent.osmag.write import to_xml_bytes
from tests.osm_support import area_tags, box, node, osm, passage_tags, way


def _two_rooms(objects_tag: str = "", extra_nodes: tuple[str, ...] = ()) -> str:
    n_a, r_a = box("a", 0, 0, 5, 4)
    n_b, r_b = box("b", 5, 0, 10, 4)
    more = {OBJECTS_TAG: objects_tag} if objects_tag else {}
    door = [node("d0", 5, 1.5), node("d1", 5, 2.4)]
    # The door nodes are on the shared wall: put them in both rings.
    ring_a = [r_a[0], r_a[1], "d0", "d1", *r_a[2:]]
    ring_b = [r_b[0], *r_b[1:4], "d1", "d0", r_b[4]]
    return osm(
        node("root", 0, 0, "root='true'"),
        *n_a,
        *n_b,
        *door,
        *extra_nodes,
        way("-1", ring_a, area_tags("kitchen", "1", **more)),
        way("-2", ring_b, area_tags("hall", "1")),
        way("-3", ["d0", "d1"], passage_tags("-1", "-2", "1")),
    )


def test_object_node_is_parsed_into_its_room_and_round_trips_through_the_writer():
    text = _two_rooms(
        extra_nodes=(
            node(
                "o1",
                1.0,
                3.5,
                tags={"haltnav:object": "microwave", "level": "1", "direction": "0"},
            ),
            node("o2", 7.0, 0.5, tags={"haltnav:object": "x", "haltnav:object_class": "fridge"}),
        )
    )
    m = parse_osm(text)
    assert [(o.name, o.area, o.level, o.object_class) for o in m.objects] == [
        ("microwave", "-1", "1", "microwave"),
        ("x", "-2", "1", "fridge"),
    ]
    mw = m.objects[0]
    assert abs(mw.x - 1.0) < 1e-6 and abs(mw.y - 3.5) < 1e-6
    assert abs(mw.yaw - 1.5707963) < 1e-6  # direction 0 is north
    assert m.areas["-1"].objects == ("microwave",)
    assert m.object_index["microwave"] == ("-1",)
    again = parse_osm(to_xml_bytes(m))
    assert again.objects == m.objects
    assert to_xml_bytes(again) == to_xml_bytes(m)


def test_object_node_outside_every_area_is_reported_not_used():
    m = parse_osm(_two_rooms(extra_nodes=(node("o1", 20, 20, tags={"haltnav:object": "tv"}),)))
    assert m.objects == ()
    (d,) = [d for d in m.diagnostics if d.kind == "object_outside_areas"]
    assert d.element_id == "o1" and "tv" in d.message
    assert "o1" in m.nodes  # kept for writing back


def test_tagged_objects_are_placed_deterministically_at_free_spots():
    m = parse_osm(_two_rooms("fridge;stove;sink;dishwasher"))
    first = place_objects(m, seed=3)
    assert first.status == "complete"
    assert first == place_objects(parse_osm(_two_rooms("fridge;stove;sink;dishwasher")), seed=3)
    assert place_objects(m, seed=4).objects != first.objects
    room = Polygon(m.areas["-1"].polygon)
    door = LineString(m.passages["-3"].segment)
    rects = [Polygon(footprint(o)) for o in first.objects]
    assert [o.name for o in first.objects] == ["fridge", "stove", "sink", "dishwasher"]
    for o, r in zip(first.objects, rects, strict=True):
        assert o.node_id is None and o.area == "-1"
        assert room.contains(r)
        assert r.distance(door) >= DOOR_CLEARANCE_M - 1e-9
    for i, r in enumerate(rects):
        for other in rects[i + 1 :]:
            assert r.distance(other) >= 0.45 - 1e-9  # the relaxed aisle at the least
    assert AISLE_M > 0.45


def test_a_name_takes_its_class_then_its_last_word_then_the_default():
    assert class_of("fridge").size[2] > 1.5  # a fridge is tall
    assert class_of("microwave").mount == "counter" and class_of("microwave").z == 0.9
    assert class_of("swivel office chair").name == "chair"
    assert class_of("thingamajig").name == "object"


def test_bundled_maps_carry_object_nodes_for_every_listed_object():
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.resources import bundled_maps

    for path in bundled_maps():
        m = load_map(path)
        assert m.objects, path
        assert not any(a.tagged_objects for a in m.areas.values()), path
        for o in m.objects:
            assert m.areas[o.area].contains(o.x, o.y)


def test_found_objects_are_written_back_as_object_nodes_and_read_again():
    from haltnav_agent.osmag.objects import without_objects
    from haltnav_agent.planning.belief import BeliefState
    from haltnav_agent.planning.belief_tags import belief_from_map, map_with_belief

    m = without_objects(parse_osm(_two_rooms("fridge;stove")))
    belief = BeliefState()
    belief.see_object("fridge", "-1", 1.2, 3.1, 1, at=1.0)
    again = parse_osm(to_xml_bytes(map_with_belief(m, belief)[0]))
    (o,) = again.objects
    assert (o.name, o.area, o.level) == ("fridge", "-1", "1")
    assert abs(o.x - 1.2) < 1e-6 and abs(o.y - 3.1) < 1e-6
    assert again.areas["-1"].objects == ("fridge",)  # the hidden tag stays hidden
    assert belief_from_map(again).entries() == belief.entries()
    belief.see_object("fridge", "-1", 2.0, 3.0, 1, at=2.0)  # seen again: the same node moves
    moved = parse_osm(to_xml_bytes(map_with_belief(again, belief)[0]))
    assert [(round(k.x, 3), k.node_id) for k in moved.objects] == [(2.0, o.node_id)]


def test_a_found_mapped_object_moves_its_node_and_the_other_mapped_ones_stay():
    from haltnav_agent.planning.belief import BeliefState
    from haltnav_agent.planning.belief_tags import belief_from_map, map_with_belief

    mapped = (
        node("o1", 1.0, 3.5, tags={"haltnav:object": "microwave", "level": "1"}),
        node("o2", 7.0, 0.5, tags={"haltnav:object": "x", "haltnav:object_class": "fridge"}),
    )
    m = parse_osm(_two_rooms(extra_nodes=mapped))
    belief = BeliefState()
    belief.see_object("x", "-2", 8.0, 3.0, 1, at=1.0)
    out = parse_osm(to_xml_bytes(map_with_belief(m, belief)[0]))
    got = {(o.name, o.area, o.object_class, round(o.x, 3), round(o.y, 3)) for o in out.objects}
    assert got == {("microwave", "-1", "microwave", 1.0, 3.5), ("x", "-2", "fridge", 8.0, 3.0)}
    assert {o.node_id for o in out.objects} == {o.node_id for o in m.objects}
    assert belief_from_map(out).entries() == belief.entries()
    # The belief forgot it: the node stays a map object where it was last seen, no belief tag.
    forgot = parse_osm(to_xml_bytes(map_with_belief(out, BeliefState())[0]))
    assert forgot.objects == out.objects and not belief_from_map(forgot).entries()
