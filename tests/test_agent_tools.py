"""The navigation tools: grounded goals carried as places, typed results, ids by signature."""

from __future__ import annotations

import pytest

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.events import GoalSet, SnippetDispatched
from haltnav_agent.agent.factory import build_sim_session
from haltnav_agent.agent.prompts import PromptSet
from haltnav_agent.agent.runner import resolve_start
from haltnav_agent.agent.toolkit import IdOf, ToolError
from haltnav_agent.agent.tools import (
    HALT_RULE,
    NAV_TOOLS,
    DispatchOutput,
    FindPlacesOutput,
    HaltRule,
    RouteOutput,
    SetGoalOutput,
    commit_goal,
    make_toolbox,
)
from haltnav_agent.agent.tools.ids import allowed_values
from haltnav_agent.messages import ToolCall, ToolResultMessage, message_adapter
from haltnav_agent.testing import ScriptedLLM

BOX = make_toolbox()


@pytest.fixture(scope="module")
def session():  # type: ignore[no-untyped-def]
    return build_sim_session("home_apartment", llm=ScriptedLLM([]), monitor="none")


def context(session, start: str = "study") -> NavContext:  # type: ignore[no-untyped-def]
    session.planner.reset_belief(record=False)
    return session.navigator.open_context(start=start)


def call(ctx: NavContext, name: str, **args: object) -> ToolResultMessage:
    return BOX.execute(ctx, ToolCall(id=f"c_{name}", name=name, arguments=args))


def test_the_route_goes_to_the_grounded_place_as_it_is(session) -> None:
    ctx = context(session)
    goal = commit_goal(ctx, "kitchen")
    res = call(ctx, "get_route", goal="kitchen")
    assert not res.is_error and ctx.last_route is not None
    # The planner got the episode's grounded place, not a point to ground again.
    assert ctx.last_route.goal is goal.place
    assert ctx.last_route.areas[-1] == goal.area_id


def test_other_words_for_the_same_place_keep_the_goal(session) -> None:
    ctx = context(session)
    goal = commit_goal(ctx, "kitchen")
    call(ctx, "get_route", goal="the kitchen")
    assert ctx.goal is goal
    call(ctx, "get_route", goal="the fridge in the kitchen")
    assert ctx.goal is not goal and ctx.goal is not None
    assert ctx.goal.object_name == "fridge" and ctx.goal.area_id == goal.area_id


def test_get_route_takes_the_goal_keyword_its_enum_offers(session) -> None:
    ctx = context(session)
    res = call(ctx, "get_route", goal="goal")
    assert res.is_error and "no episode goal yet" in res.content
    commit_goal(ctx, "kitchen")
    assert "goal" in allowed_values(ctx, NAV_TOOLS)["goal"]
    res = call(ctx, "get_route", goal="goal")
    assert not res.is_error and isinstance(res.output, RouteOutput)


def test_last_leg_ends_in_the_grounded_goal_area(session) -> None:
    ctx = context(session, start="kitchen")
    goal = commit_goal(ctx, "fridge")
    seen: list[SnippetDispatched] = []
    ctx.events.subscribe(lambda ev: seen.append(ev) if isinstance(ev, SnippetDispatched) else None)
    res = call(ctx, "dispatch_snippet", instruction="Go to the fridge.", goal="goal")
    assert isinstance(res.output, DispatchOutput)
    assert seen and seen[0].to_area == goal.area_id


def test_a_start_may_be_an_object(session) -> None:
    m = session.map
    place = resolve_start(m, "fridge")
    obs = session.navigator.start_at(place)
    assert m.area_at(obs.pose.x, obs.pose.y, obs.pose.level).id == m.find_area("kitchen").id


def test_results_keep_their_type_and_serialise_only_as_data(session) -> None:
    ctx = context(session)
    commit_goal(ctx, "kitchen")
    res = call(ctx, "get_route", goal="kitchen")
    assert isinstance(res.output, RouteOutput) and res.output.next_passage
    assert res.data == res.output.model_dump(mode="json")
    wire = message_adapter.dump_python([res], mode="json")[0]
    assert "output" not in wire
    again = message_adapter.validate_python([wire])[0]
    assert isinstance(again, ToolResultMessage) and again.output is None
    # A transcript rebuilt from JSON still reads as typed results.
    assert BOX.output_of(again) == res.output
    err = call(ctx, "get_route", goal="the swimming pool")
    assert err.is_error and isinstance(err.output, ToolError) and err.output.tool == "get_route"
    assert err.data == {"status": "error", "error": err.output.error}
    rebuilt = message_adapter.validate_python(message_adapter.dump_python([err], mode="json"))[0]
    assert BOX.output_of(rebuilt) == err.output


def test_id_arguments_are_declared_by_type() -> None:
    tools = {t.name: t for t in NAV_TOOLS}
    assert tools["dispatch_snippet"].id_args == {
        "target_passage": IdOf("passage"),
        "goal": IdOf("place", ("goal",)),
        "object": IdOf("object"),
    }
    # A list of refs declared as ids as a whole.
    assert tools["set_goal"].id_args["candidates"] == IdOf("candidate")
    assert set(tools["block_passage_pair"].id_args) == {"area_id", "from_passage", "to_passage"}
    assert tools["finish"].id_args == {}


def test_allowed_values_from_signatures_match_the_old_table(session) -> None:
    ctx = context(session)
    commit_goal(ctx, "the fridge in the kitchen")
    m = ctx.map
    passages = tuple(m.passages)
    areas = tuple(dict.fromkeys(a.name or a.id for a in m.leaf_areas()))
    goals = ("the fridge in the kitchen", *areas, *sorted(m.object_index))
    # The table loop.py wrote by argument name before ids were declared by type.
    assert allowed_values(ctx, NAV_TOOLS) == {
        "target_passage": passages,
        "passage_id": passages,
        "from_passage": passages,
        "to_passage": passages,
        "center": ("robot", *areas),
        "area_id": areas,
        "goal": ("goal", *dict.fromkeys(goals)),
        # set_goal's place: the refs find_places listed (none yet), then areas and objects.
        "place": (*areas, *sorted(m.object_index)),
        "candidates": (*areas, *sorted(m.object_index)),
        # dispatch_snippet's object in a search: the map's objects (no search goal yet).
        "object": tuple(sorted(m.object_index)),
    }


def test_enums_are_rendered_only_when_asked(session) -> None:
    tool = next(t for t in NAV_TOOLS if t.name == "dispatch_snippet")
    values = {"target_passage": ("p1", "p2")}
    assert tool.render(values) == tool.spec
    narrowed = tool.render(values, drop=("goal",), enums=True)
    props = narrowed.parameters["properties"]
    assert props["target_passage"]["enum"] == ["p1", "p2"] and "goal" not in props
    assert "target_passage" in narrowed.parameters["required"]


def test_the_halt_rule_is_stated_from_one_place() -> None:
    system = PromptSet().system
    for sentence in HALT_RULE.prompt_values().values():
        assert sentence in system
    assert "$" not in system
    halted = DispatchOutput(status="halted", passage="p1", halt_kind="visual", reason="door")
    assert halted.to_text().endswith(HALT_RULE.hint)
    assert "retry it twice" in HaltRule(collision_retries=2).prompt_values()["collision_halt_rule"]


def _halt(kind: str, **ev: float) -> DispatchOutput:
    return DispatchOutput(
        status="halted", passage="p2", halt_kind=kind, reason="x", area="a", evidence=ev
    )


def test_halt_rule_answers() -> None:
    rule = HaltRule()
    common = {"entry": "p1", "pair_blocked": False, "can_retry": True}
    visual = rule.answer(_halt("visual"), "p2", tries=1, **common)  # type: ignore[arg-type]
    assert visual is not None and visual.tool == "invalidate_passage"
    mid = _halt("visual", nearest_obstacle_m=1.0, passage_distance_m=4.0)
    pair = rule.answer(mid, "p2", tries=1, **common)  # type: ignore[arg-type]
    assert pair is not None and pair.tool == "block_passage_pair"
    assert pair.arguments == {
        "area_id": "a",
        "from_passage": "p1",
        "to_passage": "p2",
        "reason": "x",
    }
    again = rule.answer(mid, "p2", tries=1, entry="p1", pair_blocked=True, can_retry=True)
    assert again is not None and again.tool == "invalidate_passage"
    retry = rule.answer(_halt("collision"), "p2", tries=1, **common)  # type: ignore[arg-type]
    assert retry is not None and retry.tool == "dispatch_snippet" and retry.arguments is None
    spent = rule.answer(_halt("collision"), "p2", tries=2, **common)  # type: ignore[arg-type]
    assert spent is not None and spent.tool == "invalidate_passage"
    assert rule.answer(_halt("collision"), None, tries=2, **common) is None  # type: ignore[arg-type]


# ---- grounding by the dispatcher: find_places and set_goal --------------------------------


@pytest.fixture(scope="module")
def townhouse():  # type: ignore[no-untyped-def]
    # Two floors with a toilet on each: the facility a person means is the nearer one.
    return build_sim_session("home_townhouse", llm=ScriptedLLM([]), monitor="none")


def test_find_places_ranks_equal_candidates_nearest_first(townhouse) -> None:
    tops = []
    for start in ("bedroom_2", "kitchen"):
        ctx = context(townhouse, start)
        out = BOX.output_of(call(ctx, "find_places", query="take me to the toilet"))
        assert isinstance(out, FindPlacesOutput) and len(out.candidates) >= 2
        best = out.candidates[0]
        ties = [c for c in out.candidates if c.score == best.score]
        assert len(ties) >= 2 and all(c.cost_m is not None for c in ties)
        assert best.cost_m == min(c.cost_m for c in ties if c.cost_m is not None)
        assert best.object == "toilet" and any("object" in w for w in best.why)
        tops.append(best.area)
    # Ranked by the route from the robot, not by map order: another start, another toilet.
    assert tops[0] != tops[1]


def test_find_places_grounds_from_where_the_robot_stands(townhouse) -> None:
    from haltnav_agent.planning.route_cost import route_cost_from

    # One cost source for every caller (the planner's one-search costs to the nearest door),
    # and the robot's own area reads "downstairs": the nearer toilet upstairs is not it.
    ctx = context(townhouse, "bedroom_2")
    out = BOX.output_of(call(ctx, "find_places", query="the toilet downstairs"))
    assert isinstance(out, FindPlacesOutput) and out.status == "resolved"
    best = out.candidates[0]
    assert best.name == "wc" and best.level == "1"
    p = ctx.pose
    cost = route_cost_from(townhouse.planner, (p.x, p.y, p.level))(best.area)
    assert cost is not None and best.cost_m == pytest.approx(cost, abs=0.01)


def test_set_goal_grounds_words_it_was_not_listed_from_where_the_robot_stands(townhouse) -> None:
    # Without the robot's area "downstairs" meant nothing, and the nearer toilet upstairs won.
    ctx = context(townhouse, "bedroom_2")
    out = BOX.output_of(call(ctx, "set_goal", place="the toilet downstairs"))
    assert isinstance(out, SetGoalOutput) and out.name == "wc" and out.level == "1"
    assert ctx.goal is not None and ctx.goal.place.area_ids == (out.area,)


def test_set_goal_takes_a_listed_ref_as_listed(session) -> None:
    ctx = context(session)
    found = BOX.output_of(call(ctx, "find_places", query="take me to the fridge", k=3))
    assert isinstance(found, FindPlacesOutput) and found.status == "resolved"
    ref = found.candidates[0].ref
    out = BOX.output_of(call(ctx, "set_goal", place=ref))
    assert isinstance(out, SetGoalOutput) and out.object == "fridge"
    assert ctx.goal is not None and ctx.goal.place is ctx.candidates[ref]
    # get_route works from the committed goal, and keeps the object for the last leg.
    route = BOX.output_of(call(ctx, "get_route", goal="goal"))
    assert isinstance(route, RouteOutput) and route.status == "ok"
    assert route.goal_object == "fridge" and route.areas[-1] == out.area


def test_set_goal_refuses_a_ref_it_cannot_place_and_lists_the_refs(session) -> None:
    ctx = context(session)
    call(ctx, "find_places", query="kitchen")
    bad = call(ctx, "set_goal", place="the swimming pool")
    assert bad.is_error and "'kitchen'" in bad.content and ctx.goal is None
    both = call(ctx, "set_goal", place="kitchen", candidates=["kitchen"])
    assert both.is_error and "exactly one of place or candidates" in both.content


def test_get_route_without_a_goal_says_to_ground_first(session) -> None:
    ctx = context(session)
    out = call(ctx, "get_route", goal="goal")
    assert out.is_error and "find_places" in out.content and "set_goal" in out.content


def test_candidates_are_tried_in_turn_when_one_cannot_be_reached(session) -> None:
    ctx = context(session, "study")
    out = BOX.output_of(call(ctx, "set_goal", candidates=["kitchen", "bathroom"]))
    assert isinstance(out, SetGoalOutput) and out.alternatives == ["bathroom"]
    kitchen = ctx.goal.area_id if ctx.goal is not None else ""
    for p in session.map.passages_of(kitchen):
        session.planner.invalidate_passage(p.id, "test: the kitchen is shut")
    route = BOX.output_of(call(ctx, "get_route", goal="goal"))
    assert isinstance(route, RouteOutput) and route.status == "ok"
    assert ctx.goal is not None and ctx.goal.place.name == "bathroom"
    assert "no route to kitchen" in route.message and not ctx.goal.alternatives
    events = [e for e in ctx.events.log if isinstance(e, GoalSet)]
    assert [e.name for e in events] == ["kitchen", "bathroom"]


def test_history_lines_name_the_area_not_its_id(session) -> None:
    ctx = context(session)
    commit_goal(ctx, "kitchen")
    route = BOX.output_of(call(ctx, "get_route", goal="goal"))
    assert isinstance(route, RouteOutput) and route.next_passage is not None
    call(ctx, "dispatch_snippet", instruction="Go.", target_passage=route.next_passage)
    line = ctx.history_text()
    area = ctx.robot_area()
    assert area is not None and session.map.areas[area].label != area
    assert f"now in {session.map.areas[area].label}" in line and area not in line


def test_a_visual_halt_from_a_room_the_passage_does_not_touch_is_not_acted_on(session) -> None:
    from haltnav_agent.agent.tools.dispatch_snippet import _strayed
    from haltnav_agent.types import Halt

    # fixid's F1-24: on the way to the goal room's door the policy turned into the room beside
    # it; from there the door is behind a wall, and invalidating it cut the goal off.
    ctx = context(session)
    m = ctx.map
    door = next(p for p in m.passages.values() if p.name == "hallway/study")
    beside = next(a.id for a in m.leaf_areas() if a.id not in door.areas and a.area_type == "room")
    seen = Halt(halt_kind="visual", reason="depth: blocked", score=0.0, passage=door.id)
    why = _strayed(ctx, seen, door.id, beside)
    assert why is not None and m.areas[beside].label in why and door.id in why
    for area in door.areas:  # from either side of the door, the halt is about it
        assert _strayed(ctx, seen, door.id, area) is None
    bumps = Halt(halt_kind="collision", reason="3 collisions", score=3.0, passage=door.id)
    assert _strayed(ctx, bumps, door.id, beside) is None  # bumps are evidence wherever
