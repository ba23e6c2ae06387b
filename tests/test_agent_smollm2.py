"""The real SmolLM2-135M drives a whole episode under constrained decoding and guided turns."""

from __future__ import annotations

import pytest

from haltnav_agent.agent.compose import build_sim_session
from haltnav_agent.agent.loop import LoopConfig
from haltnav_agent.agent.navigator import NavigatorConfig
from haltnav_agent.agent.tools import NAV_TOOLS
from haltnav_agent.messages import AssistantMessage, ToolResultMessage


@pytest.mark.slow
def test_smollm2_drives_a_full_episode(smollm2) -> None:
    cfg = NavigatorConfig(loop=LoopConfig(guided=True, max_iterations=30))
    s = build_sim_session("home_studio_loft", llm=smollm2, config=cfg)
    ep = s.navigator.run("toilet", start="kitchen_area")
    assert ep.status == "succeeded", ep.message
    calls = [c for m in ep.transcript if isinstance(m, AssistantMessage) for c in m.tool_calls]
    names = {t.name for t in NAV_TOOLS}
    # Every call the model produced parsed and was schema-valid: no error results at all.
    assert calls and all(c.name in names and c.arguments is not None for c in calls)
    assert not any(m.is_error for m in ep.transcript if isinstance(m, ToolResultMessage))
    assert [c.name for c in calls][-1] == "finish"
    assert ep.llm_calls == len(calls) and ep.prompt_tokens > 0
