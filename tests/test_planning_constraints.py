from __future__ import annotations

from pathlib import Path

import pytest
from planning_support import MERGE_2, shared_cache, strip_map, two_floor_map

from haltnav_agent.errors import NoRoute, UserError
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.planning import Planner
from haltnav_agent.planning.constraints import (
    PROFILES,
    RobotProfile,
    RouteConstraints,
    area_has_kind,
    area_kind,
    parse_profile,
)
from haltnav_agent.planning.route import Route
from haltnav_agent.resources import bundled_map


def _chained(r: Route) -> None:
    """Legs chain: each leg's exit is the next one's entry, and the passages are the exits."""
    assert len(r.legs) == len(r.areas) == len(r.passages) + 1
    for a, b in zip(r.legs, r.legs[1:], strict=False):
        assert a.exit_passage == b.entry_passage is not None
    assert r.cost_m == pytest.approx(sum(leg.cost_m for leg in r.legs), abs=1e-3)
    assert r.cost_m == round(r.cost_m, 3)


def test_avoid_stairs_takes_the_elevator(tmp_path: Path) -> None:
    pl = Planner(two_floor_map(), cache_dir=tmp_path)
    assert pl.route("R1", "R2").areas == ("R1", "H1", "S1", "S2", "H2", "R2")
    plan = pl.plan("R1", "R2", RouteConstraints.of(avoid=["stairs"]))
    assert plan.status == "ok" and plan.route is not None
    assert plan.route.areas == ("R1", "H1", "E1", "E2", "H2", "R2")
    assert plan.route.cost_m > pl.route("R1", "R2").cost_m
    # The lift's words say the same; avoiding it keeps the stairs.
    assert pl.plan("R1", "R2", RouteConstraints.of(avoid=["the lift"])).route.areas[2] == "S1"  # type: ignore[union-attr]


def test_avoid_stairs_without_an_elevator_says_why(tmp_path: Path) -> None:
    pl = Planner(two_floor_map(elevator=False), cache_dir=tmp_path)
    plan = pl.plan("R1", "R2", RouteConstraints.of(avoid=["stairs"]))
    assert plan.status == "unmet" and plan.route is None
    (u,) = plan.unmet
    assert u.constraint == "avoid stairs" and u.relaxable
    assert u.reason == "no route avoids the stairs: level 2 is reachable only through stairs S1"
    with pytest.raises(NoRoute, match="reachable only through stairs S1"):
        pl.route("R1", "R2", RouteConstraints.of(avoid=["stairs"]))


def test_wheelchair_profile_uses_the_lift_and_never_a_narrow_door(tmp_path: Path) -> None:
    pl = Planner(two_floor_map(), cache_dir=tmp_path, profile=PROFILES["wheelchair"])
    assert pl.route("R1", "R2").areas[2:4] == ("E1", "E2")
    narrow = Planner(
        two_floor_map(narrow_lift_door=True),
        cache_dir=tmp_path,
        profile=parse_profile("wheelchair"),
    )
    plan = narrow.plan("R1", "R2")
    assert plan.status == "no_route"  # the profile is not the dispatcher's to relax
    assert {u.constraint for u in plan.unmet} == {"profile wheelchair"}
    assert not any(u.relaxable for u in plan.unmet)
    assert "door e1 (0.60 m)" in plan.message and "stairs S1" in plan.message
    # A narrower robot that takes stairs has a route again; the costs are the planner's own.
    narrow.profile = parse_profile("0.5")
    assert narrow.plan("R1", "R2").status == "ok"


def test_stairless_profile_refuses_a_stairs_goal(tmp_path: Path) -> None:
    pl = Planner(two_floor_map(), cache_dir=tmp_path, profile=PROFILES["wheeled"])
    plan = pl.plan("R1", "S2")
    assert plan.status == "no_route"
    assert plan.message == "the wheeled profile never takes stairs: 'S2' is itself stairs"


def test_via_places_in_order_chain_into_one_route(tmp_path: Path) -> None:
    pl = Planner(strip_map(), cache_dir=tmp_path)
    direct = pl.route("A", "B")
    plan = pl.plan("A", "B", RouteConstraints.of(via=["D"]))
    assert plan.status == "ok" and plan.route is not None and plan.via_areas == ("D",)
    assert "D" in plan.route.areas
    _chained(plan.route)
    two = pl.plan("A", "A", RouteConstraints.of(via=["B", "D"])).route
    assert two is not None
    _chained(two)
    assert two.areas.index("B") < len(two.areas) - 1 - two.areas[::-1].index("D")
    assert two.cost_m > direct.cost_m


def test_via_the_start_area_is_already_passed(tmp_path: Path) -> None:
    pl = Planner(strip_map(), cache_dir=tmp_path)
    plan = pl.plan("A", "B", RouteConstraints.of(via=["A"]))
    assert plan.route == pl.route("A", "B")
    assert plan.via_areas == ()


def test_via_a_dead_end_room_goes_in_and_out_through_its_door(tmp_path: Path) -> None:
    pl = Planner(two_floor_map(), cache_dir=tmp_path)
    plan = pl.plan("H1", "S1", RouteConstraints.of(via=["sofa"]))
    assert plan.route is not None
    assert plan.route.areas == ("H1", "R1", "H1", "S1")
    assert plan.route.passages == ("r1", "r1", "s1")
    _chained(plan.route)


def test_avoided_area_detours_or_is_named(tmp_path: Path) -> None:
    pl = Planner(strip_map(), cache_dir=tmp_path)
    plan = pl.plan("A", "B", RouteConstraints.of(avoid=["C"]))
    assert plan.route is not None and "C" not in plan.route.areas
    pl.invalidate_passage("ad")
    blocked = pl.plan("A", "B", RouteConstraints.of(avoid=["C"]))
    assert blocked.status == "unmet"
    assert blocked.unmet[0].constraint == "avoid C"
    assert "reachable only through C" in blocked.message
    # The goal itself avoided, and a place to pass that is avoided, are named as such.
    assert "'B' is itself avoided" in pl.plan("A", "B", RouteConstraints.of(avoid=["B"])).message
    via = pl.plan("A", "B", RouteConstraints.of(via=["D"], avoid=["C"]))
    assert via.status == "unmet" and "on the way to 'D'" in via.message


def test_no_route_even_without_constraints_keeps_the_planner_message(tmp_path: Path) -> None:
    pl = Planner(strip_map(closed=["ac", "ad"]), cache_dir=tmp_path)
    plan = pl.plan("A", "B", RouteConstraints.of(avoid=["stairs"]))
    assert plan.status == "no_route" and plan.unmet == ()
    with pytest.raises(NoRoute) as exc:
        pl.route("A", "B")
    assert plan.message == exc.value.message


def test_constraints_share_the_cost_cache(tmp_path: Path) -> None:
    m = two_floor_map()
    Planner(m, cache_dir=tmp_path)
    files = sorted(p.name for p in tmp_path.rglob("*") if p.is_file())
    again = Planner(m, cache_dir=tmp_path, profile=PROFILES["wheelchair"])
    assert again.costs.status == "cached"
    again.plan("R1", "R2", RouteConstraints.of(via=["H1"], avoid=["stairs"]))
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file()) == files


def test_townhouse_has_only_stairs_between_floors(tmp_path: Path) -> None:
    pl = Planner(load_map(bundled_map("home_townhouse")), cache_dir=tmp_path)
    plan = pl.plan("kitchen", "bedroom_2", RouteConstraints.of(avoid=["stairs"]))
    assert plan.status == "unmet"
    assert (
        plan.message == "no route avoids the stairs: level 2 is reachable only through stairs ST-1"
    )
    # Avoiding a name that two floors' areas share avoids both.
    plan = pl.plan("kitchen", "bedroom_2", RouteConstraints.of(avoid=["ST-1"]))
    assert plan.status == "unmet" and plan.unmet[0].constraint == "avoid ST-1"


@pytest.fixture(scope="module")
def real(tmp_path_factory: pytest.TempPathFactory) -> Planner:
    return Planner(load_map(MERGE_2), cache_dir=shared_cache(tmp_path_factory))


def test_real_map_avoid_and_via(real: Planner) -> None:
    m = real.map
    start, goal = "E1d-F2-12", "E1c-F2-28"
    base = real.route(start, goal)
    corridor = next(a for a in base.areas[1:-1] if area_has_kind(m.areas[a], "corridor"))
    plan = real.plan(start, goal, RouteConstraints.of(avoid=[corridor]))
    if plan.status == "ok":
        assert plan.route is not None and corridor not in plan.route.areas
    else:
        assert plan.unmet[0].constraint == f"avoid {m.areas[corridor].label}"
    room = next(
        a.id
        for a in m.leaf_areas()
        if a.area_type == "room"
        and a.level == "2"
        and a.id not in base.areas
        and a.name
        and len(m.passages_of(a.id)) >= 1
        and not area_has_kind(a, "corridor")
    )
    via = real.plan(start, goal, RouteConstraints.of(via=[room]))
    assert via.status == "ok" and via.route is not None and room in via.route.areas
    _chained(via.route)
    assert via.route.cost_m >= base.cost_m


def test_area_kinds_and_words() -> None:
    assert area_kind("the lift") == "elevator"
    assert area_kind("Staircase") == "stairs"
    assert area_kind("kitchen") is None
    m = two_floor_map()
    assert area_has_kind(m.areas["S1"], "stairs") and not area_has_kind(m.areas["H1"], "stairs")


@pytest.mark.parametrize(
    ("text", "want"),
    [
        ("wheelchair", PROFILES["wheelchair"]),
        ("wheeled:0.7", RobotProfile("wheeled", 0.7, False)),
        ("0.55", RobotProfile("default", 0.55, True)),
        ("default", RobotProfile()),
    ],
)
def test_parse_profile(text: str, want: RobotProfile) -> None:
    assert parse_profile(text) == want


@pytest.mark.parametrize("text", ["hovercraft", "wheelchair:wide", "-1", "wheeled:0"])
def test_parse_profile_refuses_bad_text(text: str) -> None:
    with pytest.raises(UserError, match="profile"):
        parse_profile(text)


def test_a_place_to_pass_cut_off_by_the_belief_is_unmet_not_no_route(tmp_path: Path) -> None:
    pl = Planner(two_floor_map(), cache_dir=tmp_path)
    pl.invalidate_passage("r1")
    plan = pl.plan("H1", "R2", RouteConstraints.of(via=["R1"]))
    assert plan.status == "unmet"
    (u,) = plan.unmet
    assert u.constraint == "via R1" and u.relaxable
    assert u.reason.startswith("via 'R1': no route from 'H1' to 'R1'")
    pl.invalidate_passage("s1")
    pl.invalidate_passage("e1")
    assert pl.plan("H1", "R2", RouteConstraints.of(via=["R1"])).status == "no_route"
