"""The real SmolLM2-135M drives a whole episode under constrained decoding and guided turns."""

from __future__ import annotations

import pytest

from haltnav_agent.agent.compose import build_sim_session
from haltnav_agent.agent.loop import LoopConfig
from haltnav_agent.agent.navigator import NavigatorConfig
from haltnav_agent.agent.tools import NAV_TOOLS
from haltnav_agent.messages import AssistantMessage, ToolResultMessage


def _calls(ep):  # type: ignore[no-untyped-def]
    return [c for m in ep.transcript if isinstance(m, AssistantMessage) for c in m.tool_calls]


@pytest.mark.slow
def test_smollm2_grounds_the_words_then_drives_a_full_episode(smollm2) -> None:
    cfg = NavigatorConfig(loop=LoopConfig(guided=True, max_iterations=30))
    s = build_sim_session("home_studio_loft", llm=smollm2, config=cfg)
    words = "please take me to the toilet"
    # One door from the bathroom: every kind of call still happens (ground, commit, route,
    # dispatch through a door, dispatch to the goal, finish), in half the turns of the kitchen.
    ep = s.navigator.run(words, start="sleeping_area")
    assert ep.status == "succeeded", ep.message
    calls = _calls(ep)
    names = {t.name for t in NAV_TOOLS}
    # Every call the model produced parsed and was schema-valid: no error results at all.
    assert calls and all(c.name in names and c.arguments is not None for c in calls)
    assert not any(m.is_error for m in ep.transcript if isinstance(m, ToolResultMessage))
    # It grounded the user's words itself: find_places with them, then set_goal.
    assert [c.name for c in calls[:3]] == ["find_places", "set_goal", "get_route"]
    assert (calls[0].arguments or {})["query"] == words
    assert ep.goal_object == "toilet"
    assert [c.name for c in calls][-1] == "finish"
    assert ep.llm_calls == len(calls) and ep.prompt_tokens > 0


@pytest.mark.slow
def test_smollm2_answers_words_no_place_fits(smollm2) -> None:
    cfg = NavigatorConfig(loop=LoopConfig(guided=True, max_iterations=6))
    s = build_sim_session("home_studio_loft", llm=smollm2, config=cfg)
    ep = s.navigator.run("the swimming pool", start="kitchen_area")
    # The model read the empty search and finished without a goal: its answer, not the loop's.
    assert [c.name for c in _calls(ep)] == ["find_places", "finish"]
    assert ep.status == "unresolved_goal" and ep.steps == 0 and ep.llm_calls == 2
