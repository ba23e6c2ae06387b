"""Optional OpenTelemetry spans following the GenAI semantic conventions.

``instrument(navigator)`` adds, for every episode ``run``:

- an ``invoke_agent haltnav`` span (episode status, steps, halts, total token usage),
- a ``chat <model>`` span per model call (``gen_ai.request.model``, ``gen_ai.usage.input_tokens``,
  ``gen_ai.usage.output_tokens``, finish reasons), from a wrapper around the LLM backend,
- an ``execute_tool <name>`` span per tool call (``gen_ai.tool.name``, ``gen_ai.tool.call.id``),
  from a wrapper around the ToolBox, with monitor halts and belief updates as span events.

Nothing here imports OpenTelemetry until ``instrument`` is called, and nothing is wrapped until
then, so an uninstrumented navigator pays nothing. Needs ``opentelemetry-api`` (extra ``otel``);
spans go to whatever tracer provider the app configured (or the one passed in).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

from haltnav_agent.agent.episode import Episode
from haltnav_agent.agent.events import Event, HaltRaised, MapUpdated, Replanned
from haltnav_agent.agent.navigator import Navigator
from haltnav_agent.agent.toolkit import ToolBox
from haltnav_agent.errors import DependencyMissing
from haltnav_agent.messages import (
    LLMResponse,
    LLMSettings,
    Message,
    ToolCall,
    ToolResultMessage,
    ToolSpec,
)
from haltnav_agent.protocols import LLMBackend

if TYPE_CHECKING:
    from opentelemetry.trace import Tracer, TracerProvider

    from haltnav_agent.embed.session import NavSession

__all__ = ["AGENT_NAME", "Instrumentation", "TracedLLM", "TracedToolBox", "instrument"]

AGENT_NAME = "haltnav"
_SCOPE = "haltnav_agent"
Ctx = TypeVar("Ctx")


def _trace() -> Any:
    try:
        from opentelemetry import trace
    except ImportError:
        raise DependencyMissing("opentelemetry-api", "otel", "Tracing") from None
    return trace


def _model_name(llm: object) -> str:
    name = getattr(llm, "model", None) or getattr(llm, "model_name", None)
    return str(name) if name else type(llm).__name__


def _provider(llm: object) -> str:
    # The conventions name the API family; haltnav's own and local backends get a haltnav name.
    return "openai" if type(llm).__name__.startswith("OpenAI") else f"haltnav.{type(llm).__name__}"


class TracedLLM:
    """An LLM backend wrapper that records a ``chat`` span per call.

    Other attributes (``requests``, ``model``...) pass through to the wrapped backend.
    """

    def __init__(self, inner: LLMBackend, tracer: Tracer) -> None:
        self.inner = inner
        self._tracer = tracer

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def complete(
        self, messages: Sequence[Message], tools: Sequence[ToolSpec], settings: LLMSettings
    ) -> LLMResponse:
        """Call the wrapped backend inside a ``chat`` span."""
        trace = _trace()
        model = _model_name(self.inner)
        attrs: dict[str, Any] = {
            "gen_ai.operation.name": "chat",
            "gen_ai.provider.name": _provider(self.inner),
            "gen_ai.request.model": model,
            "gen_ai.request.temperature": settings.temperature,
            "gen_ai.request.max_tokens": settings.max_tokens,
        }
        with self._tracer.start_as_current_span(
            f"chat {model}", kind=trace.SpanKind.CLIENT, attributes=attrs
        ) as span:
            try:
                response = self.inner.complete(messages, tools, settings)
            except Exception as exc:
                span.set_attribute("error.type", type(exc).__name__)
                raise
            span.set_attribute("gen_ai.response.model", response.model or model)
            span.set_attribute("gen_ai.usage.input_tokens", response.usage.prompt_tokens)
            span.set_attribute("gen_ai.usage.output_tokens", response.usage.completion_tokens)
            span.set_attribute("gen_ai.response.finish_reasons", [response.finish_reason])
            return response


class TracedToolBox(ToolBox[Ctx]):
    """A ToolBox that records an ``execute_tool`` span per call."""

    def __init__(self, inner: ToolBox[Ctx], tracer: Tracer) -> None:
        super().__init__(t for n in inner.names if (t := inner.get(n)) is not None)
        self.inner = inner
        self._tracer = tracer

    def execute(self, ctx: Ctx, call: ToolCall) -> ToolResultMessage:
        """Run the call inside an ``execute_tool`` span; an error result marks it failed."""
        trace = _trace()
        attrs = {
            "gen_ai.operation.name": "execute_tool",
            "gen_ai.tool.name": call.name,
            "gen_ai.tool.call.id": call.id,
            "gen_ai.tool.type": "function",
        }
        with self._tracer.start_as_current_span(
            f"execute_tool {call.name}", kind=trace.SpanKind.INTERNAL, attributes=attrs
        ) as span:
            answer = super().execute(ctx, call)
            if answer.is_error:
                span.set_attribute("error.type", "tool_error")
                span.set_status(trace.Status(trace.StatusCode.ERROR, answer.content[:200]))
            return answer


def _event_attributes(event: Event) -> tuple[str, dict[str, Any]] | None:
    if isinstance(event, HaltRaised):
        return "haltnav.halt", {
            "haltnav.halt.kind": event.halt_kind,
            "haltnav.halt.reason": event.reason,
            "haltnav.halt.passage": event.passage or "",
            "haltnav.halt.score": float(event.score),
        }
    if isinstance(event, MapUpdated):
        return "haltnav.map_updated", {
            "haltnav.change": event.change,
            "haltnav.target": event.target,
            "haltnav.reason": event.reason,
        }
    if isinstance(event, Replanned):
        return "haltnav.replanned", {"haltnav.route.status": event.status}
    return None


@dataclass
class Instrumentation:
    """What :func:`instrument` changed, so it can be undone."""

    navigator: Navigator
    tracer: Tracer
    _llm: LLMBackend
    _toolbox: ToolBox[Any]
    active: bool = True

    def on_event(self, event: Event) -> None:
        """Add halts, belief updates and replans as events of the current span."""
        if not self.active:
            return
        found = _event_attributes(event)
        if found is not None:
            _trace().get_current_span().add_event(found[0], attributes=found[1])

    def uninstrument(self) -> None:
        """Restore the navigator's backend, tools and ``run``."""
        nav = self.navigator
        nav.llm, nav.toolbox = self._llm, self._toolbox
        nav.__dict__.pop("run", None)
        self.active = False


def _traced_run(inst: Instrumentation, run: Callable[..., Episode]) -> Callable[..., Episode]:
    @functools.wraps(run)
    def traced(goal: str, **kwargs: Any) -> Episode:
        trace = _trace()
        attrs = {
            "gen_ai.operation.name": "invoke_agent",
            "gen_ai.agent.name": AGENT_NAME,
            "gen_ai.request.model": _model_name(inst._llm),
            "haltnav.goal": goal,
        }
        with inst.tracer.start_as_current_span(
            f"invoke_agent {AGENT_NAME}", kind=trace.SpanKind.INTERNAL, attributes=attrs
        ) as span:
            ep = run(goal, **kwargs)
            span.set_attribute("haltnav.episode.status", ep.status)
            span.set_attribute("haltnav.steps", ep.steps)
            span.set_attribute("haltnav.halts", ep.halts)
            span.set_attribute("haltnav.replans", ep.replans)
            span.set_attribute("gen_ai.usage.input_tokens", ep.prompt_tokens)
            span.set_attribute("gen_ai.usage.output_tokens", ep.completion_tokens)
            if not ep.success:
                span.set_attribute("error.type", ep.status)
                span.set_status(trace.Status(trace.StatusCode.ERROR, ep.message[:200]))
            return ep

    return traced


def instrument(
    target: Navigator | NavSession, *, tracer_provider: TracerProvider | None = None
) -> Instrumentation:
    """Trace a navigator's (or a session's) episodes, model calls and tool calls.

    Args:
        target: A Navigator, or a NavSession (its navigator is instrumented).
        tracer_provider: Where spans go; the globally configured provider by default.

    Raises:
        DependencyMissing: ``opentelemetry-api`` is not installed.
    """
    trace = _trace()
    from haltnav_agent._version import __version__

    nav = target if isinstance(target, Navigator) else target.navigator
    provider = tracer_provider or trace.get_tracer_provider()
    tracer = provider.get_tracer(_SCOPE, __version__)
    inst = Instrumentation(nav, tracer, nav.llm, nav.toolbox)
    nav.llm = TracedLLM(nav.llm, tracer)
    nav.toolbox = TracedToolBox(nav.toolbox, tracer)
    # An instance attribute shadows the method; uninstrument() removes it again.
    nav.__dict__["run"] = _traced_run(inst, nav.run)
    nav.subscribe(inst.on_event)
    return inst
