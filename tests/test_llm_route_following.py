"""The offline dispatcher reads typed tool results, from live messages and from JSON alike."""

from __future__ import annotations

from haltnav_agent.agent.factory import build_sim_session
from haltnav_agent.agent.llm.route_following import RouteFollowingLLM
from haltnav_agent.agent.tools import NAV_TOOLS, DispatchOutput
from haltnav_agent.messages import (
    AssistantMessage,
    LLMSettings,
    SystemMessage,
    ToolResultMessage,
    message_adapter,
)


def test_decisions_are_the_same_on_a_transcript_rebuilt_from_json() -> None:
    s = build_sim_session("home_apartment", obstacles=("-200014",))
    ep = s.navigator.run("master_bedroom", start="living_room")
    assert ep.success and ep.halts >= 1 and "-200014" in ep.invalidated
    live = list(ep.transcript)
    outputs = [m.output for m in live if isinstance(m, ToolResultMessage)]
    assert any(isinstance(o, DispatchOutput) and o.status == "halted" for o in outputs)
    rebuilt = message_adapter.validate_python(message_adapter.dump_python(live, mode="json"))
    assert all(m.output is None for m in rebuilt if isinstance(m, ToolResultMessage))
    specs = [t.spec for t in NAV_TOOLS]
    system = SystemMessage(content="system")
    turns = 0
    for i, msg in enumerate(live):
        if not isinstance(msg, AssistantMessage):
            continue
        a = RouteFollowingLLM(s.map).complete([system, *live[:i]], specs, LLMSettings())
        b = RouteFollowingLLM(s.map).complete([system, *rebuilt[:i]], specs, LLMSettings())
        ca, cb = a.message.tool_calls[0], b.message.tool_calls[0]
        assert (ca.name, ca.arguments) == (cb.name, cb.arguments)
        turns += 1
    assert turns == ep.llm_calls
