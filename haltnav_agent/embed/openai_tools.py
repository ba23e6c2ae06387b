"""OpenAI-style tool definitions and a dispatcher that answers a model's ``tool_calls``.

An app that already talks to an OpenAI-compatible model adds the navigation tools to its
request (``tools=openai_tool_definitions()``) and hands each assistant message to
:meth:`OpenAIToolDispatcher.dispatch`, which runs the calls against a :class:`NavSession` and
returns the ``role: tool`` messages to append: one per ``tool_call_id``, malformed arguments
answered with an error the model can correct, never an exception.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from haltnav_agent.agent.codecs.common import parse_tool_call
from haltnav_agent.agent.codecs.openai import message_to_openai, tools_to_openai
from haltnav_agent.agent.episode import Episode
from haltnav_agent.agent.tools import make_toolbox
from haltnav_agent.embed.driven import error_result, session_toolbox
from haltnav_agent.embed.session import NavSession
from haltnav_agent.messages import ToolCall, ToolResultMessage

__all__ = ["DispatchResult", "OpenAIToolDispatcher", "openai_tool_definitions"]


def openai_tool_definitions(
    *, session_tools: bool = False, strict: bool = False
) -> list[dict[str, Any]]:
    """The navigation tools as Chat Completions ``tools`` entries.

    Args:
        session_tools: Also offer ``start_episode`` and ``navigate``.
        strict: Mark each function ``strict`` (the schemas are not rewritten for it).
    """
    specs = make_toolbox().specs
    if session_tools:
        specs = (*session_toolbox().specs, *specs)
    return tools_to_openai(specs, strict=strict)


@dataclass(frozen=True)
class DispatchResult:
    """The answers to one assistant message.

    Attributes:
        messages: The ``role: tool`` messages to append, in call order.
        results: The same answers with their structured data, for the app.
        episode: The episode a call of this message closed (``finish``, ``navigate``), if any.
    """

    messages: tuple[dict[str, Any], ...]
    results: tuple[ToolResultMessage, ...]
    episode: Episode | None = None

    @property
    def finished(self) -> bool:
        """Whether a call in this message closed an episode."""
        return self.episode is not None


def _calls(message: Mapping[str, Any]) -> list[ToolCall]:
    """The tool calls of an assistant message; a call without a usable name stays a bad call."""
    raw_calls = message.get("tool_calls") or []
    if not isinstance(raw_calls, list):
        raw_calls = []
    calls: list[ToolCall] = []
    for i, raw in enumerate(raw_calls):
        raw = raw if isinstance(raw, Mapping) else {}
        fn = raw.get("function")
        fn = fn if isinstance(fn, Mapping) else {}
        call_id = str(raw.get("id") or f"call_{i + 1}")
        name = fn.get("name")
        args = fn.get("arguments")
        if not isinstance(name, str) or not name:
            calls.append(
                ToolCall(id=call_id, name="", raw_arguments=str(args or ""), parse_error="no name")
            )
            continue
        if args is not None and not isinstance(args, str | Mapping):
            args = json.dumps(args)
        calls.append(parse_tool_call(call_id, name, args))
    return calls


class OpenAIToolDispatcher:
    """Executes an OpenAI assistant message's ``tool_calls`` against a session.

    Calls run sequentially in the order the model emitted them. Once a call ends the episode
    (``finish``), the calls after it are answered "not executed" so every id still gets a reply.

    Args:
        session: The session the tools act on.
    """

    def __init__(self, session: NavSession) -> None:
        self.session = session

    def tools(self, *, session_tools: bool = False) -> list[dict[str, Any]]:
        """The tool definitions to send with each request."""
        return openai_tool_definitions(session_tools=session_tools)

    def dispatch(self, message: Mapping[str, Any]) -> DispatchResult:
        """Answer every tool call of ``message`` (a Chat Completions assistant message dict)."""
        if not isinstance(message, Mapping):
            return DispatchResult((), ())
        results: list[ToolResultMessage] = []
        episode: Episode | None = None
        ended = False
        for call in _calls(message):
            if ended:
                results.append(
                    error_result(call, "not executed: the episode ended", "not_executed")
                )
                continue
            if not call.name:
                results.append(
                    error_result(call, "the tool call has no function name; name one of the tools")
                )
                continue
            before = self.session.last_episode
            results.append(self.session.execute(call))
            if self.session.last_episode is not before:
                episode = self.session.last_episode
                ended = call.name == "finish"
        return DispatchResult(
            messages=tuple(message_to_openai(r) for r in results),
            results=tuple(results),
            episode=episode,
        )

    def __call__(self, message: Mapping[str, Any]) -> list[dict[str, Any]]:
        """Just the ``role: tool`` messages for ``message``."""
        return list(self.dispatch(message).messages)
