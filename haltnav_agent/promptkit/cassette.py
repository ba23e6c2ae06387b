"""Record an episode's model calls into a cassette, and replay it as a regression check.

:class:`RecordingLLM` wraps any backend and records each request (the messages sent and the tools
offered) with the response. :class:`CassetteLLM` replays the responses in order and fails with a
unified diff as soon as a request differs from the recording: a changed prompt template, tool
schema, tool result or loop. Given ``live=`` a real backend, it sends the requests to that model
instead and fails when the tool calls it produces differ from the recorded ones (a changed model).

Requests are compared as rendered text (:func:`render_request`) through a
:class:`~haltnav_agent.promptkit.matching.Matcher`: by default decimal numbers match within 2 % or
one unit of their last digit, so a cassette survives a dependency's rounding while a changed word
still fails. Pass ``matcher=Matcher(ignore=..., replace=...)`` to leave volatile fields out, or
``Matcher.exact()`` to compare characters. Call ids are never compared.

A cassette is a JSON file; messages use :data:`~haltnav_agent.messages.message_adapter`.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import TypeAdapter

from haltnav_agent.errors import UserError
from haltnav_agent.messages import (
    AssistantMessage,
    LLMResponse,
    LLMSettings,
    Message,
    ToolCall,
    ToolSpec,
    message_adapter,
)
from haltnav_agent.promptkit.diffs import describe_diff
from haltnav_agent.promptkit.matching import Matcher
from haltnav_agent.protocols import LLMBackend

__all__ = [
    "CASSETTE_FORMAT",
    "Cassette",
    "CassetteLLM",
    "CassetteMismatch",
    "Interaction",
    "RecordingLLM",
    "render_request",
]

CASSETTE_FORMAT = "haltnav-cassette"
_specs_adapter: TypeAdapter[list[ToolSpec]] = TypeAdapter(list[ToolSpec])


class CassetteMismatch(AssertionError):  # noqa: N818 - reads as what the test found
    """A replayed episode diverged from its cassette.

    It is an ``AssertionError`` rather than a ``HaltnavError`` on purpose: the loop turns
    backend errors into an ``llm_error`` episode, while a regression must fail the test.
    """


@dataclass(frozen=True)
class Interaction:
    """One model call: what was sent and what came back."""

    messages: tuple[Message, ...]
    tools: tuple[ToolSpec, ...]
    response: LLMResponse


def _line(value: Any) -> str:
    return json.dumps(value, ensure_ascii=False, sort_keys=True, separators=(",", ":"))


class _Table:
    """Unique JSON values by index: each request repeats the system prompt and the tools."""

    def __init__(self) -> None:
        self.rows: list[str] = []
        self._index: dict[str, int] = {}

    def ref(self, value: Any) -> int:
        text = _line(value)
        if text not in self._index:
            self._index[text] = len(self.rows)
            self.rows.append(text)
        return self._index[text]


def _block(rows: list[str]) -> str:
    return "[\n" + ",\n".join(rows) + "\n]" if rows else "[]"


@dataclass
class Cassette:
    """A recorded episode: every model call in order, plus free-form metadata.

    On disk each distinct message and tool list is stored once, one JSON value per line, and
    each call refers to them by index, so a cassette stays small and diffs well.
    """

    interactions: list[Interaction] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    def save(self, path: str | Path) -> Path:
        """Write the cassette as JSON; returns the path."""
        messages, tools = _Table(), _Table()
        calls = []
        for i in self.interactions:
            msg_refs = [
                messages.ref(message_adapter.dump_python([m], mode="json")[0]) for m in i.messages
            ]
            tool_ref = tools.ref(_specs_adapter.dump_python(list(i.tools), mode="json"))
            calls.append(
                _line(
                    {
                        "messages": msg_refs,
                        "tools": tool_ref,
                        "response": i.response.model_dump(mode="json"),
                    }
                )
            )
        head = _line({"format": CASSETTE_FORMAT, "version": 1, "meta": self.meta})[:-1]
        text = (
            f'{head},\n"messages": {_block(messages.rows)},\n"tools": {_block(tools.rows)},'
            f'\n"interactions": {_block(calls)}\n}}\n'
        )
        out = Path(path)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
        return out

    @classmethod
    def load(cls, path: str | Path) -> Cassette:
        """Read a cassette.

        Raises:
            UserError: The file is missing or is not a cassette.
        """
        src = Path(path)
        try:
            doc = json.loads(src.read_text(encoding="utf-8"))
            if doc.get("format") != CASSETTE_FORMAT or doc.get("version") != 1:
                raise ValueError(f"not a {CASSETTE_FORMAT} version 1 file")
            messages = message_adapter.validate_python(doc["messages"])
            tools = [tuple(_specs_adapter.validate_python(t)) for t in doc["tools"]]
            items = [
                Interaction(
                    tuple(messages[j] for j in c["messages"]),
                    tools[c["tools"]],
                    LLMResponse.model_validate(c["response"]),
                )
                for c in doc["interactions"]
            ]
        except (OSError, ValueError, KeyError, TypeError, IndexError, AttributeError) as exc:
            raise UserError(f"cannot read cassette {src}: {exc}") from None
        return cls(items, dict(doc.get("meta") or {}))


def _json(value: Any) -> str:
    return json.dumps(value, sort_keys=True, ensure_ascii=False)


def _call_line(call: ToolCall, matcher: Matcher | None) -> str:
    if call.arguments is None:
        return f"call {call.name} {call.raw_arguments}"
    args = matcher.structured("arguments", call.name, call.arguments) if matcher else call.arguments
    return f"call {call.name} {_json(args)}"


def render_request(
    messages: Sequence[Message],
    tools: Sequence[ToolSpec],
    *,
    data: bool = False,
    matcher: Matcher | None = None,
) -> str:
    """A request as reviewable text: one block per message, then the tools.

    Call ids are left out: they are plumbing, and a live model numbers its calls its own way.
    A tool result's structured ``data`` is left out unless ``data`` is set: wire backends send
    only its text, so the text is what a model is prompted with. ``matcher``'s ``ignore`` paths
    blank fields of the call arguments, the data and the tool parameters.
    """
    out: list[str] = []
    for i, msg in enumerate(messages, 1):
        if isinstance(msg, AssistantMessage):
            out.append(f"=== {i} assistant")
            if msg.content:
                out.append(msg.content)
            out += [_call_line(c, matcher) for c in msg.tool_calls]
        elif msg.kind == "tool_result":
            flag = " (error)" if msg.is_error else ""
            out += [f"=== {i} tool result {msg.name}{flag}", msg.content]
            if data and msg.data is not None:
                shown = matcher.structured("data", msg.name, msg.data) if matcher else msg.data
                out.append(f"data: {_json(shown)}")
        else:
            out += [f"=== {i} {msg.kind}", msg.content]
    out.append("=== tools")
    for t in tools:
        params = matcher.structured("parameters", t.name, t.parameters) if matcher else t.parameters
        out += [f"{t.name}: {t.description}", f"  parameters: {_json(params)}"]
    return "\n".join(out) + "\n"


def _calls_text(message: AssistantMessage, matcher: Matcher) -> str:
    lines = [_call_line(c, matcher) for c in message.tool_calls]
    return "\n".join([*lines, *([f"text {message.content}"] if message.content else [])]) + "\n"


class RecordingLLM:
    """Wraps a backend and records every call into a :class:`Cassette`.

    Args:
        inner: The backend to record (any ``LLMBackend``).
        meta: Metadata stored in the cassette (map, goal, backend name).
    """

    __test__ = False

    def __init__(self, inner: LLMBackend, *, meta: dict[str, Any] | None = None) -> None:
        self.inner = inner
        self.cassette = Cassette(meta=dict(meta or {}))

    def complete(
        self, messages: Sequence[Message], tools: Sequence[ToolSpec], settings: LLMSettings
    ) -> LLMResponse:
        """Call the inner backend and record the exchange."""
        response = self.inner.complete(messages, tools, settings)
        self.cassette.interactions.append(Interaction(tuple(messages), tuple(tools), response))
        return response

    def save(self, path: str | Path) -> Path:
        """Write what was recorded."""
        return self.cassette.save(path)


class CassetteLLM:
    """Replays a cassette and fails with a diff where the episode diverges from it.

    Args:
        source: A cassette file or a loaded :class:`Cassette`.
        live: A backend to verify instead of replaying: requests still have to match, and the
            tool calls it produces have to match the recorded ones.
        update_hint: The command that re-records the cassette, shown in failures.
        compare_data: Also compare the tool results' structured data (poses, evidence), which
            in-process backends can read but wire backends never send.
        matcher: The normalisers requests are compared through (default: decimal numbers
            within tolerance, see :class:`~haltnav_agent.promptkit.matching.Matcher`).
    """

    __test__ = False

    def __init__(
        self,
        source: str | Path | Cassette,
        *,
        live: LLMBackend | None = None,
        update_hint: str = "pytest --update-prompts",
        compare_data: bool = False,
        matcher: Matcher | None = None,
    ) -> None:
        self.path = None if isinstance(source, Cassette) else Path(source)
        self.cassette = source if isinstance(source, Cassette) else Cassette.load(source)
        self.live = live
        self.update_hint = update_hint
        self.compare_data = compare_data
        self.matcher = matcher if matcher is not None else Matcher()
        self.calls = 0

    @property
    def remaining(self) -> int:
        """Recorded calls not replayed yet."""
        return len(self.cassette.interactions) - self.calls

    def _fail(self, what: str, diff: str) -> CassetteMismatch:
        where = f" {self.path}" if self.path else ""
        return CassetteMismatch(
            f"{what} (cassette{where}); if the change is intended, re-record with: "
            f"{self.update_hint}\n\n{diff}"
        )

    def complete(
        self, messages: Sequence[Message], tools: Sequence[ToolSpec], settings: LLMSettings
    ) -> LLMResponse:
        """The recorded response to this call, after checking the request matches.

        Raises:
            CassetteMismatch: The request (or, with ``live``, the produced tool calls) differs,
                or the episode asks for more calls than were recorded.
        """
        n, total = self.calls + 1, len(self.cassette.interactions)
        now = render_request(messages, tools, data=self.compare_data, matcher=self.matcher)
        if n > total:
            raise self._fail(
                f"model call {n}: the cassette has only {total} calls, the episode went on",
                describe_diff("", now, "(not recorded)", f"call {n} (now)"),
            )
        rec = self.cassette.interactions[n - 1]
        diff = self.matcher.diff(
            render_request(rec.messages, rec.tools, data=self.compare_data, matcher=self.matcher),
            now,
            f"call {n} (recorded)",
            f"call {n} (now)",
        )
        if diff:
            raise self._fail(f"model call {n} of {total}: the request differs", diff)
        self.calls = n
        if self.live is None:
            return rec.response
        response = self.live.complete(messages, tools, settings)
        diff = self.matcher.diff(
            _calls_text(rec.response.message, self.matcher),
            _calls_text(response.message, self.matcher),
            f"call {n} tool calls (recorded)",
            f"call {n} tool calls (model)",
        )
        if diff:
            raise self._fail(f"model call {n} of {total}: the model's tool calls differ", diff)
        return response

    def assert_complete(self) -> None:
        """Fail unless every recorded call was replayed (the episode did not end early).

        Raises:
            CassetteMismatch: Calls are left over.
        """
        if self.remaining > 0:
            nxt = self.cassette.interactions[self.calls]
            raise self._fail(
                f"the episode ended after {self.calls} of {len(self.cassette.interactions)} "
                "recorded model calls",
                "next recorded request:\n" + render_request(nxt.messages, nxt.tools),
            )
