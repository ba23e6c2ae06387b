"""The one grounder: points, ids, NAME@LEVEL, objects and phrases, with ranked candidates."""

from __future__ import annotations

import pytest

from haltnav_agent.errors import AmbiguousArea, UnknownArea, UserError
from haltnav_agent.grounding import ground
from haltnav_agent.osmag.model import OsmAGMap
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


# ---- nearest instance, levels, ordinals, ranking ----------------------------------------------


@pytest.fixture(scope="module")
def school():
    return load_map(bundled_map("school"), strict=True)


@pytest.fixture(scope="module")
def hotel():
    return load_map(bundled_map("hotel_floor"), strict=True)


def _costs(m, by_label: dict[str, float]):
    """A route cost by ``NAME@LEVEL`` (None for anything not listed)."""

    def cost(area_id: str) -> float | None:
        a = m.areas[area_id]
        return by_label.get(f"{a.label}@{a.level}")

    return cost


def _id(m, name: str, level: str) -> str:
    return next(a.id for a in m.areas.values() if a.name == name and a.level == level)


def test_a_generic_facility_grounds_to_the_nearest_and_says_why(school) -> None:
    cost = _costs(school, {"Toilets@2": 12.0, "Boys Toilets@1": 40.0, "Girls Toilets@1": 42.0})
    g = ground(
        school, "take me to the restroom", route_cost=cost, here=_id(school, "Classroom 3", "2")
    )
    assert g.status == "resolved" and g.place is not None and g.place.name == "Toilets"
    assert g.message.startswith("the nearest restroom, Toilets, 12 m, on this floor")
    assert "Boys Toilets 40 m" in g.message  # the alternatives are listed
    assert [c.cost_m for c in g.candidates[:3]] == [12.0, 40.0, 42.0]
    # Without costs the grounder cannot know the nearest: it asks, and routes may take any.
    blind = ground(school, "take me to the restroom")
    assert blind.status == "ambiguous" and blind.interchangeable
    assert set(blind.require(any_holder=True).area_ids) == {c.place.area_id for c in blind.top}


def test_near_equal_instances_on_different_floors_are_a_real_choice(school) -> None:
    cost = _costs(school, {"Toilets@2": 30.0, "Boys Toilets@1": 31.0, "Girls Toilets@1": 50.0})
    g = ground(school, "the toilet", route_cost=cost)
    assert g.status == "ambiguous" and "about as near" in g.message
    assert "Toilets (30 m" in g.message and "Boys Toilets (31 m" in g.message


def test_one_shaft_on_two_floors_is_no_choice(school) -> None:
    cost = _costs(school, {"Lift@1": 9.0, "Lift@2": 9.0})
    g = ground(school, "the elevator", route_cost=cost, here=_id(school, "Classroom 3", "2"))
    assert g.status == "resolved" and g.place is not None and g.place.level == "2"


def test_named_rooms_are_asked_back_even_with_costs(office) -> None:
    cost = _costs(
        office, {f"{a.label}@{a.level}": 5.0 + i for i, a in enumerate(office.leaf_areas())}
    )
    g = ground(office, "the office", route_cost=cost)
    assert g.status == "ambiguous" and "which one" in g.message and not g.interchangeable


def test_levels_and_the_other_one(hotel) -> None:
    g = ground(hotel, "the laundry on the second floor")
    assert g.place is not None and g.place.name == "Guest Laundry" and g.place.level == "2"
    g = ground(hotel, "the laundry downstairs", here=_id(hotel, "Room 201", "2"))
    assert g.place is not None and g.place.name == "Laundry" and g.place.level == "1"
    assert ground(hotel, "the other meeting room").status == "ambiguous"
    g = ground(hotel, "the other meeting room", here=_id(hotel, "Meeting Room Oak", "1"))
    assert g.place is not None and g.place.name == "Meeting Room Pine"
    g = ground(hotel, "the gym on the fifth floor")
    assert g.status == "unknown" and g.problem == "no_level" and "fifth floor" in g.message


def test_kinds_ground_coded_names_on_real_maps() -> None:
    from planning_support import REAL_MAPS

    for f in ("shanghaitech_merge_2.fixid.osm", "shanghaitech_merge_v1.semantic.osm"):
        m = load_map(REAL_MAPS / f)
        g = ground(m, "take me to the toilet")
        assert g.interchangeable and g.top, f
        assert all(c.place.name.endswith(("-WR", "-MR")) for c in g.top), f
        assert all(any(e.source == "kind" for e in c.evidence) for c in g.top)


def test_a_ranker_orders_what_the_offline_stages_leave_level(hotel) -> None:
    from haltnav_agent.testing import ScriptedRanker

    # Offline nothing matches pilates; the ranker alone ranks the named rooms.
    text = "I want to do some pilates"
    assert ground(hotel, text).status == "unknown"
    r = ScriptedRanker({"Gym": 3.0, "Bar": 1.0})
    g = ground(hotel, text, ranker=r)
    assert g.status == "resolved" and g.place is not None and g.place.name == "Gym"
    assert g.candidates[0].evidence[-1].source == "lm"
    # It never splits instances of one facility: that is the route cost's job.
    r2 = ScriptedRanker({"Guest Toilets": 1.0})
    assert ground(hotel, "the toilet", ranker=r2).candidates[0].place.name == "Guest Toilets"
    assert r2.calls == []  # one facility, nothing to rank


def test_a_ranker_never_picks_between_rooms_of_one_kind(hotel) -> None:
    from haltnav_agent.testing import ScriptedRanker

    # Two meeting rooms are a choice for the person, whatever a model thinks of their names.
    r = ScriptedRanker({"Meeting Room Pine": 5.0, "Meeting Room Oak": 0.0})
    g = ground(hotel, "the conference room", ranker=r)
    assert g.status == "ambiguous" and {c.place.name for c in g.top} == {
        "Meeting Room Oak",
        "Meeting Room Pine",
    }


@pytest.mark.parametrize(
    ("text", "goal"),
    [
        ("Go past the hallway, the living room to the kitchen and stop there.", "kitchen"),
        (
            "Leave the study through the door into the hallway, then turn left and go through "
            "the door into the bathroom, and stop in the bathroom.",
            "bathroom",
        ),
        ("take me to the kitchen through the living room", "kitchen"),
        ("go from the study to the master bedroom", "master_bedroom"),
    ],
)
def test_a_route_description_grounds_to_its_goal(apartment, text: str, goal: str) -> None:
    res = ground(apartment, text)
    assert res.status == "resolved" and res.place is not None
    assert res.place.area_id == apartment.find_area(goal).id


def test_one_named_area_is_still_the_phrase_stage(apartment) -> None:
    # "the fridge in the kitchen" names one area: the object decides, as before.
    res = ground(apartment, "the fridge in the kitchen")
    assert res.place is not None and res.place.kind == "object"


@pytest.mark.parametrize(
    ("text", "name"),
    [
        # Its words also make up a neighbour's code (E1d-F2-COR-03).
        ("Go to the E1d-F2-03.", "E1d-F2-03"),
        # "we" is a stop word: only the whole code finds it.
        ("Take me to E1d-F1-WE.", "E1d-F1-WE"),
        ("please go to E1d-F2-COR-03 now", "E1d-F2-COR-03"),
    ],
)
def test_a_code_inside_a_sentence_names_its_area(text: str, name: str) -> None:
    from planning_support import REAL_MAPS

    m = load_map(REAL_MAPS / "shanghaitech_merge_v1.semantic.osm")
    res = ground(m, text)
    assert res.status == "resolved" and res.place is not None and res.place.name == name


def test_a_code_beside_an_object_leaves_the_object_to_decide(office) -> None:
    res = ground(office, "I would like to visit office 302 please")
    assert res.place is not None and res.place.kind == "area" and res.place.name == "office_302"
    res = ground(office, "the desk in office_302")
    assert res.place is not None and res.place.kind == "object" and res.place.name == "office_302"


# ---- everyday words on buildings of other types (the held-out maps) ----------------------------


@pytest.fixture(scope="module")
def university():
    return load_map(bundled_map("university_floor"), strict=True)


@pytest.fixture(scope="module")
def mall():
    return load_map(bundled_map("shopping_mall"), strict=True)


def _name(m: OsmAGMap, text: str) -> str | None:
    g = ground(m, text)
    return g.place.name if g.place is not None else None


def test_a_kind_the_map_lacks_finds_what_serves_the_same_need(university) -> None:
    # No room is a canteen; the cafe serves the need a canteen serves.
    g = ground(university, "the canteen")
    assert g.status == "resolved" and g.place is not None and g.place.name == "Student Cafe"
    assert any(e.source == "prior" and "canteen" in e.detail for e in g.candidates[0].evidence)


def test_the_need_picks_among_rooms_of_the_kind_it_names(university) -> None:
    # Both are study rooms; "in silence" says which.
    assert _name(university, "where can I study in silence") == "Quiet Study Area"


def test_shops_are_found_by_what_they_sell(mall) -> None:
    for text, shop in [
        ("where can I buy a dress", "Fashion Store"),
        ("is there a bookshop here", "Bookstore"),
        ("I need new glasses", "Opticians"),
        ("I have a toothache", "Dentist"),
        ("where can I get a bouquet", "Florist"),
        ("where can I watch a film", "Cinema"),
    ]:
        assert _name(mall, text) == shop, text


def test_initials_and_roots_reach_the_room() -> None:
    office = load_map(bundled_map("office_hq"), strict=True)
    assert _name(office, "I need to speak to human resources") == "HR Office"
    school = load_map(bundled_map("school"), strict=True)
    assert _name(school, "I need to talk to a counsellor") == "Counselling Room"


def test_a_route_description_that_ends_at_an_object_grounds_to_the_object() -> None:
    # The bench's L0 instructions end "..., and stop at the <object>": the object in the last
    # room named, not the room's middle (nor a search, the map places it).
    from haltnav_agent.agent.object_goal import object_asked

    m = load_map(bundled_map("home_bungalow_l"), strict=True)
    text = (
        "Leave the bedroom 3 through the door into the hallway, then turn right and go through "
        "the door into the study, then go straight and go through the door into the hallway, "
        "then turn right and go through the door into the guest room, and stop at the ironing "
        "board."
    )
    g = ground(m, text)
    assert g.status == "resolved" and g.place is not None and g.place.kind == "object"
    assert g.place.object_name == "ironing board" and g.place.name == "guest_room"
    assert object_asked(m, text, g) is None
    # Named beside another room, a mapped object is still no search: the room is the goal.
    beside = "go to the family room and stop at the ironing board"
    assert object_asked(m, beside) is None
