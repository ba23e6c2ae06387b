"""Route costs for the grounder: the nearest instance as the robot would walk."""

from __future__ import annotations

import pytest
from planning_support import REAL_MAPS, shared_cache

from haltnav_agent.errors import AmbiguousArea
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.planning.planner import Planner
from haltnav_agent.planning.route_cost import ground_from, route_cost_from
from haltnav_agent.resources import bundled_map


def test_the_toilet_from_bedroom_2_is_the_bathroom_upstairs() -> None:
    # Issue 14: "the toilet" on home_townhouse was refused as ambiguous; the nearest is wanted.
    planner = Planner(load_map(bundled_map("home_townhouse")), use_cache=False)
    g = ground_from(planner, "take me to the toilet", "bedroom_2")
    assert g.status == "resolved" and g.place is not None and g.place.name == "bathroom"
    assert "on this floor" in g.message and "wc" in g.message
    wc = next(c for c in g.candidates if c.place.name == "wc")
    assert wc.cost_m is not None and g.candidates[0].cost_m is not None
    assert g.candidates[0].cost_m < wc.cost_m
    # From the kitchen downstairs it is the wc.
    g = ground_from(planner, "take me to the toilet", "kitchen")
    assert g.place is not None and g.place.name == "wc"


def test_costs_match_the_planner_and_the_start_is_zero() -> None:
    planner = Planner(load_map(bundled_map("office_floor")), use_cache=False)
    cost = route_cost_from(planner, "lobby")
    m = planner.map
    assert cost(m.find_area("lobby").id) == 0.0
    far, near = m.find_area("office_301").id, m.find_area("server_room").id
    assert cost(far) is not None and cost(near) is not None
    assert cost(near) < cost(far) <= planner.route("lobby", "office_301").cost_m  # type: ignore[operator]


def test_a_start_must_be_one_place() -> None:
    planner = Planner(load_map(bundled_map("office_floor")), use_cache=False)
    with pytest.raises(AmbiguousArea):
        ground_from(planner, "the toilet", "whiteboard")


@pytest.mark.parametrize(
    ("name", "start"),
    [
        ("shanghaitech_merge_2.fixid.osm", "E1d-F2-05"),
        ("shanghaitech_merge_v1.semantic.osm", "E1d-F2-05"),
    ],
)
def test_take_me_to_the_toilet_grounds_on_both_real_maps(
    tmp_path_factory: pytest.TempPathFactory, name: str, start: str
) -> None:
    # Issue 13 item 6: the real files name restrooms WR / MR (and tag room=toilet in one).
    m = load_map(REAL_MAPS / name)
    planner = Planner(m, cache_dir=shared_cache(tmp_path_factory))
    g = ground_from(planner, "take me to the toilet", start)
    assert g.status == "resolved" and g.place is not None, g.message
    assert g.place.name.startswith("E1d-F2-") and g.place.name.endswith(("WR", "MR"))
    assert g.message.startswith("the nearest restroom") and "on this floor" in g.message
