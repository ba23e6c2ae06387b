"""A loopback HTTP server that speaks OpenAI Chat Completions and replays scripted replies.

It validates requests the way the real API does (auth, JSON body, tool declarations, every
``tool_call_id`` answered), lists its models at ``GET /v1/models``, and can inject faults (status
codes, delays, garbage or byte-dripped bodies, odd ``usage`` and ``finish_reason`` values), so
the real :class:`~haltnav_agent.agent.llm.openai_chat.OpenAIChatLLM` is tested over real sockets.
Re-exported by :mod:`haltnav_agent.testing`.
"""

from __future__ import annotations

import json
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any, cast

from haltnav_agent.agent.codecs.openai import message_to_openai
from haltnav_agent.agent.llm.scripted import Reply, to_assistant
from haltnav_agent.agent.llm.tokens import estimate_tokens
from haltnav_agent.messages import LLMResponse

__all__ = ["FakeOpenAIServer", "RecordedRequest"]

UNANSWERED = (
    "An assistant message with 'tool_calls' must be followed by tool messages responding to "
    "each 'tool_call_id'. The following tool_call_ids did not have response messages: {ids}"
)
ORPHAN = (
    "Invalid parameter: messages with role 'tool' must be a response to a preceeding message "
    "with 'tool_calls'."
)


@dataclass(frozen=True)
class RecordedRequest:
    """One request the server received.

    Attributes:
        method: HTTP method.
        path: Request path.
        headers: Request headers (lower-case names).
        body: The parsed JSON body, or None when it was not JSON.
    """

    method: str
    path: str
    headers: dict[str, str]
    body: Any


_UNSET: Any = object()


@dataclass(frozen=True)
class _Entry:
    kind: str  # "reply", "error" or "raw"
    reply: Reply | None = None
    status: int = 200
    body: str | bytes = ""
    delay_s: float = 0.0
    headers: dict[str, str] = field(default_factory=dict)
    drip_s: float = 0.0
    usage: Any = _UNSET
    finish_reason: Any = _UNSET


def _error_body(message: str, kind: str = "invalid_request_error", code: str | None = None) -> str:
    return json.dumps({"error": {"message": message, "type": kind, "param": None, "code": code}})


def _check_chat_request(body: Any) -> str | None:
    """What the real API would reject in a chat-completions body, or None if it is valid."""
    if not isinstance(body, dict):
        return "We could not parse the JSON body of your request."
    if not isinstance(body.get("model"), str):
        return "you must provide a model parameter"
    messages = body.get("messages")
    if not isinstance(messages, list) or not messages:
        return "Invalid 'messages': empty array. Expected an array with minimum length 1."
    tools = body.get("tools")
    if "tool_choice" in body and not tools:
        return (
            "Invalid value for 'tool_choice': 'tool_choice' is only allowed when 'tools' are "
            "specified."
        )
    for i, t in enumerate(tools or []):
        fn = t.get("function") if isinstance(t, dict) else None
        if not isinstance(t, dict) or t.get("type") != "function" or not isinstance(fn, dict):
            return f"Invalid value for 'tools[{i}]': expected a function tool."
        if not isinstance(fn.get("name"), str):
            return f"Missing required parameter: 'tools[{i}].function.name'."
    pending: list[str] = []
    for i, m in enumerate(messages):
        role = m.get("role") if isinstance(m, dict) else None
        if role == "tool":
            if m.get("tool_call_id") not in pending:
                return ORPHAN
            pending.remove(m["tool_call_id"])
            continue
        if pending:
            return UNANSWERED.format(ids=", ".join(pending))
        if role == "assistant":
            for j, c in enumerate(m.get("tool_calls") or []):
                if not isinstance(c.get("function", {}).get("arguments"), str):
                    return (
                        f"Invalid type for 'messages[{i}].tool_calls[{j}].function.arguments': "
                        "expected a string, but got an object instead."
                    )
                pending.append(c.get("id"))
        elif role not in ("system", "user", "developer"):
            return (
                f"Invalid value: '{role}'. Supported values are: 'system', 'assistant', "
                "'user', 'tool'."
            )
    if pending:
        return UNANSWERED.format(ids=", ".join(pending))
    return None


class FakeOpenAIServer:
    """A scripted OpenAI-compatible server on ``127.0.0.1`` (a free port); a context manager.

    Args:
        api_key: If given, requests must carry ``Authorization: Bearer <api_key>`` (else 401).
        model: Model name reported when the request names none.
        models: What ``GET /v1/models`` lists; default ``(model,)``. A string is sent as the
            whole body instead (to test clients against broken model lists).

    Script it with :meth:`reply`, :meth:`fail` and :meth:`garbage`; entries are used in order,
    one per chat request. A request arriving with an empty script gets HTTP 400 saying so.
    """

    __test__ = False

    def __init__(
        self,
        *,
        api_key: str | None = None,
        model: str = "fake-model",
        models: tuple[str, ...] | str | None = None,
    ) -> None:
        self.api_key = api_key
        self.model = model
        self.models: tuple[str, ...] | str = (model,) if models is None else models
        self._script: deque[_Entry] = deque()
        self._requests: list[RecordedRequest] = []
        self._lock = threading.Lock()
        self._httpd: ThreadingHTTPServer | None = None
        self._thread: threading.Thread | None = None

    # ---- scripting ----

    def reply(
        self,
        reply: Reply,
        *,
        delay_s: float = 0.0,
        usage: Any = _UNSET,
        finish_reason: Any = _UNSET,
    ) -> FakeOpenAIServer:
        """Queue an assistant reply (a message, text, a call or a list of calls).

        Args:
            reply: What the assistant says.
            delay_s: Wait this long before answering.
            usage: Send this as ``usage`` instead of the counted tokens (any JSON value, or
                None to leave the field out).
            finish_reason: Send this as ``choices[0].finish_reason`` (any JSON value).
        """
        entry = _Entry(
            "reply", reply=reply, delay_s=delay_s, usage=usage, finish_reason=finish_reason
        )
        return self._push(entry)

    def fail(
        self,
        status: int = 500,
        message: str = "The server had an error while processing your request.",
        *,
        times: int = 1,
        delay_s: float = 0.0,
        headers: dict[str, str] | None = None,
    ) -> FakeOpenAIServer:
        """Queue ``times`` HTTP errors with an OpenAI-style error body."""
        kind = "server_error" if status >= 500 else "invalid_request_error"
        for _ in range(times):
            self._push(
                _Entry(
                    "error",
                    status=status,
                    body=_error_body(message, kind),
                    delay_s=delay_s,
                    headers=dict(headers or {}),
                )
            )
        return self

    def garbage(
        self,
        body: str | bytes = "<html>502 Bad Gateway</html>",
        *,
        status: int = 200,
        drip_s: float = 0.0,
    ) -> FakeOpenAIServer:
        """Queue a reply with this exact body (not necessarily a chat completion).

        Args:
            body: The body, sent as is.
            status: The HTTP status.
            drip_s: Send the body one byte at a time, this many seconds apart (a server that
                keeps every socket read alive but never finishes).
        """
        return self._push(_Entry("raw", status=status, body=body, drip_s=drip_s))

    def _push(self, entry: _Entry) -> FakeOpenAIServer:
        with self._lock:
            self._script.append(entry)
        return self

    def clear(self) -> int:
        """Drop the script entries not used yet (an episode that ended early left them)."""
        with self._lock:
            n = len(self._script)
            self._script.clear()
        return n

    @property
    def pending(self) -> int:
        """Script entries not used yet."""
        with self._lock:
            return len(self._script)

    @property
    def requests(self) -> list[RecordedRequest]:
        """Every request received so far (a copy)."""
        with self._lock:
            return list(self._requests)

    # ---- lifecycle ----

    @property
    def base_url(self) -> str:
        """``http://127.0.0.1:<port>/v1``.

        Raises:
            RuntimeError: The server is not running.
        """
        if self._httpd is None:
            raise RuntimeError("FakeOpenAIServer is not started; use it as a context manager")
        return f"http://127.0.0.1:{self._httpd.server_address[1]}/v1"

    def start(self) -> FakeOpenAIServer:
        """Bind a free loopback port and serve in a daemon thread."""
        httpd = ThreadingHTTPServer(("127.0.0.1", 0), _Handler)
        httpd.daemon_threads = True
        httpd.block_on_close = False
        cast(Any, httpd).fake = self
        self._httpd = httpd
        # A short poll interval keeps stop() (and so each test's teardown) fast.
        self._thread = threading.Thread(
            target=httpd.serve_forever, kwargs={"poll_interval": 0.02}, daemon=True
        )
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and close the socket."""
        if self._httpd is not None:
            self._httpd.shutdown()
            self._httpd.server_close()
            self._httpd = None

    def __enter__(self) -> FakeOpenAIServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ---- serving ----

    def _handle(self, method: str, path: str, headers: dict[str, str], raw: bytes) -> _Entry:
        try:
            body = json.loads(raw) if raw else None
        except (json.JSONDecodeError, UnicodeDecodeError):
            body = None
        with self._lock:
            self._requests.append(RecordedRequest(method, path, headers, body))
            n = len(self._requests)
        if self.api_key is not None and headers.get("authorization") != f"Bearer {self.api_key}":
            given = headers.get("authorization", "").removeprefix("Bearer ")
            masked = f"{given[:3]}***{given[-2:]}" if given else "(none)"
            return _Entry(
                "raw",
                status=401,
                body=_error_body(
                    f"Incorrect API key provided: {masked}. You can find your API key at "
                    "https://platform.openai.com/account/api-keys.",
                    code="invalid_api_key",
                ),
            )
        if method == "GET" and path.rstrip("/") == "/v1/models":
            if isinstance(self.models, str):
                return _Entry("raw", body=self.models)
            data = [{"id": m, "object": "model", "owned_by": "fake"} for m in self.models]
            return _Entry("raw", body=json.dumps({"object": "list", "data": data}))
        if method != "POST" or path.rstrip("/") != "/v1/chat/completions":
            return _Entry("raw", status=404, body=_error_body(f"Invalid URL ({method} {path})"))
        with self._lock:
            entry = self._script[0] if self._script else None
            if entry is not None and entry.kind != "reply":
                return self._script.popleft()
        problem = _check_chat_request(body)
        if problem is not None:
            return _Entry("raw", status=400, body=_error_body(problem))
        with self._lock:
            if not self._script:
                return _Entry(
                    "raw",
                    status=400,
                    body=_error_body(f"FakeOpenAIServer has no scripted reply left (request {n})"),
                )
            entry = self._script.popleft()
        return _Entry(
            "raw",
            body=json.dumps(self._completion(entry, cast(dict[str, Any], body), n)),
            delay_s=entry.delay_s,
        )

    def _completion(self, entry: _Entry, body: dict[str, Any], n: int) -> dict[str, Any]:
        first = 1 + sum(
            len(m.get("tool_calls") or []) for m in body["messages"] if m.get("role") == "assistant"
        )
        got = to_assistant(cast(Reply, entry.reply), first)
        message = got.message if isinstance(got, LLMResponse) else got
        wire = message_to_openai(message)
        finish = "tool_calls" if message.tool_calls else "stop"
        prompt = estimate_tokens(json.dumps(body["messages"]) + json.dumps(body.get("tools", [])))
        completion = estimate_tokens(json.dumps(wire))
        if isinstance(got, LLMResponse):
            finish = got.finish_reason
            prompt, completion = got.usage.prompt_tokens, got.usage.completion_tokens
        out: dict[str, Any] = {
            "id": f"chatcmpl-fake-{n}",
            "object": "chat.completion",
            "created": int(time.time()),
            "model": body.get("model") or self.model,
            "choices": [{"index": 0, "message": wire, "logprobs": None, "finish_reason": finish}],
            "usage": {
                "prompt_tokens": prompt,
                "completion_tokens": completion,
                "total_tokens": prompt + completion,
            },
        }
        if entry.finish_reason is not _UNSET:
            out["choices"][0]["finish_reason"] = entry.finish_reason
        if entry.usage is None:
            del out["usage"]
        elif entry.usage is not _UNSET:
            out["usage"] = entry.usage
        return out


class _Handler(BaseHTTPRequestHandler):
    def _serve(self) -> None:
        fake: FakeOpenAIServer = cast(Any, self.server).fake
        length = int(self.headers.get("Content-Length") or 0)
        raw = self.rfile.read(length) if length else b""
        headers = {k.lower(): v for k, v in self.headers.items()}
        entry = fake._handle(self.command, self.path, headers, raw)
        if entry.delay_s:
            time.sleep(entry.delay_s)
        payload = entry.body.encode() if isinstance(entry.body, str) else entry.body
        try:
            self.send_response(entry.status)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(payload)))
            for k, v in entry.headers.items():
                self.send_header(k, v)
            self.end_headers()
            if not entry.drip_s:
                self.wfile.write(payload)
                return
            for i in range(len(payload)):
                self.wfile.write(payload[i : i + 1])
                self.wfile.flush()
                if fake._httpd is None:
                    return  # stopped
                time.sleep(entry.drip_s)
        except (BrokenPipeError, ConnectionResetError):
            pass  # the client gave up (a timeout test); nothing to answer

    do_POST = _serve
    do_GET = _serve

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002
        """Keep test output quiet."""
