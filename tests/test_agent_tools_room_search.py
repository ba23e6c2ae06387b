"""Object goals through the dispatcher's tools: rooms to search, the goal list, search mode."""

from __future__ import annotations

import pytest

from haltnav_agent.agent.compose import build_sim_session
from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.events import RoomSearched
from haltnav_agent.agent.tools import (
    DispatchOutput,
    FindPlacesOutput,
    SetGoalOutput,
    make_toolbox,
)
from haltnav_agent.messages import ToolCall, ToolResultMessage
from haltnav_agent.testing import ScriptedLLM

BOX = make_toolbox()
KITCHEN, BATHROOM = "-200003", "-200005"  # home_studio_loft: the fridge is in the kitchen area


@pytest.fixture(scope="module")
def hidden():  # type: ignore[no-untyped-def]
    opts = {"width": 96, "height": 72}
    return build_sim_session(
        "home_studio_loft", llm=ScriptedLLM([]), monitor="none", hide_objects=True,
        sim_options=opts,
    )  # fmt: skip


def context(session, start: str) -> NavContext:  # type: ignore[no-untyped-def]
    session.planner.reset_belief(record=False)
    return session.navigator.open_context(start=start)


def call(ctx: NavContext, name: str, **args: object) -> ToolResultMessage:
    return BOX.execute(ctx, ToolCall(id=f"c_{name}", name=name, arguments=args))


def out(msg: ToolResultMessage):  # type: ignore[no-untyped-def]
    return BOX.output_of(msg)


def search(ctx: NavContext) -> ToolResultMessage:
    return call(
        ctx, "dispatch_snippet", instruction="search", goal="goal", mode="search", object="fridge"
    )


def test_find_places_lists_rooms_to_search_for_a_hidden_object(hidden) -> None:
    ctx = context(hidden, "living_area")
    found = out(call(ctx, "find_places", query="find the fridge", k=1))
    assert isinstance(found, FindPlacesOutput) and found.search_object == "fridge"
    areas = [c.area for c in found.candidates]
    # The prior's kitchen first; every other room after it (k does not trim a search).
    assert areas[0] == KITCHEN and set(areas) == {a.id for a in hidden.map.leaf_areas()}
    assert all(c.object == "fridge" for c in found.candidates)
    assert "search" in found.to_text() and "mode='search'" in found.to_text()


def test_a_mapped_object_is_a_place_not_a_search() -> None:
    mapped = build_sim_session("home_studio_loft", llm=ScriptedLLM([]), monitor="none")
    ctx = mapped.navigator.open_context(start="living_area")
    found = out(call(ctx, "find_places", query="find the fridge"))
    assert found.search_object is None and found.candidates[0].object == "fridge"


def test_set_goal_takes_the_rooms_in_order_as_a_search(hidden) -> None:
    ctx = context(hidden, "living_area")
    found = out(call(ctx, "find_places", query="find the fridge"))
    refs = [c.ref for c in found.candidates]
    goal = out(call(ctx, "set_goal", candidates=refs))
    assert isinstance(goal, SetGoalOutput) and goal.search_object == "fridge"
    assert goal.area == KITCHEN and goal.alternatives == [c.name for c in found.candidates[1:]]
    assert ctx.goal is not None and ctx.goal.search_object == "fridge"
    route = call(ctx, "get_route", goal="goal")
    assert out(route).search_object == "fridge"


def test_a_search_that_finds_the_object_stops_beside_it_and_writes_the_belief(hidden) -> None:
    ctx = context(hidden, "kitchen_area")
    found = out(call(ctx, "find_places", query="find the fridge"))
    call(ctx, "set_goal", candidates=[c.ref for c in found.candidates])
    early = call(ctx, "finish", success=True)
    assert early.is_error and "not been found" in early.content
    res = out(search(ctx))
    assert isinstance(res, DispatchOutput) and res.search == "found", res.reason
    assert res.distance_m is not None and res.distance_m <= 1.0 and res.at_goal
    (seen,) = hidden.planner.belief.entries()
    assert (seen.kind, seen.target) == ("object_seen", f"{KITCHEN}|fridge")
    assert ctx.object_position is not None and ctx.snippet_results[-1].stop_called
    assert not call(ctx, "finish", success=True).is_error


def test_not_found_ends_the_snippet_and_moves_the_goal_to_the_next_room(hidden) -> None:
    ctx = context(hidden, "bathroom")
    found = out(call(ctx, "find_places", query="find the fridge"))
    by_area = {c.area: c.ref for c in found.candidates}
    call(ctx, "set_goal", candidates=[by_area[BATHROOM], by_area[KITCHEN]])
    events: list[RoomSearched] = []
    ctx.events.subscribe(lambda e: events.append(e) if isinstance(e, RoomSearched) else None)
    res = out(search(ctx))
    assert res.search == "not_found" and res.status == "arrived" and res.steps > 0
    assert res.next_candidate == "kitchen_area" and ctx.goal.area_id == KITCHEN
    assert "no fridge in bathroom" in res.reason and "NOT FOUND" in res.to_text()
    assert events[0].describe() == "not in bathroom, trying kitchen_area"
    assert hidden.planner.belief.entries() == []
    assert call(ctx, "finish", success=True).is_error  # nothing found yet
    # Searching the goal room from elsewhere is refused: route there first.
    again = search(ctx)
    assert again.is_error and "get_route" in again.content


def test_the_last_room_not_found_leaves_no_candidate(hidden) -> None:
    ctx = context(hidden, "bathroom")
    found = out(call(ctx, "find_places", query="find the fridge"))
    bathroom = next(c.ref for c in found.candidates if c.area == BATHROOM)
    call(ctx, "set_goal", candidates=[bathroom])
    res = out(search(ctx))
    assert res.search == "not_found" and res.next_candidate is None
    assert "finish with success=false" in res.to_text()


def test_search_mode_needs_a_detector(hidden) -> None:
    ctx = context(hidden, "kitchen_area")
    ctx.detector = None
    res = call(ctx, "dispatch_snippet", instruction="x", goal="goal", mode="search", object="tv")
    assert res.is_error and "detector" in res.content


def test_guided_turns_offer_the_room_list_then_the_search(hidden) -> None:
    from haltnav_agent.agent.gating import guide_turn

    ctx = context(hidden, "kitchen_area")
    listed = call(ctx, "find_places", query="find the fridge")
    refs = tuple(c.ref for c in out(listed).candidates)
    g = guide_turn(ctx, [listed], BOX)
    assert "set_goal" in g.tools and g.allowed_values["candidates"] == refs
    assert g.drop["set_goal"] == ("place",)
    # The list's items take the refs as their enum.
    spec = next(t for t in BOX.tools if t.name == "set_goal").render(
        {"candidates": refs}, drop=("place",), enums=True
    )
    assert spec.parameters["properties"]["candidates"]["anyOf"][0]["items"]["enum"] == list(refs)
    call(ctx, "set_goal", candidates=list(refs))
    route = call(ctx, "get_route", goal="goal")
    g = guide_turn(ctx, [route], BOX)
    assert g.tools[0] == "dispatch_snippet"
    assert {k: g.allowed_values[k] for k in ("goal", "mode", "object")} == {
        "goal": ("goal",),
        "mode": ("search",),
        "object": ("fridge",),
    }


def test_rooms_beyond_the_list_are_listed_again_without_those_searched(
    hidden, monkeypatch: pytest.MonkeyPatch
) -> None:
    from haltnav_agent.agent.tools import find_places

    monkeypatch.setattr(find_places, "MAX_CANDIDATES", 2)
    ctx = context(hidden, "bathroom")
    first = out(call(ctx, "find_places", query="find the fridge"))
    assert len(first.candidates) == 2 and first.unlisted == 2
    bathroom = next(c.ref for c in first.candidates if c.area == BATHROOM)
    call(ctx, "set_goal", candidates=[bathroom])
    res = out(search(ctx))
    assert res.search == "not_found" and res.next_candidate is None and res.rooms_left == 2
    assert "find_places again" in res.to_text()
    again = out(call(ctx, "find_places", query="find the fridge"))
    assert BATHROOM not in [c.area for c in again.candidates] and again.unlisted == 1
