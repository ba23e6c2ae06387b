"""get_route's constraints: places to pass in order, areas and kinds to avoid, and why not."""

from __future__ import annotations

import pytest
from planning_support import two_floor_map

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.events import SnippetDispatched
from haltnav_agent.agent.factory import build_sim_session
from haltnav_agent.agent.tools import DispatchOutput, RouteOutput, make_toolbox, set_goal
from haltnav_agent.errors import UnknownArea
from haltnav_agent.messages import ToolCall, ToolResultMessage
from haltnav_agent.planning.constraints import PROFILES, RouteConstraints
from haltnav_agent.testing import ScriptedLLM

BOX = make_toolbox()


def call(ctx: NavContext, name: str, **args: object) -> ToolResultMessage:
    return BOX.execute(ctx, ToolCall(id=f"c_{name}", name=name, arguments=args))


def route(ctx: NavContext, **args: object) -> RouteOutput:
    res = call(ctx, "get_route", **args)
    assert not res.is_error, res.content
    assert isinstance(res.output, RouteOutput)
    return res.output


@pytest.fixture(scope="module")
def apartment():  # type: ignore[no-untyped-def]
    return build_sim_session("home_apartment", llm=ScriptedLLM([]), monitor="none")


@pytest.fixture(scope="module")
def townhouse():  # type: ignore[no-untyped-def]
    return build_sim_session("home_townhouse", llm=ScriptedLLM([]), monitor="none")


@pytest.fixture(scope="module")
def two_floors():  # type: ignore[no-untyped-def]
    return build_sim_session(two_floor_map(), llm=ScriptedLLM([]), monitor="none")


def context(session, start: str) -> NavContext:  # type: ignore[no-untyped-def]
    session.planner.reset_belief(record=False)
    session.planner.profile = PROFILES["default"]
    return session.navigator.open_context(start=start)


def test_via_is_passed_once_and_then_dropped(apartment) -> None:
    ctx = context(apartment, "study")
    plain = route(ctx, goal="kitchen")
    assert "bathroom" not in plain.area_names
    out = route(ctx, goal="kitchen", via=["bathroom"])
    assert out.area_names[:4] == ["study", "hallway", "bathroom", "hallway"]
    assert out.via == ["bathroom"] and "passing bathroom" in out.to_text()
    for _ in range(3):
        done = call(ctx, "dispatch_snippet", instruction="go", target_passage=out.next_passage)
        assert isinstance(done.output, DispatchOutput) and done.output.status == "arrived"
        if done.output.area_name == "bathroom":
            break
        # The same via again (as a dispatcher repeats it) keeps its progress.
        out = route(ctx, goal="kitchen", via=["bathroom"])
        assert out.via == ["bathroom"]
    # Entered: the next route goes on to the goal instead of back to the room's middle.
    after = route(ctx, goal="kitchen", via=["bathroom"])
    assert after.area_names[0] == "bathroom" and after.via == []
    assert "bathroom" not in after.area_names[1:]
    # A call without via keeps the request; via=[] drops it. A new via counts from now, and
    # the area the robot stands in is passed.
    assert route(ctx, goal="kitchen").via == []
    assert route(ctx, goal="kitchen", via=[]).area_names == after.area_names
    new = route(ctx, goal="kitchen", via=["bathroom", "study"])
    assert new.via == ["study"] and new.area_names[:3] == ["bathroom", "hallway", "study"]


def test_avoid_stairs_says_why_not_and_replan_keeps_it(townhouse) -> None:
    ctx = context(townhouse, "kitchen")
    out = route(ctx, goal="bedroom_2", avoid=["stairs"])
    assert out.status == "unmet" and out.cost_m is None
    assert [u.constraint for u in out.unmet] == ["avoid stairs"]
    assert (
        out.message == "no route avoids the stairs: level 2 is reachable only through stairs ST-1"
    )
    assert "without avoid stairs there is one" in out.to_text()
    assert ctx.last_route is None and ctx.no_route_message == out.message
    res = call(ctx, "replan")
    assert isinstance(res.output, RouteOutput) and res.output.status == "unmet"
    relaxed = route(ctx, goal="bedroom_2", avoid=[])
    assert relaxed.status == "ok" and "ST-1" in relaxed.area_names


def test_avoid_stairs_takes_the_elevator_where_there_is_one(two_floors) -> None:
    ctx = context(two_floors, "R1")
    assert route(ctx, goal="R2").area_names[2] == "S1"
    out = route(ctx, goal="R2", avoid=["stairs"])
    assert out.status == "ok" and out.area_names[2:4] == ["E1", "E2"]
    assert out.avoid == ["stairs"] and "avoiding stairs" in out.to_text()
    res = call(ctx, "replan")
    assert isinstance(res.output, RouteOutput) and res.output.area_names[2] == "E1"


def test_the_planner_profile_is_not_relaxable(two_floors) -> None:
    ctx = context(two_floors, "R1")
    two_floors.planner.profile = PROFILES["wheelchair"]
    try:
        out = route(ctx, goal="R2", avoid=["elevator"])
    finally:
        two_floors.planner.profile = PROFILES["default"]
    assert out.status == "unmet"
    assert {(u.constraint, u.relaxable) for u in out.unmet} == {
        ("profile wheelchair", False),
        ("avoid elevator", True),
    }
    assert "without avoid elevator there is one" in out.to_text()


@pytest.mark.parametrize(
    ("args", "words"),
    [
        ({"avoid": ["the moon"]}, ["avoid 'the moon'", "stairs, elevator, corridor"]),
        ({"via": ["the moon"]}, ["via 'the moon'"]),
    ],
)
def test_bad_constraints_are_errors_the_model_can_fix(apartment, args, words) -> None:  # type: ignore[no-untyped-def]
    ctx = context(apartment, "study")
    set_goal(ctx, "kitchen")
    before = ctx.route_request
    res = call(ctx, "get_route", goal="kitchen", **args)
    assert res.is_error
    for w in words:
        assert w in res.content
    assert ctx.route_request == before


def test_schema_offers_via_and_avoid() -> None:
    spec = next(t.spec for t in BOX.tools if t.name == "get_route")
    props = spec.parameters["properties"]
    assert {"goal", "via", "avoid"} <= set(props)
    assert spec.parameters.get("required") == ["goal"]


def test_an_episode_avoiding_stairs_rides_the_elevator() -> None:
    session = build_sim_session(two_floor_map(), llm="route", monitor="none")
    ep = session.navigator.run("R2", start="R1", route=RouteConstraints.of(avoid=["stairs"]))
    assert ep.success
    went = [e.to_area for e in ep.events if isinstance(e, SnippetDispatched)]
    assert went[:4] == ["H1", "E1", "E2", "H2"]
    session.planner.profile = PROFILES["wheelchair"]
    back = session.navigator.run("R1")
    assert back.success and "S2" not in [
        e.to_area for e in back.events if isinstance(e, SnippetDispatched)
    ]


def test_an_episode_request_names_a_bad_area(apartment) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(UnknownArea):
        apartment.navigator.run(
            "kitchen", start="study", route=RouteConstraints.of(avoid=["the moon"])
        )


def test_guided_turns_keep_the_constraints_out_of_the_schema(apartment) -> None:  # type: ignore[no-untyped-def]
    from haltnav_agent.agent.gating import guide_turn

    ctx = context(apartment, "study")
    set_goal(ctx, "kitchen")
    g = guide_turn(ctx, [])
    assert g.tools == ("get_route",) and g.drop == {"get_route": ("via", "avoid")}
    # Omitted in the guided call, an episode's constraints stay in force.
    ctx.route_request = apartment.navigator.route_request(RouteConstraints.of(via=["bathroom"]))
    assert route(ctx, goal="goal").via == ["bathroom"]
