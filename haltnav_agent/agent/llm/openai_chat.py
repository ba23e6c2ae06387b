"""Any OpenAI-compatible Chat Completions server (OpenAI, vLLM, Ollama, llama.cpp, transformers).

Standard library only (``urllib``): no SDK dependency. Connection failures, HTTP 429 and 5xx are
retried with exponential backoff; other 4xx, timeouts and malformed replies raise
:class:`~haltnav_agent.errors.LLMError` with the server's own message. Whatever bytes a server
sends, :meth:`OpenAIChatLLM.complete` returns a response or raises ``LLMError``: bodies are size-
capped, JSON nesting is bounded and every field is checked before it is used.

Two replies are not errors: a tool call the server's own parser rejected (``transformers serve``
answers HTTP 400 "json parser could not parse ...") comes back as a malformed call for the loop
to feed back, and a reply cut off at ``max_tokens`` is asked for once more with twice the budget.
Arguments that do not parse (in a 200 reply or such a 400) are read as far as they are a call
of the offered tool (:mod:`~haltnav_agent.agent.llm.call_repair`): a small model that writes the
call and then copies the schema after it gets its call run, with a note in the result.
"""

from __future__ import annotations

import ast
import json
import logging
import math
import os
import re
import time
import urllib.error
import urllib.request
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from http.client import HTTPException
from typing import Any, BinaryIO, cast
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
    usage_from_openai,
)
from haltnav_agent.agent.llm.call_repair import repair_call
from haltnav_agent.agent.llm.tokens import estimate_usage
from haltnav_agent.errors import LLMError, UserError
from haltnav_agent.messages import (
    AssistantMessage,
    LLMResponse,
    LLMSettings,
    Message,
    ToolCall,
    ToolSpec,
)

__all__ = [
    "DEFAULT_BASE_URL",
    "DEFAULT_LOCAL_TIMEOUT_S",
    "DEFAULT_TIMEOUT_S",
    "MALFORMED_CALL_PATTERNS",
    "MAX_JSON_DEPTH",
    "MAX_REPLY_BYTES",
    "OpenAIChatLLM",
    "is_local_url",
]

DEFAULT_BASE_URL = "https://api.openai.com/v1"
DEFAULT_TIMEOUT_S = 60.0
DEFAULT_LOCAL_TIMEOUT_S = 600.0
"""The default for a server on this machine: a CPU server needs minutes for a turn."""
MAX_REPLY_BYTES = 32 * 1024 * 1024
"""Largest reply body read; a chat completion is kilobytes, so more is a broken server."""
MAX_JSON_DEPTH = 64
"""Deepest JSON nesting accepted in a reply (a completion needs about six levels)."""
MALFORMED_CALL_PATTERNS: tuple[re.Pattern[str], ...] = (
    # transformers serve: its response parser's errors on the model's <tool_call> text.
    re.compile(r"could not parse region as JSON|json: could not parse after dialect"),
    re.compile(r"^(python-call-list|xml-inline): "),
)
"""HTTP 400 messages that mean "the model wrote a tool call the server could not parse"."""

_LOOPBACK = {"localhost", "::1"}
_MAX_RETRY_AFTER_S = 30.0
_READ_CHUNK = 64 * 1024
_MAX_LISTED_MODELS = 20
_log = logging.getLogger(__name__)


def is_local_url(url: str) -> bool:
    """Whether ``url`` points at this machine (``localhost``, ``127.x.x.x``, ``::1``)."""
    host = (urlparse(url).hostname or "").lower()
    return host in _LOOPBACK or host.startswith("127.") or host.endswith(".localhost")


@dataclass(frozen=True)
class _Reply:
    status: int
    body: bytes


class _Retryable(Exception):
    """A failure worth another attempt (connection trouble, 429, 5xx)."""

    def __init__(self, message: str, retry_after: float | None = None) -> None:
        super().__init__(message)
        self.retry_after = retry_after


class _MalformedCall(Exception):
    """HTTP 400 because the server could not parse the tool call the model wrote."""

    def __init__(self, detail: str) -> None:
        super().__init__(detail)
        self.detail = detail


class OpenAIChatLLM:
    """A chat-completions backend over HTTP.

    Args:
        model: The model name the server expects. None asks the server (``GET /models``) on
            first use and takes the only model it serves (local servers pin one).
        base_url: Server root ending in ``/v1``; default ``$OPENAI_BASE_URL`` or the OpenAI API.
        api_key: Bearer token; default ``$HALTNAV_API_KEY`` then ``$OPENAI_API_KEY``. Local
            servers usually need none.
        timeout_s: Seconds to wait for one whole reply; default 60, or 600 for a server on
            this machine (:func:`is_local_url`). A timeout is not retried: the server may still
            be generating, and a retry would queue a second generation behind it.
        retries: Extra attempts after a connection error, 429 or 5xx.
        backoff_s: First retry delay, doubled each time (a ``Retry-After`` header wins, up to
            30 s).
        extra_headers: Added to every request (for example an org or project header).
        narrow_schemas: Put ``settings.allowed_values`` into the tool schemas as ``enum``, which
            servers with guided decoding enforce. Without constrained decoding an enum of every
            passage and area id is only prompt tokens (thousands on a large map).
        max_reply_bytes: Replies larger than this are refused.
        length_retry: Ask once more, with twice ``max_tokens``, when a reply is cut off before
            it holds a complete tool call; a second cut-off raises ``LLMError``.

    Raises:
        UserError: ``base_url`` is not an http(s) URL.
    """

    def __init__(
        self,
        model: str | None = None,
        *,
        base_url: str | None = None,
        api_key: str | None = None,
        timeout_s: float | None = None,
        retries: int = 2,
        backoff_s: float = 0.5,
        extra_headers: Mapping[str, str] | None = None,
        narrow_schemas: bool = True,
        max_reply_bytes: int = MAX_REPLY_BYTES,
        length_retry: bool = True,
    ) -> None:
        self.model = model or None
        self.base_url = (base_url or os.environ.get("OPENAI_BASE_URL") or DEFAULT_BASE_URL).rstrip(
            "/"
        )
        parsed = urlparse(self.base_url)
        if parsed.scheme not in ("http", "https") or not parsed.hostname:
            raise UserError(
                f"base_url {self.base_url!r} is not an http(s) URL; give the server's root, "
                "for example http://127.0.0.1:8000/v1"
            )
        if timeout_s is None:
            timeout_s = (
                DEFAULT_LOCAL_TIMEOUT_S if is_local_url(self.base_url) else DEFAULT_TIMEOUT_S
            )
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise UserError(f"timeout_s must be a positive number of seconds, got {timeout_s!r}")
        self._api_key = (
            api_key or os.environ.get("HALTNAV_API_KEY") or os.environ.get("OPENAI_API_KEY")
        )
        self.timeout_s = float(timeout_s)
        self.retries = max(0, retries)
        self.backoff_s = backoff_s
        self.extra_headers = dict(extra_headers or {})
        self.narrow_schemas = narrow_schemas
        self.max_reply_bytes = max_reply_bytes
        self.length_retry = length_retry
        # Loopback servers must not be sent through an http_proxy from the environment.
        handlers = [urllib.request.ProxyHandler({})] if is_local_url(self.base_url) else []
        self._opener = urllib.request.build_opener(*handlers)

    def __repr__(self) -> str:
        key = "set" if self._api_key else "none"
        return f"OpenAIChatLLM(model={self.model!r}, base_url={self.base_url!r}, api_key={key})"

    @property
    def url(self) -> str:
        """The chat-completions endpoint."""
        return f"{self.base_url}/chat/completions"

    # ---- models ----

    def list_models(self) -> tuple[str, ...]:
        """The model ids the server lists at ``GET /models``.

        Raises:
            LLMError: The server cannot be reached or its answer is not a model list.
        """
        url = f"{self.base_url}/models"
        reply = self._with_retries(lambda: self._request("GET", url), url)
        body = self._json(reply.body, url)
        data = body.get("data") if isinstance(body, Mapping) else None
        if not isinstance(data, list):
            raise LLMError(f"malformed reply from {url}: no model list in {_preview(reply.body)}")
        return tuple(
            m["id"] for m in data if isinstance(m, Mapping) and isinstance(m.get("id"), str)
        )

    def resolve_model(self) -> str:
        """The model to request: the one given, else the only one the server serves.

        Raises:
            LLMError: The server lists no model or several (the message names them), or the
                list cannot be read.
        """
        if self.model:
            return self.model
        models = self.list_models()
        if len(models) == 1:
            self.model = models[0]
            return self.model
        where = f"{self.base_url}/models"
        if not models:
            raise LLMError(f"no model was given and {where} lists none; pass the model name")
        shown = ", ".join(models[:_MAX_LISTED_MODELS])
        more = f" and {len(models) - _MAX_LISTED_MODELS} more" if len(models) > 20 else ""
        raise LLMError(
            f"no model was given and {where} serves {len(models)}: {shown}{more}; "
            "choose one (haltnav: --model)"
        )

    # ---- one turn ----

    def request_body(
        self, messages: Sequence[Message], tools: Sequence[ToolSpec], settings: LLMSettings
    ) -> dict[str, Any]:
        """The JSON body :meth:`complete` sends.

        Raises:
            LLMError: A tool call in ``messages`` has no result, ``tool_choice`` names no tool,
                or no model was given and the server does not name exactly one.
        """
        missing = unanswered_tool_calls(messages)
        if missing:
            raise LLMError(
                f"every tool call needs a result before the next request; missing: {missing}"
            )
        body: dict[str, Any] = {
            "model": self.resolve_model(),
            "messages": messages_to_openai(messages, quote_unparsed=True),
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
                out, the server timed out, the reply is not a chat completion, or it was cut off
                at ``max_tokens`` twice.
        """
        try:
            response = self._complete_once(messages, tools, settings)
            if not (tools and response.finish_reason == "length" and _incomplete(response)):
                return response
            if not self.length_retry:
                raise _cut_off(settings.max_tokens)
            bigger = settings.model_copy(update={"max_tokens": 2 * settings.max_tokens})
            _log.info(
                "reply cut off at max_tokens=%d; asking again with %d",
                settings.max_tokens,
                bigger.max_tokens,
            )
            response = self._complete_once(messages, tools, bigger)
            if response.finish_reason == "length" and _incomplete(response):
                raise _cut_off(bigger.max_tokens)
            return response
        except _MalformedCall as exc:
            return self._malformed_call(messages, tools, exc.detail)

    def _complete_once(
        self, messages: Sequence[Message], tools: Sequence[ToolSpec], settings: LLMSettings
    ) -> LLMResponse:
        reply = self._post(json.dumps(self.request_body(messages, tools, settings)).encode())
        body = self._json(reply.body, self.url)
        try:
            response = parse_chat_completion(body, first_index=next_call_index(messages))
        except LLMError as exc:
            raise LLMError(f"{self.url}: {exc.message}") from None
        response = _repaired(response, tools)
        if usage_from_openai(body.get("usage")) is None:
            # Missing or unbelievable usage: estimate it so token budgets still apply.
            if "usage" in body:
                shown = _preview(json.dumps(body["usage"]).encode())
                _log.warning("%s sent an invalid usage %s; estimating it", self.url, shown)
            usage = estimate_usage(messages, tools, response.message)
            response = response.model_copy(update={"usage": usage})
        return response

    def _malformed_call(
        self, messages: Sequence[Message], tools: Sequence[ToolSpec], detail: str
    ) -> LLMResponse:
        """The server's parse error as a malformed call, so the loop feeds it back."""
        written = _written_call(detail)
        name, arguments = _split_call(written)
        offered = [t.name for t in tools]
        if name not in offered and len(offered) == 1:
            # With one tool offered the call can only have meant that tool.
            name = offered[0]
        reason = " ".join(
            line for line in detail.splitlines() if not line.startswith("Content:")
        ).strip()
        call = ToolCall(
            id=f"call_{next_call_index(messages)}",
            name=name,
            raw_arguments=arguments,
            parse_error=f"the server could not parse the call: {reason[:500]}",
        )
        message = AssistantMessage(tool_calls=(repair_call(call, tools),))
        return LLMResponse(
            message=message,
            usage=estimate_usage(messages, tools, message),
            finish_reason="tool_calls",
            model=self.model or "",
        )

    # ---- HTTP ----

    def _json(self, data: bytes, url: str) -> Any:
        """Parse a reply body with bounded nesting; anything else is ``LLMError``."""
        try:
            value = json.loads(data)
        except RecursionError:
            raise LLMError(f"malformed reply from {url}: JSON nested too deeply") from None
        except ValueError as exc:  # not JSON, not UTF-8, or a number past int's digit limit
            why = "not JSON" if isinstance(exc, json.JSONDecodeError | UnicodeError) else exc
            raise LLMError(f"malformed reply from {url}: {why}: {_preview(data)}") from None
        if _deeper_than(value, MAX_JSON_DEPTH):
            raise LLMError(
                f"malformed reply from {url}: JSON nested more than {MAX_JSON_DEPTH} levels"
            )
        return value

    def _post(self, payload: bytes) -> _Reply:
        """POST a chat-completions body, with retries."""
        return self._with_retries(lambda: self._request("POST", self.url, payload), self.url)

    def _with_retries(self, send: Any, url: str) -> _Reply:
        last = ""
        for attempt in range(self.retries + 1):
            try:
                return cast(_Reply, send())
            except _Retryable as exc:
                last, retry_after = str(exc), exc.retry_after
            if attempt < self.retries:
                delay = self.backoff_s * (2**attempt)
                if retry_after is not None:
                    delay = max(delay, min(retry_after, _MAX_RETRY_AFTER_S))
                time.sleep(delay)
        raise LLMError(f"{url} failed after {self.retries + 1} attempts; last error: {last}")

    def _request(self, method: str, url: str, payload: bytes | None = None) -> _Reply:
        headers = {
            "Accept": "application/json",
            "User-Agent": "haltnav-agent",
            **self.extra_headers,
        }
        if payload is not None:
            headers["Content-Type"] = "application/json"
        if self._api_key:
            headers["Authorization"] = f"Bearer {self._api_key}"
        request = urllib.request.Request(url, data=payload, headers=headers, method=method)
        deadline = time.monotonic() + self.timeout_s
        try:
            with self._opener.open(request, timeout=self.timeout_s) as resp:
                return _Reply(status=resp.status, body=self._read(resp, deadline, url))
        except urllib.error.HTTPError as exc:
            status = exc.code
            try:
                body = self._read(cast(BinaryIO, exc), deadline, url)
            except (OSError, HTTPException, AttributeError, ValueError):
                body = b""  # no readable body: the status alone has to do
            message = _server_message(body)
            if status == 429 or status >= 500:
                raise _Retryable(f"HTTP {status}: {message}", _retry_after(exc.headers)) from None
            if status == 400 and any(p.search(message) for p in MALFORMED_CALL_PATTERNS):
                raise _MalformedCall(message) from None
            hint = ""
            if status in (401, 403):
                hint = " (check the api_key argument or $HALTNAV_API_KEY / $OPENAI_API_KEY)"
            raise LLMError(f"{url} rejected the request: HTTP {status}: {message}{hint}") from None
        except TimeoutError:
            raise self._timeout(url) from None
        except urllib.error.URLError as exc:
            if isinstance(exc.reason, TimeoutError):
                raise self._timeout(url) from None
            raise _Retryable(f"cannot connect: {exc.reason}") from None
        except (HTTPException, ConnectionError) as exc:
            raise _Retryable(f"connection failed: {type(exc).__name__}: {exc}") from None
        except ValueError as exc:  # a URL that urllib cannot use (bad port, bad characters)
            raise LLMError(f"cannot send a request to {url}: {exc}") from None

    def _read(self, stream: BinaryIO, deadline: float, url: str) -> bytes:
        """The whole body, within the request's deadline and the size cap."""
        read = getattr(stream, "read1", stream.read)
        chunks: list[bytes] = []
        size = 0
        while True:
            if time.monotonic() > deadline:
                # A server that drips bytes resets every socket timeout; the deadline does not.
                raise self._timeout(url)
            chunk = read(_READ_CHUNK)
            if not chunk:
                return b"".join(chunks)
            size += len(chunk)
            if size > self.max_reply_bytes:
                raise LLMError(
                    f"{url} sent a reply larger than {self.max_reply_bytes} bytes "
                    "(max_reply_bytes); that is no chat completion"
                )
            chunks.append(chunk)

    def _timeout(self, url: str) -> LLMError:
        return LLMError(
            f"{url} did not answer within {self.timeout_s:g} s (timeout_s; haltnav: --timeout "
            "or $HALTNAV_LLM_TIMEOUT). The server may still be generating: requests sent now "
            "wait behind it"
        )


def _repaired(response: LLMResponse, tools: Sequence[ToolSpec]) -> LLMResponse:
    """``response`` with each call whose arguments did not parse read as far as it is a call."""
    calls = response.message.tool_calls
    fixed = tuple(repair_call(c, tools) for c in calls)
    if fixed == calls:
        return response
    message = response.message.model_copy(update={"tool_calls": fixed})
    return response.model_copy(update={"message": message})


def _incomplete(response: LLMResponse) -> bool:
    """No tool call, or one whose arguments were cut off."""
    calls = response.message.tool_calls
    return not calls or any(c.parse_error is not None for c in calls)


def _cut_off(max_tokens: int) -> LLMError:
    return LLMError(
        f"the reply was cut off at max_tokens={max_tokens} (finish_reason 'length') before it "
        "held a complete tool call; raise max_tokens (haltnav: --max-tokens or "
        "$HALTNAV_LLM_MAX_TOKENS)"
    )


_CONTENT = re.compile(r"^Content: (?P<lit>'(?:[^'\\]|\\.)*'|\"(?:[^\"\\]|\\.)*\")", re.M | re.S)
_CALL = re.compile(r'^\s*\{\s*"name"\s*:\s*"(?P<name>[^"\\]*)"\s*,\s*"arguments"\s*:\s*', re.S)


def _written_call(detail: str) -> str:
    """What the model wrote, from the ``Content: '...'`` line of a parser error."""
    m = _CONTENT.search(detail)
    if m is None:
        return ""
    try:
        text = ast.literal_eval(m.group("lit"))
    except (ValueError, SyntaxError, MemoryError, RecursionError):
        return ""
    return text.strip() if isinstance(text, str) else ""


def _split_call(written: str) -> tuple[str, str]:
    """``{"name": N, "arguments": A...`` as (N, A...); else no name and the text itself."""
    m = _CALL.match(written)
    if m is None:
        return "", written
    return m.group("name"), written[m.end() :]


def _deeper_than(value: Any, limit: int) -> bool:
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict | list):
            if depth > limit:
                return True
            children = item.values() if isinstance(item, dict) else item
            stack.extend((c, depth + 1) for c in children)
    return False


def _server_message(body: bytes) -> str:
    """The error text a server put in its body (OpenAI, vLLM, Ollama and FastAPI shapes)."""
    try:
        data = json.loads(body)
    except (ValueError, RecursionError):
        return _preview(body)
    if not isinstance(data, Mapping) or _deeper_than(data, MAX_JSON_DEPTH):
        return _preview(body)
    err = data.get("error")
    if isinstance(err, Mapping) and isinstance(err.get("message"), str) and err["message"]:
        return str(err["message"])[:4000]
    for key in ("error", "message", "detail"):
        value = data.get(key)
        if isinstance(value, str) and value:
            return value[:4000]
        if value:
            return _preview(json.dumps(value).encode())
    return _preview(body)


def _retry_after(headers: Any) -> float | None:
    try:
        value = float(headers.get("Retry-After"))
    except (TypeError, ValueError, AttributeError):
        return None
    return value if math.isfinite(value) and value >= 0 else None


def _preview(body: bytes, limit: int = 300) -> str:
    text = body[: limit * 4].decode("utf-8", errors="replace").strip()
    return repr(text if len(text) <= limit else text[:limit] + "...")
