"""Model-free backends for tests: a queue of scripted replies and a function of the transcript.

Re-exported by :mod:`haltnav_agent.testing`, which is where users import them from.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, TypeAlias

from haltnav_agent.agent.codecs.common import next_call_index, parse_tool_call
from haltnav_agent.agent.llm.tokens import estimate_usage
from haltnav_agent.errors import LLMError
from haltnav_agent.messages import (
    AssistantMessage,
    LLMResponse,
    LLMSettings,
    Message,
    ToolCall,
    ToolSpec,
)

__all__ = ["CallShorthand", "FunctionLLM", "LLMRequest", "Reply", "ScriptedLLM", "to_assistant"]

CallShorthand: TypeAlias = tuple[str, Mapping[str, Any] | str]
"""``(tool_name, arguments)``; a string is taken as raw (possibly malformed) JSON arguments."""

Reply: TypeAlias = (
    AssistantMessage
    | LLMResponse
    | str
    | ToolCall
    | CallShorthand
    | Sequence[ToolCall | CallShorthand]
)
"""A scripted turn: a message, a text, one call, or a list of calls made in one turn."""


@dataclass(frozen=True)
class LLMRequest:
    """One recorded call of a fake backend.

    Attributes:
        messages: The transcript the backend was given.
        tools: The tools offered.
        settings: The generation settings.
    """

    messages: tuple[Message, ...]
    tools: tuple[ToolSpec, ...]
    settings: LLMSettings

    @property
    def tool_names(self) -> tuple[str, ...]:
        """Names of the offered tools."""
        return tuple(t.name for t in self.tools)


def _is_shorthand(value: object) -> bool:
    return (
        isinstance(value, tuple)
        and len(value) == 2
        and isinstance(value[0], str)
        and isinstance(value[1], Mapping | str)
    )


def to_assistant(reply: Reply, first_index: int = 1) -> AssistantMessage | LLMResponse:
    """Normalise a scripted reply; shorthand calls get ids ``call_<first_index + i>``.

    Raises:
        TypeError: The reply is none of the accepted shapes.
    """
    if isinstance(reply, AssistantMessage | LLMResponse):
        return reply
    if isinstance(reply, str):
        return AssistantMessage(content=reply)
    items: Sequence[Any] = [reply] if isinstance(reply, ToolCall) or _is_shorthand(reply) else reply
    calls: list[ToolCall] = []
    for i, item in enumerate(items):
        if isinstance(item, ToolCall):
            calls.append(item)
        elif _is_shorthand(item):
            name, args = item
            calls.append(parse_tool_call(f"call_{first_index + i}", name, args))
        else:
            raise TypeError(f"cannot script {item!r}: use a ToolCall or a (name, args) tuple")
    if not calls and not isinstance(reply, list | tuple):
        raise TypeError(f"cannot script {reply!r}")
    return AssistantMessage(tool_calls=tuple(calls))


def _response(
    reply: AssistantMessage | LLMResponse,
    messages: Sequence[Message],
    tools: Sequence[ToolSpec],
    model: str,
) -> LLMResponse:
    if isinstance(reply, LLMResponse):
        return reply
    return LLMResponse(
        message=reply,
        usage=estimate_usage(messages, tools, reply),
        finish_reason="tool_calls" if reply.tool_calls else "stop",
        model=model,
    )


class ScriptedLLM:
    """Replays queued replies in order and records every request.

    Args:
        replies: Initial script (see :data:`Reply`); more can be added with :meth:`enqueue`.
        when_exhausted: ``"raise"`` an :class:`~haltnav_agent.errors.LLMError` when the script
            runs out, or reply with ``exhausted_text`` (a model that never calls ``finish``).
        exhausted_text: The text reply used once the script is exhausted.
        model: The model name reported in responses.

    Usage is estimated at four characters per token, so token budgets can be tested.
    """

    __test__ = False

    def __init__(
        self,
        replies: Iterable[Reply] = (),
        *,
        when_exhausted: Literal["raise", "text"] = "raise",
        exhausted_text: str = "I have nothing more to do.",
        model: str = "scripted",
    ) -> None:
        self._queue: deque[Reply] = deque(replies)
        self.when_exhausted = when_exhausted
        self.exhausted_text = exhausted_text
        self.model = model
        self.requests: list[LLMRequest] = []

    def enqueue(self, *replies: Reply) -> ScriptedLLM:
        """Append replies to the script; returns self for chaining."""
        self._queue.extend(replies)
        return self

    @property
    def remaining(self) -> int:
        """Replies still queued."""
        return len(self._queue)

    @property
    def last_request(self) -> LLMRequest:
        """The most recent request.

        Raises:
            LLMError: No request was made yet.
        """
        if not self.requests:
            raise LLMError("ScriptedLLM has not been called yet")
        return self.requests[-1]

    def complete(
        self, messages: Sequence[Message], tools: Sequence[ToolSpec], settings: LLMSettings
    ) -> LLMResponse:
        """The next scripted reply.

        Raises:
            LLMError: The script ran out and ``when_exhausted`` is ``"raise"``.
        """
        self.requests.append(LLMRequest(tuple(messages), tuple(tools), settings))
        if not self._queue:
            if self.when_exhausted == "raise":
                raise LLMError(
                    f"ScriptedLLM script ran out after {len(self.requests) - 1} replies; "
                    "enqueue more or pass when_exhausted='text'"
                )
            reply: AssistantMessage | LLMResponse = AssistantMessage(content=self.exhausted_text)
        else:
            reply = to_assistant(self._queue.popleft(), next_call_index(messages))
        return _response(reply, messages, tools, self.model)


FunctionDef: TypeAlias = Callable[[Sequence[Message], Sequence[ToolSpec], LLMSettings], Reply]


class FunctionLLM:
    """A backend whose every turn is ``fn(messages, tools, settings)``.

    ``fn`` sees the whole transcript, so it can script a conversation by what happened so far
    (for example answer a halt with ``invalidate_passage``). It returns an
    :class:`AssistantMessage` (usage is estimated), an :class:`LLMResponse` (passed through) or
    any scripted :data:`Reply` shorthand.
    """

    __test__ = False

    def __init__(self, fn: FunctionDef, *, model: str = "function") -> None:
        self.fn = fn
        self.model = model
        self.requests: list[LLMRequest] = []

    def complete(
        self, messages: Sequence[Message], tools: Sequence[ToolSpec], settings: LLMSettings
    ) -> LLMResponse:
        """Ask ``fn`` for this turn.

        Raises:
            LLMError: ``fn`` returned something other than a message or response.
        """
        self.requests.append(LLMRequest(tuple(messages), tuple(tools), settings))
        got = self.fn(messages, tools, settings)
        try:
            reply = to_assistant(got, next_call_index(messages))
        except TypeError as exc:
            raise LLMError(
                f"FunctionLLM fn returned {type(got).__name__} ({exc}); "
                "return an AssistantMessage, an LLMResponse or a (name, args) call"
            ) from None
        return _response(reply, messages, tools, self.model)
