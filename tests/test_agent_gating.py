"""Guided turns: the tools and argument values each turn of an episode offers."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from haltnav_agent.agent.factory import build_sim_session
from haltnav_agent.agent.loop import LoopConfig
from haltnav_agent.agent.navigator import NavigatorConfig
from haltnav_agent.messages import LLMSettings, Message, ToolSpec
from haltnav_agent.testing import FunctionLLM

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
    assert offered(llm) == [("get_route",), ("dispatch_snippet",), ("finish",)]
    finish = llm.requests[-1]
    assert finish.settings.allowed_values["success"] == ("true",)
    assert finish.settings.tool_choice == "required"


def test_a_rejected_finish_is_offered_again() -> None:
    llm = follower(bad_finishes=1)
    s = build_sim_session("home_studio_loft", llm=llm, config=GUIDED)
    ep = s.navigator.run("toilet", start="bathroom")
    assert ep.status == "succeeded", ep.message
    # Not a new route to where the robot already stands: finish again, the error to read.
    assert offered(llm)[2:] == [("finish",), ("finish",)]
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
    assert names[:3] == [("get_route",), ("dispatch_snippet",), ("dispatch_snippet",)]
    first, again = llm.requests[1].settings, llm.requests[2].settings
    assert first.allowed_values["target_passage"] == again.allowed_values["target_passage"]
