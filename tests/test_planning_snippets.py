from __future__ import annotations

import math
from pathlib import Path

import pytest
from planning_support import MERGE_2, MapBuilder, shared_cache, strip_map

from haltnav_agent.osmag.parse import load_map
from haltnav_agent.osmag.phrasing import area_phrase
from haltnav_agent.planning import Planner, snippets_from_route
from haltnav_agent.planning.budget import polyline_length
from haltnav_agent.planning.snippets import SnippetContext, through_point


@pytest.fixture
def strip(tmp_path: Path) -> Planner:
    return Planner(strip_map(), cache_dir=tmp_path)


def test_one_snippet_per_passage_plus_the_goal(strip: Planner) -> None:
    m = strip.map
    strip.invalidate_passage("ad")
    r = strip.route("sofa", "fridge")
    snips = snippets_from_route(m, r)
    assert len(snips) == len(r.passages) + 1
    assert [s.index for s in snips] == list(range(len(snips)))
    for s, pid, a, b in zip(snips, r.passages, r.areas, r.areas[1:], strict=False):
        p = m.passages[pid]
        assert s.target_passage == pid and s.passage_segment == p.segment
        assert (s.from_area, s.to_area) == (a, b)
        # The target is past the door: inside the next area, 0.6 m from the door's midpoint.
        assert m.areas[b].contains(s.target.x, s.target.y)
        assert math.dist((s.target.x, s.target.y), p.midpoint) == pytest.approx(0.6)
        assert s.instruction == f"Leave the {a} through the door to the {b}."
    last = snips[-1]
    assert last.target_passage is None and last.to_area == r.areas[-1]
    assert (last.target.x, last.target.y, last.target.level) == r.polyline[-1]
    assert last.instruction == "Go to the fridge in the B."


def test_phrase_and_margins_are_parameters(strip: Planner) -> None:
    r = strip.route((2.0, 1.0, "1"), (1.0, 5.0, "1"))
    seen: list[SnippetContext] = []

    def phrase(ctx: SnippetContext) -> str:
        seen.append(ctx)
        return f"{ctx.kind}:{ctx.from_area.id}->{ctx.to_area.id}"

    snips = snippets_from_route(
        strip.map, r, phrase=phrase, through_margin_m=1.0, arrive_radius=0.3, max_steps=50
    )
    assert [s.instruction for s in snips] == ["passage:C->A", "goal:A->A"]
    assert seen[1].goal is r.goal and seen[0].passage is strip.map.passages["ac"]
    assert snips[0].target.y == pytest.approx(3.0)  # 1 m north of the door at y = 2
    assert all(s.arrive_radius == 0.3 and s.max_steps == 50 for s in snips)
    assert (
        snippets_from_route(strip.map, r)[-1].instruction == "Go to the point (1.0, 5.0) in the A."
    )


def test_through_point_uses_the_route_where_containment_is_ambiguous() -> None:
    mb = MapBuilder().area("A", [(0, 0), (2, 0), (2, 2), (0, 2)])
    mb.area("B", [(2, 0), (4, 0), (4, 2), (2, 2)])
    m = mb.door("d", "A", "B", (2, 0.5), (2, 1.5)).build()
    p = m.passages["d"]
    assert through_point(p, m.areas["B"], 0.5) == pytest.approx((2.5, 1.0))
    assert through_point(p, m.areas["A"], 0.5) == pytest.approx((1.5, 1.0))
    tiny = MapBuilder().area("T", [(2, 0.9), (2.1, 0.9), (2.1, 1.1), (2, 1.1)]).build()
    # Neither side is inside a 10 cm sliver: the next route point decides.
    assert through_point(p, tiny.areas["T"], 0.5, toward=(9.0, 1.0)) == pytest.approx((2.5, 1.0))


def test_real_map_names_and_floor_change(tmp_path_factory: pytest.TempPathFactory) -> None:
    m = load_map(MERGE_2)
    pl = Planner(m, cache_dir=shared_cache(tmp_path_factory))
    r = pl.route("E1d-F2-12", "E1d-F1-12")  # one floor down through the E2 elevators
    snips = snippets_from_route(m, r)
    text = [s.instruction for s in snips]
    assert text[0] == "Leave room E1d-F2-12 through the door to corridor E1d-F2-COR-03."
    assert any(t.startswith("Take the elevator to level 1") for t in text)
    assert snips[0].target.level == "2" and snips[-1].target.level == "1"
    assert area_phrase(m.find_area("E2-P4")) == "elevator E2-P4"


def test_long_real_corridor_leg_gets_a_budget_scaled_with_its_length(
    tmp_path_factory: pytest.TempPathFactory,
) -> None:
    # Issue 13 item 1: a fixed 200 steps ran out 3.8 m short of doors at the end of 40-60 m legs.
    m = load_map(MERGE_2)
    pl = Planner(m, cache_dir=shared_cache(tmp_path_factory))
    r = pl.route("E1d-F1-14", "E1d-F2-14")
    snips = snippets_from_route(m, r)
    by_leg = {s.target_passage: s.max_steps for s in snips}
    corridor = next(leg for leg in r.legs if m.areas[leg.area].label == "E1d-F1-COR-01")
    length = polyline_length(corridor.polyline)
    assert length > 35.0
    assert by_leg[corridor.exit_passage] >= 2.0 * length / 0.25 > 200
    assert min(by_leg.values()) == 200  # short legs keep the old budget
    fixed = snippets_from_route(m, r, max_steps=120)
    assert {s.max_steps for s in fixed} == {120}


def test_dispatcher_and_planner_snippets_share_their_radii(strip: Planner) -> None:
    from haltnav_agent.agent.placement import snippet_through, snippet_to_point
    from haltnav_agent.types import GOAL_ARRIVE_RADIUS_M, PASSAGE_ARRIVE_RADIUS_M

    m = strip.map
    r = strip.route((2.0, 1.0, "1"), (1.0, 5.0, "1"))
    planned = snippets_from_route(m, r)
    door = snippet_through(m, m.passages["ac"], "C", "go")
    assert door.arrive_radius == planned[0].arrive_radius == PASSAGE_ARRIVE_RADIUS_M
    assert door.target == planned[0].target  # same margin past the door
    goal = snippet_to_point(m, (1.0, 5.0, "1"), "A", "go")
    assert goal.arrive_radius == GOAL_ARRIVE_RADIUS_M
    # The planner's goal leg keeps the door radius (its arrive_radius covers every snippet).
    assert planned[-1].arrive_radius == PASSAGE_ARRIVE_RADIUS_M
