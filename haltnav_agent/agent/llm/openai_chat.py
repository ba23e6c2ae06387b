"""Any OpenAI-compatible Chat Completions server (OpenAI, vLLM, Ollama, llama.cpp server).

Standard library only (``urllib``): no SDK dependency. Connection failures, HTTP 429 and 5xx are
retried with exponential backoff; other 4xx, timeouts and malformed replies raise
:class:`~haltnav_agent.errors.LLMError` with the server's own message.
"""

from __future__ import annotations

import json
import os
import time
import urllib.error
import urllib.request
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from http.client import HTTPException
from typing import Any
from urllib.parse import urlparse

from haltnav_agent.agent.codecs.common import (
    next_call_index,
    unanswered_tool_calls,
    with_allowed_values,
)
from haltnav_agent.agent.codecs.openai import (
    messages_to_openai,
    parse_chat_completion,
    tool_choice_to_openai,
    tools_to_openai,
)
from haltnav_agent.agent.llm.tokens import estimate_usage
from haltnav_agent.errors import LLMError
from haltnav_agent.messages import LLMResponse, LLMSettings, Message, ToolSpec

__all__ = ["DEFAULT_BASE_URL", "OpenAIChatLLM"]

DEFAULT_BASE_URL = "https://api.openai.com/v1"
_LOOPBACK = {"127.0.0.1", "localhost", "::1"}
_MAX_RETRY_AFTER_S = 30.0


@dataclass(frozen=True)
class _Reply:
    status: int
    body: bytes
    retry_after: float | None = None


class _Retryable(Exception):
    """A failure worth another attempt (connection trouble, 429, 5xx)."""

    def __init__(self, message: str, retry_after: float | None = None) -> None:
        super().__init__(message)
        self.retry_after = retry_after


class OpenAIChatLLM:
    """A chat-completions backend over HTTP.

    Args:
        model: The model name the server expects.
        base_url: Server root ending in ``/v1``; default ``$OPENAI_BASE_URL`` or the OpenAI API.
        api_key: Bearer token; default ``$HALTNAV_API_KEY`` then ``$OPENAI_API_KEY``. Local
            servers usually need none.
        timeout_s: Seconds to wait for one reply. A timeout is not retried: the server may still
            be generating, and a retry would queue a second generation behind it.
        retries: Extra attempts after a connection error, 429 or 5xx.
        backoff_s: First retry delay, doubled each time (a ``Retry-After`` header wins, up to
            30 s).
        extra_headers: Added to every request (for example an org or project header).
        narrow_schemas: Put ``settings.allowed_values`` into the tool schemas as ``enum``, which
            servers with guided decoding enforce.
    """

    def __init__(
        self,
        model: str,
        *,
        base_url: str | None = None,
        api_key: str | None = None,
        timeout_s: float = 60.0,
        retries: int = 2,
        backoff_s: float = 0.5,
        extra_headers: Mapping[str, str] | None = None,
        narrow_schemas: bool = True,
    ) -> None:
        self.model = model
        self.base_url = (base_url or os.environ.get("OPENAI_BASE_URL") or DEFAULT_BASE_URL).rstrip(
            "/"
        )
        self._api_key = (
            api_key or os.environ.get("HALTNAV_API_KEY") or os.environ.get("OPENAI_API_KEY")
        )
        self.timeout_s = timeout_s
        self.retries = max(0, retries)
        self.backoff_s = backoff_s
        self.extra_headers = dict(extra_headers or {})
        self.narrow_schemas = narrow_schemas
        host = urlparse(self.base_url).hostname or ""
        # Loopback servers must not be sent through an http_proxy from the environment.
        handlers = [urllib.request.ProxyHandler({})] if host in _LOOPBACK else []
        self._opener = urllib.request.build_opener(*handlers)

    def __repr__(self) -> str:
        key = "set" if self._api_key else "none"
        return f"OpenAIChatLLM(model={self.model!r}, base_url={self.base_url!r}, api_key={key})"

    @property
    def url(self) -> str:
        """The chat-completions endpoint."""
        return f"{self.base_url}/chat/completions"

    def request_body(
        self, messages: Sequence[Message], tools: Sequence[ToolSpec], settings: LLMSettings
    ) -> dict[str, Any]:
        """The JSON body :meth:`complete` sends.

        Raises:
            LLMError: A tool call in ``messages`` has no result, or ``tool_choice`` names no tool.
        """
        missing = unanswered_tool_calls(messages)
        if missing:
            raise LLMError(
                f"every tool call needs a result before the next request; missing: {missing}"
            )
        body: dict[str, Any] = {
            "model": self.model,
            "messages": messages_to_openai(messages),
            "temperature": settings.temperature,
            "max_tokens": settings.max_tokens,
        }
        if tools:
            if self.narrow_schemas:
                tools = [with_allowed_values(t, settings.allowed_values) for t in tools]
            body["tools"] = tools_to_openai(tools)
            body["tool_choice"] = tool_choice_to_openai(settings.tool_choice, tools)
            # Navigation tools move the robot, so calls come one at a time.
            body["parallel_tool_calls"] = False
        return body

    def complete(
        self, messages: Sequence[Message], tools: Sequence[ToolSpec], settings: LLMSettings
    ) -> LLMResponse:
        """One model turn.

        Raises:
            LLMError: The request was rejected (4xx, with the server's message), retries ran
                out, the server timed out, or the reply is not a chat completion.
        """
        payload = json.dumps(self.request_body(messages, tools, settings)).encode()
        reply = self._post_with_retries(payload)
        try:
            body = json.loads(reply.body)
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise LLMError(
                f"malformed reply from {self.url}: not JSON: {_preview(reply.body)}"
            ) from None
        try:
            response = parse_chat_completion(body, first_index=next_call_index(messages))
        except LLMError as exc:
            raise LLMError(f"{self.url}: {exc.message}") from None
        if not isinstance(body.get("usage"), Mapping):
            # Some servers leave usage out; estimate it so token budgets still apply.
            usage = estimate_usage(messages, tools, response.message)
            response = response.model_copy(update={"usage": usage})
        return response

    def _post_with_retries(self, payload: bytes) -> _Reply:
        last = ""
        for attempt in range(self.retries + 1):
            try:
                return self._post(payload)
            except _Retryable as exc:
                last, retry_after = str(exc), exc.retry_after
            if attempt < self.retries:
                delay = self.backoff_s * (2**attempt)
                if retry_after is not None:
                    delay = max(delay, min(retry_after, _MAX_RETRY_AFTER_S))
                time.sleep(delay)
        raise LLMError(f"{self.url} failed after {self.retries + 1} attempts; last error: {last}")

    def _post(self, payload: bytes) -> _Reply:
        headers = {
            "Content-Type": "application/json",
            "Accept": "application/json",
            "User-Agent": "haltnav-agent",
            **self.extra_headers,
        }
        if self._api_key:
            headers["Authorization"] = f"Bearer {self._api_key}"
        request = urllib.request.Request(self.url, data=payload, headers=headers, method="POST")
        try:
            with self._opener.open(request, timeout=self.timeout_s) as resp:
                return _Reply(status=resp.status, body=resp.read())
        except urllib.error.HTTPError as exc:
            body = exc.read()
            status = exc.code
            message = _server_message(body)
            if status == 429 or status >= 500:
                wait = _retry_after(exc.headers.get("Retry-After"))
                raise _Retryable(f"HTTP {status}: {message}", wait) from None
            hint = ""
            if status in (401, 403):
                hint = " (check the api_key argument or $HALTNAV_API_KEY / $OPENAI_API_KEY)"
            raise LLMError(
                f"{self.url} rejected the request: HTTP {status}: {message}{hint}"
            ) from None
        except TimeoutError:
            raise self._timeout() from None
        except urllib.error.URLError as exc:
            if isinstance(exc.reason, TimeoutError):
                raise self._timeout() from None
            raise _Retryable(f"cannot connect: {exc.reason}") from None
        except (HTTPException, ConnectionError) as exc:
            raise _Retryable(f"connection failed: {type(exc).__name__}: {exc}") from None

    def _timeout(self) -> LLMError:
        return LLMError(f"{self.url} did not answer within {self.timeout_s:g} s (timeout_s)")


def _server_message(body: bytes) -> str:
    """The error text a server put in its body (OpenAI, vLLM, Ollama and FastAPI shapes)."""
    try:
        data = json.loads(body)
    except (json.JSONDecodeError, UnicodeDecodeError):
        return _preview(body)
    if isinstance(data, Mapping):
        err = data.get("error")
        if isinstance(err, Mapping) and err.get("message"):
            return str(err["message"])
        for key in ("error", "message", "detail"):
            if data.get(key):
                return str(data[key])
    return _preview(body)


def _retry_after(value: str | None) -> float | None:
    try:
        return float(value) if value is not None else None
    except ValueError:
        return None


def _preview(body: bytes, limit: int = 300) -> str:
    text = body.decode("utf-8", errors="replace").strip()
    return repr(text if len(text) <= limit else text[:limit] + "...")
