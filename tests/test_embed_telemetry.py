"""OpenTelemetry GenAI spans: invoke_agent per episode, chat per model call, execute_tool."""

from __future__ import annotations

import subprocess
import sys
from typing import Any

import pytest

pytest.importorskip("opentelemetry.sdk")

from opentelemetry.sdk.trace import TracerProvider  # noqa: E402
from opentelemetry.sdk.trace.export import SimpleSpanProcessor  # noqa: E402
from opentelemetry.sdk.trace.export.in_memory_span_exporter import (  # noqa: E402
    InMemorySpanExporter,
)
from opentelemetry.trace import StatusCode  # noqa: E402

from haltnav_agent.embed import NavSession  # noqa: E402
from haltnav_agent.embed.telemetry import TracedLLM, TracedToolBox, instrument  # noqa: E402
from haltnav_agent.errors import DependencyMissing  # noqa: E402


@pytest.fixture
def exporter() -> Any:
    return InMemorySpanExporter()


@pytest.fixture
def provider(exporter: Any) -> TracerProvider:
    p = TracerProvider()
    p.add_span_processor(SimpleSpanProcessor(exporter))
    return p


def test_episode_model_and_tool_spans(exporter: Any, provider: TracerProvider) -> None:
    session = NavSession.simulated("home_apartment", obstacles=("-200014",), start="living_room")
    inst = instrument(session, tracer_provider=provider)
    ep = session.go("master_bedroom")
    assert ep.success and ep.halts == 1
    spans = exporter.get_finished_spans()
    agents = [s for s in spans if s.name == "invoke_agent haltnav"]
    chats = [s for s in spans if s.attributes["gen_ai.operation.name"] == "chat"]
    tools = [s for s in spans if s.attributes["gen_ai.operation.name"] == "execute_tool"]
    assert len(agents) == 1 and len(chats) == ep.llm_calls and len(tools) == ep.llm_calls
    agent = agents[0]
    assert agent.attributes["gen_ai.agent.name"] == "haltnav"
    assert agent.attributes["haltnav.episode.status"] == "succeeded"
    assert agent.attributes["gen_ai.usage.input_tokens"] == ep.prompt_tokens
    for s in chats + tools:
        assert s.parent is not None and s.parent.span_id == agent.context.span_id
        assert s.context.trace_id == agent.context.trace_id
    chat = chats[0]
    assert chat.name == "chat RouteFollowingLLM"
    assert chat.attributes["gen_ai.request.model"] == "RouteFollowingLLM"
    assert chat.attributes["gen_ai.response.model"] == "route-following"
    assert chat.attributes["gen_ai.response.finish_reasons"] == ("tool_calls",)
    assert chat.attributes["gen_ai.usage.input_tokens"] > 0
    assert chat.attributes["gen_ai.usage.output_tokens"] > 0
    assert sum(s.attributes["gen_ai.usage.input_tokens"] for s in chats) == ep.prompt_tokens
    names = [s.attributes["gen_ai.tool.name"] for s in tools]
    assert names[:2] == ["find_places", "set_goal"] and names[-1] == "finish"
    assert all(str(s.attributes["gen_ai.tool.call.id"]).startswith("call_") for s in tools)
    assert len({s.attributes["gen_ai.tool.call.id"] for s in tools}) == len(tools)
    halted = [e for s in tools for e in s.events if e.name == "haltnav.halt"]
    assert len(halted) == 1 and halted[0].attributes["haltnav.halt.passage"] == "-200014"
    assert any(e.name == "haltnav.map_updated" for s in tools for e in s.events)

    inst.uninstrument()
    assert not isinstance(session.navigator.llm, TracedLLM)
    assert not isinstance(session.navigator.toolbox, TracedToolBox)
    exporter.clear()
    assert session.go("kitchen").success
    assert exporter.get_finished_spans() == ()


def test_failed_tool_calls_and_episodes_are_marked(exporter: Any, provider: TracerProvider) -> None:
    from haltnav_agent.testing import ScriptedLLM

    session = NavSession.simulated(
        "home_apartment",
        start="kitchen",
        llm=ScriptedLLM([("teleport", {}), ("finish", {"success": False})]),
    )
    instrument(session, tracer_provider=provider)
    ep = session.go("study")
    assert ep.status == "failed"
    spans = {s.name: s for s in exporter.get_finished_spans()}
    bad = spans["execute_tool teleport"]
    assert (
        bad.status.status_code == StatusCode.ERROR and bad.attributes["error.type"] == "tool_error"
    )
    agent = spans["invoke_agent haltnav"]
    assert agent.status.status_code == StatusCode.ERROR
    assert agent.attributes["error.type"] == "failed"
    assert spans["chat scripted"].attributes["gen_ai.request.model"] == "scripted"


def test_no_opentelemetry_import_without_instrument() -> None:
    code = (
        "import sys, haltnav_agent.embed.telemetry, haltnav_agent.embed.session\n"
        "from haltnav_agent.embed import NavSession\n"
        "NavSession.simulated('home_apartment', start='kitchen').go('study')\n"
        "bad = [m for m in sys.modules if m.startswith('opentelemetry')]\n"
        "assert not bad, bad\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr


def test_instrument_without_opentelemetry_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "opentelemetry", None)
    session = NavSession.simulated("home_apartment")
    with pytest.raises(DependencyMissing, match=r"haltnav-agent\[otel\]"):
        instrument(session)
