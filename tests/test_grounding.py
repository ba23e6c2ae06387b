"""The one grounder: points, ids, NAME@LEVEL, objects and phrases, with ranked candidates."""

from __future__ import annotations

import pytest

from haltnav_agent.errors import AmbiguousArea, UnknownArea, UserError
from haltnav_agent.grounding import ground
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.planning.place import parse_place
from haltnav_agent.resources import bundled_map


@pytest.fixture(scope="module")
def apartment():
    return load_map(bundled_map("home_apartment"), strict=True)


@pytest.fixture(scope="module")
def office():
    return load_map(bundled_map("office_floor"), strict=True)


def test_exact_name_and_id(apartment) -> None:
    kitchen = apartment.find_area("kitchen")
    for text in ("kitchen", kitchen.id, "KITCHEN"):
        res = ground(apartment, text)
        assert res.status == "resolved" and res.place is not None
        assert res.place.area_id == kitchen.id and res.place.name == "kitchen"


def test_object_and_phrase(apartment) -> None:
    res = ground(apartment, "go to the fridge in the kitchen")
    assert res.status == "resolved" and res.place is not None
    assert res.place.kind == "object" and res.place.object_name == "fridge"
    assert res.place.area_id == apartment.find_area("kitchen").id
    assert {e.source for e in res.candidates[0].evidence} >= {"object", "word"}


def test_restroom_synonym(apartment) -> None:
    res = ground(apartment, "take me to the restroom")
    assert res.status == "resolved" and res.place is not None
    assert res.place.area_id == apartment.find_area("bathroom").id
    assert res.candidates[0].evidence[0].source == "synonym"


def test_unknown_goal_says_so(apartment) -> None:
    res = ground(apartment, "the swimming pool")
    assert res.status == "unknown" and res.place is None and res.problem == "no_match"
    assert "swimming pool" in res.message


def test_ambiguous_goal_lists_candidates(apartment) -> None:
    # Two rooms are bedrooms; "bedroom" alone does not say which.
    res = ground(apartment, "the bedroom")
    assert res.status == "ambiguous" and res.place is None
    assert len(res.top) == 2
    assert "which" in res.message


def test_point_goal(apartment) -> None:
    kitchen = apartment.find_area("kitchen")
    x, y = kitchen.centroid
    res = ground(apartment, f"{x:.2f},{y:.2f},1")
    assert res.status == "resolved" and res.place is not None
    assert res.place.kind == "point" and res.place.area_id == kitchen.id
    assert res.place.point is not None and res.place.level == "1"


def test_empty_and_outside_point(office) -> None:
    assert ground(office, "  ").problem == "empty"
    assert ground(office, "9999,9999").status == "unknown"


@pytest.fixture(scope="module")
def townhouse():
    return load_map(bundled_map("home_townhouse"), strict=True)


def test_ranked_candidates_carry_evidence(apartment) -> None:
    res = ground(apartment, "the bedroom")
    scores = [c.score for c in res.candidates]
    assert scores == sorted(scores, reverse=True)
    for c in res.top:
        assert c.score == sum(e.weight for e in c.evidence)
        assert "bedroom" in {e.detail for e in c.evidence}


def test_name_at_level_grounds_a_goal(townhouse) -> None:
    # Names that repeat across floors: NAME@LEVEL settles them for goals as for --from.
    name, levels = next(
        (a.name, {b.level for b in townhouse.areas.values() if b.name == a.name})
        for a in townhouse.leaf_areas()
        if a.name and len({b.level for b in townhouse.areas.values() if b.name == a.name}) > 1
    )
    assert ground(townhouse, name).status == "ambiguous"
    for lv in levels:
        res = ground(townhouse, f"{name}@{lv}")
        assert res.place is not None and res.place.level == lv


def test_point_without_level_on_two_floors_is_ambiguous(townhouse) -> None:
    a = next(x for x in townhouse.leaf_areas() if x.level == "2")
    x, y = a.centroid
    hits = {b.level for b in townhouse.leaf_areas() if b.contains(x, y)}
    assert len(hits) == 2  # the same footprint on both floors
    res = ground(townhouse, f"{x},{y}")
    assert res.status == "ambiguous" and {c.place.level for c in res.top} == hits
    assert ground(townhouse, f"{x},{y},2").place.area_id == a.id  # type: ignore[union-attr]


def test_point_just_outside_a_polygon_grounds_to_the_nearest_area(apartment) -> None:
    # A pose on the outer wall (outside every polygon) is in the room it touches, for goals
    # as for starts: one 0.5 m tolerance.
    west = min(apartment.leaf_areas(), key=lambda a: a.bounds[0])
    x, y = west.bounds[0] - 0.2, (west.bounds[1] + west.bounds[3]) / 2
    assert apartment.area_at(x, y, west.level) is None
    res = ground(apartment, f"{x},{y},{west.level}")
    assert res.status == "resolved" and res.place is not None
    assert res.place.area_id == west.id and res.candidates[0].evidence[0].source == "near"
    assert ground(apartment, f"{x - 1.0},{y},{west.level}").status == "unknown"


def test_structure_is_not_a_place(apartment) -> None:
    root = next(a for a in apartment.areas.values() if apartment.children(a.id))
    res = ground(apartment, root.id)
    assert res.status == "unknown" and res.problem == "structure"
    assert "name one of them" in res.message
    with pytest.raises(UserError):
        res.require()


def test_object_in_several_rooms_is_one_place_for_routes_only(office) -> None:
    name, holders = next((o, h) for o, h in office.object_index.items() if len(h) > 1)
    res = ground(office, name)
    assert res.status == "ambiguous" and {c.place.area_id for c in res.top} == set(holders)
    with pytest.raises(AmbiguousArea):
        res.require()
    merged = res.require(any_holder=True)
    assert merged.kind == "object" and set(merged.area_ids) == set(holders)


def test_plan_places_accept_what_goals_accept(apartment) -> None:
    # --from/--to and --goal use one grounder: a phrase that grounds as a goal is a place too.
    place = parse_place(apartment, "take me to the restroom")
    assert place.area_id == apartment.find_area("bathroom").id
    with pytest.raises(UnknownArea, match="did you mean"):
        parse_place(apartment, "kitchn")


def test_picked_candidate_resolves(apartment) -> None:
    res = ground(apartment, "the bedroom")
    chosen = res.picked(res.top[1])
    assert chosen.status == "resolved" and chosen.place == res.top[1].place
    assert chosen.query == "the bedroom"


def test_find_area_and_grounder_use_one_name_rule(townhouse) -> None:
    for a in townhouse.areas.values():
        if not a.name:
            continue
        named = townhouse.areas_named(a.name)
        res = ground(townhouse, a.name)
        if len(named) == 1 and not townhouse.children(named[0].id):
            assert townhouse.find_area(a.name) == named[0]
            assert res.place is not None and res.place.area_id == named[0].id
        elif len(named) > 1:
            assert res.status == "ambiguous"
            assert {c.place.area_id for c in res.top} == {x.id for x in named}


def test_route_cost_is_carried_by_every_candidate(townhouse) -> None:
    asked: list[str] = []

    def cost(area_id: str) -> float | None:
        asked.append(area_id)
        return None if len(asked) == 1 else 7.5

    g = ground(townhouse, "toilet", route_cost=cost)
    assert g.candidates and sorted(c.place.area_id for c in g.candidates) == sorted(asked)
    unreachable = asked[0]
    for c in g.candidates:
        assert c.cost_m == (None if c.place.area_id == unreachable else 7.5)
    # Nearest instance: the one that cannot be reached is listed, but last.
    assert g.status == "resolved" and g.candidates[-1].place.area_id == unreachable
    assert all(c.cost_m is None for c in ground(townhouse, "toilet").candidates)
