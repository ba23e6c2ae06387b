"""Guided turns: the tools' prepare hooks decide what a turn offers, on the typed last result."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import pytest
from pydantic import Field

from haltnav_agent.agent.compose import build_sim_session
from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.gating import guide_turn
from haltnav_agent.agent.loop import LoopConfig
from haltnav_agent.agent.navigator import NavigatorConfig
from haltnav_agent.agent.toolkit import Offer, Tool, ToolArgs, ToolBox, ToolOutput
from haltnav_agent.agent.tools import (
    NAV_TOOLS,
    BeliefOutput,
    DispatchOutput,
    FinishOutput,
    RouteOutput,
    SubgraphOutput,
    commit_goal,
)
from haltnav_agent.agent.tools.ids import PassageId, allowed_values
from haltnav_agent.messages import LLMSettings, Message, ToolCall, ToolResultMessage, ToolSpec
from haltnav_agent.testing import FunctionLLM, ScriptedLLM


@pytest.fixture(scope="module")
def ctx() -> NavContext:
    s = build_sim_session("home_apartment", llm=ScriptedLLM([]), monitor="none")
    c = s.navigator.open_context(start="study")
    commit_goal(c, "kitchen")
    return c


def result(out: ToolOutput, name: str = "some_tool", error: bool = False) -> ToolResultMessage:
    return ToolResultMessage(
        tool_call_id="c", name=name, content="", is_error=error, output=out, data={}
    )


def test_start_and_errors_offer_a_route_to_the_goal(ctx: NavContext) -> None:
    # A goal set before the first turn (a chosen grounding): the route to it, named "goal".
    for transcript in ([], [result(SubgraphOutput(status="ok"))]):
        g = guide_turn(ctx, transcript)
        assert g.tools == ("get_route",) and g.allowed_values == {"goal": ("goal",)}
    failed = DispatchOutput(status="error")
    assert guide_turn(ctx, [result(failed, error=True)]).tools == ("get_route",)


def test_without_a_goal_the_words_are_grounded_first() -> None:
    s = build_sim_session("home_apartment", llm=ScriptedLLM([]), monitor="none")
    c = s.navigator.open_context(start="study")
    c.instruction = "I want a snack"
    g = guide_turn(c, [])
    assert g.tools == ("find_places",) and g.allowed_values == {"query": ("I want a snack",)}
    assert g.drop == {"find_places": ("k",)}
    found = s.navigator.toolbox.execute(
        c, ToolCall(id="f", name="find_places", arguments={"query": "the fridge"})
    )
    after = guide_turn(c, [found])
    assert after.tools == ("set_goal",) and after.allowed_values["place"][0] == "fridge in kitchen"
    empty = s.navigator.toolbox.execute(
        c, ToolCall(id="e", name="find_places", arguments={"query": "a unicorn"})
    )
    # Nothing fits: finish(success=false), the question in its message; no search again.
    asked = guide_turn(c, [empty])
    assert asked.tools == ("finish",) and asked.allowed_values == {"success": ("false",)}


def test_after_a_route_the_next_passage_comes_first(ctx: NavContext) -> None:
    doors = [p.id for p in ctx.map.passages_of(ctx.robot_area() or "")]
    nxt = doors[-1]
    g = guide_turn(ctx, [result(RouteOutput(status="ok", next_passage=nxt))])
    # A drive: the search-mode arguments are not offered either.
    drive = ("goal", "mode", "object")
    assert g.tools == ("dispatch_snippet",) and g.drop == {"dispatch_snippet": drive}
    assert g.allowed_values["target_passage"][0] == nxt
    assert set(g.allowed_values["target_passage"]) == set(doors)
    last_leg = guide_turn(ctx, [result(RouteOutput(status="ok"))])
    assert last_leg.allowed_values == {"goal": ("goal",)}
    assert last_leg.drop == {"dispatch_snippet": ("target_passage", "mode", "object")}
    assert guide_turn(ctx, [result(RouteOutput(status="no_route"))]).tools == ("finish",)


def test_a_halt_offers_the_halt_rules_answers_in_order(ctx: NavContext) -> None:
    halted = DispatchOutput(status="halted", passage="p9", halt_kind="visual")
    g = guide_turn(ctx, [result(halted)])
    assert g.tools == ("invalidate_passage", "dispatch_snippet")
    assert g.allowed_values == {"passage_id": ("p9",), "target_passage": ("p9",)}
    assert guide_turn(ctx, [result(BeliefOutput(status="ok"))]).tools == ("replan",)
    # Matched on the type, not the tool name: the name a result carries does not matter.
    assert guide_turn(ctx, [result(BeliefOutput(status="ok"), "renamed")]).tools == ("replan",)


def test_a_snippet_that_neither_arrived_nor_halted_asks_for_a_route(ctx: NavContext) -> None:
    stopped = DispatchOutput(status="stopped", passage="p9")
    assert guide_turn(ctx, [result(stopped)]).tools == ("get_route",)
    assert guide_turn(ctx, [result(FinishOutput(status="ok"))]).tools == ("get_route",)


class BeepArgs(ToolArgs):
    """Arguments of beep."""

    near: PassageId = Field(description="The passage to beep at.")


class BeepOutput(ToolOutput):
    """A beep."""


def beep(ctx: NavContext, args: BeepArgs) -> BeepOutput:
    """Beep at a passage."""
    del ctx, args
    return BeepOutput(status="ok")


def beep_prepare(ctx: NavContext, last: ToolOutput | None) -> Offer | None:
    del ctx
    if isinstance(last, DispatchOutput) and last.halted_at:
        return Offer({"near": (last.halted_at,)}, rank=-1)
    return None


def test_a_new_tool_is_one_definition_plus_a_registry_entry(ctx: NavContext) -> None:
    box = ToolBox((*NAV_TOOLS, Tool.from_function(beep, prepare=beep_prepare)))
    halted = DispatchOutput(status="halted", passage="p9", halt_kind="visual")
    g = guide_turn(ctx, [result(halted)], box)
    assert g.tools == ("beep", "invalidate_passage", "dispatch_snippet")
    assert g.allowed_values["near"] == ("p9",)
    # Its id argument gets the map's passages from its type, like the built-in tools'.
    assert allowed_values(ctx, box.tools)["near"] == tuple(ctx.map.passages)
    # Without a prepare hook a tool is offered in every guided turn, unchanged.
    free = ToolBox((*NAV_TOOLS, Tool.from_function(beep)))
    assert "beep" in guide_turn(ctx, [], free).tools


GUIDED = NavigatorConfig(loop=LoopConfig(guided=True, max_iterations=12))


def follower(bad_finishes: int = 0) -> FunctionLLM:
    """Calls the first offered tool with the first allowed values; botches ``finish`` at first."""
    left = [bad_finishes]

    def turn(messages: Sequence[Message], tools: Sequence[ToolSpec], s: LLMSettings) -> Any:
        tool = tools[0]
        allowed = s.allowed_values
        args: dict[str, Any] = {"instruction": "Go on."} if tool.name == "dispatch_snippet" else {}
        for key in tool.parameters.get("required", []):
            if key in allowed:
                args[key] = allowed[key][0]
        if tool.name == "finish":
            args["success"] = allowed["success"][0] == "true"
            if left[0] > 0:
                left[0] -= 1
                args["description"] = "a key finish does not take"
        return (tool.name, args)

    return FunctionLLM(turn)


def offered(llm: FunctionLLM) -> list[tuple[str, ...]]:
    return [tuple(t.name for t in r.tools) for r in llm.requests]


def test_guided_episode_offers_one_tool_a_turn_and_fixes_success() -> None:
    llm = follower()
    s = build_sim_session("home_studio_loft", llm=llm, config=GUIDED)
    ep = s.navigator.run("toilet", start="bathroom")
    assert ep.status == "succeeded", ep.message
    # The words are grounded first: find_places with them, set_goal with the top candidate.
    assert offered(llm) == [
        ("find_places",),
        ("set_goal",),
        ("get_route",),
        ("dispatch_snippet",),
        ("finish",),
    ]
    assert llm.requests[0].settings.allowed_values["query"] == ("toilet",)
    assert llm.requests[1].settings.allowed_values["place"][0] == "toilet in bathroom"
    finish = llm.requests[-1]
    assert finish.settings.allowed_values["success"] == ("true",)
    assert finish.settings.tool_choice == "required"


def test_a_rejected_finish_is_offered_again() -> None:
    llm = follower(bad_finishes=1)
    s = build_sim_session("home_studio_loft", llm=llm, config=GUIDED)
    ep = s.navigator.run("toilet", start="bathroom")
    assert ep.status == "succeeded", ep.message
    # Not a new route to where the robot already stands: finish again, the error to read.
    assert offered(llm)[4:] == [("finish",), ("finish",)]
    assert llm.requests[-1].settings.allowed_values["success"] == ("true",)


def test_a_rejected_dispatch_is_offered_again_with_the_same_ids() -> None:
    bad = [True]

    def turn(messages: Sequence[Message], tools: Sequence[ToolSpec], s: LLMSettings) -> Any:
        tool = tools[0]
        if tool.name == "dispatch_snippet" and bad[0]:
            bad[0] = False
            return (tool.name, {"instruction": "Go.", "target_passage": "p-nowhere"})
        return follower().fn(messages, tools, s)

    llm = FunctionLLM(turn)
    s = build_sim_session("home_studio_loft", llm=llm, config=GUIDED)
    ep = s.navigator.run("toilet", start="sleeping_area")
    assert ep.status == "succeeded", ep.message
    names = offered(llm)
    assert names[2:5] == [("get_route",), ("dispatch_snippet",), ("dispatch_snippet",)]
    first, again = llm.requests[3].settings, llm.requests[4].settings
    assert first.allowed_values["target_passage"] == again.allowed_values["target_passage"]
