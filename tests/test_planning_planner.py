from __future__ import annotations

import math
from pathlib import Path

import pytest
from planning_support import MERGE_2, shared_cache, strip_map

from haltnav_agent.errors import NoRoute, UnknownPassage
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.planning import Planner, Route

# Two rooms on different wings of level 2 of the real map (E1d and E1c).
WING_A, WING_B = "E1d-F2-12", "E1c-F2-28"


@pytest.fixture(scope="module")
def real_map() -> OsmAGMap:
    return load_map(MERGE_2)


@pytest.fixture(scope="module")
def real_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return shared_cache(tmp_path_factory)


@pytest.fixture
def real(real_map: OsmAGMap, real_cache: Path) -> Planner:
    return Planner(real_map, cache_dir=real_cache)


@pytest.fixture
def strip(tmp_path: Path) -> Planner:
    return Planner(strip_map(), cache_dir=tmp_path)


def _polyline_length(r: Route) -> float:
    return sum(math.dist(a[:2], b[:2]) for a, b in zip(r.polyline, r.polyline[1:], strict=False))


def _check_route(pl: Planner, r: Route) -> None:
    m = pl.map
    assert r.status == "ok"
    assert len(r.areas) == len(r.passages) + 1 == len(r.legs)
    for k, pid in enumerate(r.passages):
        assert set(m.passages[pid].areas) == {r.areas[k], r.areas[k + 1]}
        assert r.legs[k].exit_passage == pid and r.legs[k + 1].entry_passage == pid
    assert r.cost_m == pytest.approx(sum(leg.cost_m for leg in r.legs))
    # The polyline is simplified to within a cell, so it is a little shorter than the cost.
    assert 0.95 * r.cost_m <= _polyline_length(r) <= r.cost_m + 1e-6


def test_route_between_wings_of_the_real_map(real: Planner) -> None:
    m = real.map
    r = real.route(WING_A, WING_B)
    _check_route(real, r)
    names = [m.areas[a].label for a in r.areas]
    assert names[0] == WING_A and names[-1] == WING_B
    assert any("E1d" in n for n in names) and any("E1c" in n or "E1a" in n for n in names)
    straight = math.dist(m.find_area(WING_A).centroid, m.find_area(WING_B).centroid)
    assert straight <= r.cost_m <= 3 * straight
    assert r.fallback_edges == 0
    assert all(pt[2] == "2" for pt in r.polyline)


def test_blocking_a_passage_detours_or_fails(real: Planner) -> None:
    base = real.route(WING_A, WING_B)
    outcomes = set()
    for pid in base.passages:
        real.invalidate_passage(pid, "person in doorway")
        try:
            alt = real.route(WING_A, WING_B)
        except NoRoute as exc:
            assert pid in exc.message and exc.blocked == (pid,)
            assert 0 < exc.reachable_areas < len(real.map.areas)
            outcomes.add("no_route")
        else:
            assert pid not in alt.passages and alt.passages != base.passages
            assert alt.cost_m >= base.cost_m - 1e-9
            _check_route(real, alt)
            outcomes.add("detour")
        real.restore_passage(pid)
        assert real.route(WING_A, WING_B).passages == base.passages
    assert outcomes == {"detour", "no_route"}  # both kinds occur on this route


def test_block_area_and_restore(real: Planner) -> None:
    base = real.route(WING_A, WING_B)
    middle = base.areas[len(base.areas) // 2]
    real.block_area(middle, "wet floor")
    try:
        alt = real.route(WING_A, WING_B)
        assert middle not in alt.areas
    except NoRoute as exc:
        assert real.map.areas[middle].label in exc.message
    assert middle in real.belief.blocked_areas
    assert real.restore_area(middle) is True
    assert real.route(WING_A, WING_B).cost_m == pytest.approx(base.cost_m)
    with pytest.raises(NoRoute, match="goal area .* is blocked"):
        real.block_area(WING_B)
        real.route(WING_A, WING_B)
    real.reset_belief()
    assert not real.belief.blocked_areas and real.belief.history[-1].kind == "reset"


def test_updates_are_incremental(real: Planner) -> None:
    graph, costs = real.graph, real.costs
    r = real.route(WING_A, WING_B)
    real.invalidate_passage(r.passages[1])
    real.route(WING_A, WING_B)
    assert real.graph is graph and real.costs is costs  # nothing rebuilt


def test_cached_load(real_map: OsmAGMap, real_cache: Path, real: Planner) -> None:
    again = Planner(real_map, cache_dir=real_cache)
    assert again.costs.status == "cached"
    assert again.route(WING_A, WING_B).cost_m == pytest.approx(real.route(WING_A, WING_B).cost_m)


def test_goal_in_another_component(real: Planner) -> None:
    # The F2-* rooms open only onto a corridor missing from the file ("out1" placeholders).
    isolated = next(
        a.id
        for a in real.map.leaf_areas()
        if a.name and a.name.startswith("F2-") and a.level == "2"
    )
    with pytest.raises(NoRoute, match="another component"):
        real.route(WING_A, isolated)


def test_corridor_cost_is_its_length(strip: Planner) -> None:
    r = strip.route((1.5, 1.0, "1"), (11.0, 1.0, "1"))
    assert r.areas == ("C",) and r.passages == ()
    assert r.cost_m == pytest.approx(9.5, abs=0.15)
    assert r.polyline[0][:2] == (1.5, 1.0) and r.polyline[-1][:2] == (11.0, 1.0)


def test_parallel_doors_and_pair_blocking(strip: Planner) -> None:
    near = (10.5, 1.0, "1")  # in C, between B's two doors
    assert strip.route(near, "B").passages == ("bc1",)
    strip.invalidate_passage("bc1")
    assert strip.route(near, "B").passages == ("bc2",)  # the parallel door
    strip.reset_belief()
    a_to_b = strip.route("A", "B")
    assert a_to_b.areas[1] in ("C", "D")
    # Forbid moving between A's door and B's doors inside C and between the doors of D.
    strip.block_pair("C", "ac", "bc1")
    strip.block_pair("C", "ac", "bc2")
    strip.block_pair("D", "ad", "db")
    r2 = strip.route("A", "B")
    assert r2.passages in (("ac", "dc", "db"), ("ad", "dc", "bc1"), ("ad", "dc", "bc2"))
    assert strip.restore_pair("D", "db", "ad") is True
    with pytest.raises(UnknownPassage):
        strip.block_pair("C", "ac", "ad")  # ad is not a door of C


def test_no_route_message_names_the_closed_doors(strip: Planner) -> None:
    strip.invalidate_passage("ac", "locked")
    strip.invalidate_passage("ad", "locked")
    with pytest.raises(NoRoute) as info:
        strip.route("B", "A")
    exc = info.value
    assert "ac" in exc.message and "ad" in exc.message
    assert exc.reachable_areas == 3 and set(exc.blocked) == {"ac", "ad"}
    assert "3 area(s) are reachable" in exc.message


def test_closed_in_file_starts_closed(tmp_path: Path) -> None:
    pl = Planner(strip_map(closed=["ac", "ad"]), cache_dir=tmp_path)
    assert pl.belief.closed["ac"].source == "map"
    with pytest.raises(NoRoute):
        pl.route("C", "A")
    assert pl.restore_passage("ac") is True
    assert pl.route("C", "A").passages == ("ac",)
    pl.reset_belief()
    assert set(pl.belief.closed) == {"ac", "ad"}


def test_planner_is_a_route_planner_and_probes_leave_the_belief_alone() -> None:
    from haltnav_agent.planning.route import RoutePlanner, detour_exists
    from haltnav_agent.resources import bundled_map

    pl = Planner(load_map(bundled_map("home_apartment")), use_cache=False)
    assert isinstance(pl, RoutePlanner)
    before = pl.route("living_room", "study")
    # The living room's hallway door has a detour through the kitchen; the study has one door.
    assert before.passages == ("-200009", "-200012")
    assert detour_exists(pl, "-200009", "living_room", "study")
    assert not detour_exists(pl, "-200012", "living_room", "study")
    assert not pl.belief.closed
    assert pl.route("living_room", "study").passages == before.passages


def _shifted(m: OsmAGMap, d: float) -> OsmAGMap:
    """``m`` with every coordinate moved by ``d`` metres in x and y (projection round-off)."""
    from dataclasses import replace

    areas = {
        aid: replace(a, polygon=tuple((x + d, y + d) for x, y in a.polygon))
        for aid, a in m.areas.items()
    }
    passages = {
        pid: replace(p, segment=tuple((x + d, y + d) for x, y in p.segment))  # type: ignore[arg-type]
        for pid, p in m.passages.items()
    }
    return replace(m, areas=areas, passages=passages)


@pytest.mark.parametrize("d", [-3e-7, 2e-7, 4e-7])
def test_routes_do_not_depend_on_sub_millimetre_coordinate_noise(d: float) -> None:
    # The bundled maps are drawn on a 0.1 m raster, so their walls and doors lie on cell edges,
    # where float round-off decides the side. The cassette episode's first route, for one.
    from haltnav_agent.resources import bundled_map

    m = load_map(bundled_map("home_apartment"))
    noisy = _shifted(m, d)
    assert noisy.content_hash == m.content_hash  # the cost cache would not tell them apart
    a = Planner(m, use_cache=False).route("living_room", "master_bedroom")
    b = Planner(noisy, use_cache=False).route("living_room", "master_bedroom")
    assert (a.cost_m, a.passages, a.polyline) == (b.cost_m, b.passages, b.polyline)
    assert [leg.cost_m for leg in a.legs] == [leg.cost_m for leg in b.legs]


def test_planner_refuses_an_area_over_the_grid_budget(tmp_path: Path) -> None:
    from planning_support import move_one_vertex

    from haltnav_agent.errors import MapError

    moved = tmp_path / "moved.osm"
    aid, _ = move_one_vertex(MERGE_2, moved)
    with pytest.raises(MapError) as info:
        Planner(load_map(moved), use_cache=False)
    assert info.value.element_id == aid
    # A raised budget is honoured (checked on a small map so the test stays small).
    with pytest.raises(MapError, match="over the budget of 1,000"):
        Planner(strip_map(), use_cache=False, max_grid_cells=1000)
