"""A local policy that asks a remote VLN model server, in the StreamVLN ``/eval_vln`` style.

The body is JSON (:mod:`.wire` documents every field); no pickle is sent or accepted. Only the
standard library is used. Every failure (connection refused or lost, a timeout, a non-200 status,
a reply over the size cap, malformed JSON, an out-of-range action) raises
:class:`~haltnav_agent.errors.BackendError` with a message that names the server and what went
wrong, and ``backend`` set to its URL; the executor turns it into a ``failed`` snippet, and the
dispatcher loop ends the episode ``backend_error`` after a few such snippets in a row.

Nothing can hang or flood memory: ``timeout_s`` bounds connecting and each socket read,
``deadline_s`` the whole :meth:`HttpPolicy.act` call (retries included; a watchdog shuts the socket
when it passes, so a server that drips one byte at a time cannot stretch it), and
``max_reply_bytes`` the reply, which is read in bounded chunks and refused as soon as it is over.
"""

from __future__ import annotations

import contextlib
import http.client
import json
import os
import socket
import threading
import time
from collections.abc import Sequence
from typing import Any
from urllib.parse import urlsplit

from haltnav_agent.errors import BackendError, UserError
from haltnav_agent.executor.policies.wire import parse_actions, request_body
from haltnav_agent.types import Observation, Snippet

__all__ = ["DEFAULT_DEADLINE_S", "DEFAULT_MAX_REPLY_BYTES", "HttpPolicy"]

DEFAULT_DEADLINE_S = 30.0
"""Bound on one :meth:`HttpPolicy.act` call, retries included (``HALTNAV_POLICY_DEADLINE_S``)."""

DEFAULT_MAX_REPLY_BYTES = 1024 * 1024
"""Largest reply read (env ``HALTNAV_POLICY_MAX_REPLY_BYTES``); an action chunk is a few bytes."""

_CHUNK = 64 * 1024
_TRANSPORT_ERRORS = (OSError, http.client.HTTPException)


class _OverCap(BackendError):
    """A reply over the size cap: it arrived, so it is not retried (private)."""


def _env_number(name: str, default: float) -> float:
    raw = os.environ.get(name)
    if raw is None or not raw.strip():
        return default
    try:
        value = float(raw)
    except ValueError:
        raise UserError(f"environment variable {name}={raw!r} must be a number") from None
    if not value > 0 or value == float("inf"):
        raise UserError(f"environment variable {name}={raw!r} must be a finite number > 0")
    return value


class HttpPolicy:
    """:class:`~haltnav_agent.protocols.LocalPolicy` over ``POST /eval_vln``.

    Args:
        url: The server, e.g. ``http://127.0.0.1:5801`` (``/eval_vln`` is added when the URL has
            no path) or the full endpoint URL.
        timeout_s: Bound on connecting and on each read from the socket.
        deadline_s: Bound on one whole :meth:`act` call (connect, send, every read, retries);
            default ``HALTNAV_POLICY_DEADLINE_S`` or :data:`DEFAULT_DEADLINE_S`.
        max_reply_bytes: Largest reply body accepted; default ``HALTNAV_POLICY_MAX_REPLY_BYTES``
            or :data:`DEFAULT_MAX_REPLY_BYTES`.
        retries: Extra attempts after a transport failure (refused, lost, timeout) or a 503,
            while the deadline allows. Replies that arrived but are wrong are never retried.
        send_pose: Send the odometry pose (servers with memory need it).
        send_target: Send the snippet's target and passage in the robot frame (map-aware servers
            such as ``haltnav serve-policy`` need them; plain VLN models ignore them).
    """

    name = "http"

    def __init__(
        self,
        url: str,
        *,
        timeout_s: float = 10.0,
        deadline_s: float | None = None,
        max_reply_bytes: int | None = None,
        retries: int = 1,
        send_pose: bool = True,
        send_target: bool = True,
    ) -> None:
        parts = urlsplit(url)
        if parts.scheme not in ("http", "https") or not parts.hostname:
            raise UserError(f"policy URL {url!r} must look like http://HOST:PORT[/eval_vln]")
        if deadline_s is None:
            deadline_s = _env_number("HALTNAV_POLICY_DEADLINE_S", DEFAULT_DEADLINE_S)
        if max_reply_bytes is None:
            max_reply_bytes = int(
                _env_number("HALTNAV_POLICY_MAX_REPLY_BYTES", DEFAULT_MAX_REPLY_BYTES)
            )
        if not timeout_s > 0:
            raise UserError(f"timeout_s must be > 0, got {timeout_s}")
        if not 0 < deadline_s < float("inf"):
            raise UserError(f"deadline_s must be a finite number > 0, got {deadline_s}")
        if max_reply_bytes < 1:
            raise UserError(f"max_reply_bytes must be >= 1, got {max_reply_bytes}")
        if retries < 0:
            raise UserError(f"retries must be >= 0, got {retries}")
        self.scheme = parts.scheme
        self.host = parts.hostname
        self.port = parts.port or (443 if parts.scheme == "https" else 80)
        self.path = parts.path if parts.path not in ("", "/") else "/eval_vln"
        self.url = f"{self.scheme}://{self.host}:{self.port}{self.path}"
        self.timeout_s = timeout_s
        self.deadline_s = deadline_s
        self.max_reply_bytes = max_reply_bytes
        self.retries = retries
        self.send_pose = send_pose
        self.send_target = send_target
        self._instruction = ""
        self._reset_pending = True
        self.requests = 0
        self.last_reason = ""

    def reset(self, instruction: str) -> None:
        """Start a new snippet: the next request carries ``reset: true``."""
        self._instruction = instruction
        self._reset_pending = True
        self.last_reason = ""

    def act(self, observation: Observation, snippet: Snippet) -> Sequence[int]:
        """Send the observation, return the server's action chunk.

        Raises:
            BackendError: The server could not be reached, missed the deadline or answered
                wrongly.
        """
        body = request_body(
            observation,
            snippet,
            reset=self._reset_pending,
            instruction=self._instruction or snippet.instruction,
            send_pose=self.send_pose,
            send_target=self.send_target,
        )
        reply = self._post(json.dumps(body).encode("utf-8"))
        actions = parse_actions(reply, where=f"policy server {self.url}")
        self._reset_pending = False
        reason = reply.get("reason") if isinstance(reply, dict) else None
        self.last_reason = reason if isinstance(reason, str) else ""
        return actions

    def health(self) -> dict[str, Any]:
        """``GET /health`` of the server (raises :class:`BackendError` if it is not there)."""
        deadline = time.monotonic() + self.deadline_s
        status, raw = self._request("GET", "/health", None, deadline)
        if status != 200:
            raise self._error(f"answered /health with HTTP {status}")
        obj = self._json(raw)
        if not isinstance(obj, dict):
            raise self._error("answered /health with something other than a JSON object")
        return obj

    # ---- transport -------------------------------------------------------------------------

    def _error(self, what: str) -> BackendError:
        return BackendError(f"policy server {self.url} {what}", backend=self.url)

    def _post(self, payload: bytes) -> Any:
        deadline = time.monotonic() + self.deadline_s
        last: BackendError | None = None
        attempts = 0
        for _ in range(self.retries + 1):
            if attempts and time.monotonic() >= deadline:
                break
            attempts += 1
            try:
                status, raw = self._request("POST", self.path, payload, deadline)
            except _OverCap:
                raise
            except BackendError as e:
                last = e
                continue
            self.requests += 1
            if status == 503:
                last = self._error("is busy (HTTP 503)")
                continue
            if status != 200:
                raise self._error(f"answered HTTP {status}: {_error_text(raw)}")
            return self._json(raw)
        assert last is not None
        plural = "s" if attempts != 1 else ""
        raise BackendError(f"{last.message} (after {attempts} attempt{plural})", backend=self.url)

    def _request(
        self, method: str, path: str, payload: bytes | None, deadline: float
    ) -> tuple[int, bytes]:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise self._deadline_error()
        cls = http.client.HTTPSConnection if self.scheme == "https" else http.client.HTTPConnection
        conn = cls(self.host, self.port, timeout=min(self.timeout_s, remaining))
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        expired = threading.Event()

        def expire() -> None:
            # Per-read timeouts cannot bound a server that drips bytes: closing the socket from
            # here wakes whatever read or write is blocked on it.
            expired.set()
            sock = conn.sock
            if sock is not None:
                with contextlib.suppress(OSError):
                    sock.shutdown(socket.SHUT_RDWR)

        watchdog = threading.Timer(remaining, expire)
        watchdog.daemon = True
        watchdog.start()
        try:
            conn.connect()
            if expired.is_set():  # the deadline passed while connecting (no socket to shut yet)
                raise self._deadline_error()
            conn.request(method, path, body=payload, headers=headers)
            resp = conn.getresponse()
            raw = self._read_body(resp)
            if expired.is_set():  # a shut socket can look like a clean end of the body
                raise self._deadline_error()
            return resp.status, raw
        except BackendError:
            raise
        except TimeoutError:
            if expired.is_set():
                raise self._deadline_error() from None
            raise self._error(f"did not answer within {self.timeout_s:g} s") from None
        except ConnectionRefusedError:
            raise self._error(
                "refused the connection (is it running? "
                "`haltnav serve-policy` starts the reference server)"
            ) from None
        except _TRANSPORT_ERRORS as e:
            if expired.is_set():
                raise self._deadline_error() from None
            dropped = (http.client.RemoteDisconnected, ConnectionResetError, BrokenPipeError)
            if isinstance(e, dropped):
                raise self._error(f"dropped the connection ({e})") from None
            raise self._error(f"cannot be reached: {e}") from None
        finally:
            watchdog.cancel()
            conn.close()

    def _deadline_error(self) -> BackendError:
        return self._error(
            f"did not complete the request within the {self.deadline_s:g} s deadline "
            f"(deadline_s / HALTNAV_POLICY_DEADLINE_S)"
        )

    def _read_body(self, resp: http.client.HTTPResponse) -> bytes:
        cap = self.max_reply_bytes
        declared = resp.getheader("Content-Length")
        if declared is not None and declared.strip().isdigit() and int(declared) > cap:
            raise self._over_cap(f"Content-Length {int(declared)}")
        chunks: list[bytes] = []
        total = 0
        while True:
            chunk = resp.read(min(_CHUNK, cap + 1 - total))
            if not chunk:
                return b"".join(chunks)
            total += len(chunk)
            if total > cap:
                raise self._over_cap(f"stopped reading at {total} bytes")
            chunks.append(chunk)

    def _over_cap(self, what: str) -> BackendError:
        return _OverCap(
            f"policy server {self.url} sent a reply over the {self.max_reply_bytes}-byte cap "
            f"({what}; max_reply_bytes / HALTNAV_POLICY_MAX_REPLY_BYTES)",
            backend=self.url,
        )

    def _json(self, raw: bytes) -> Any:
        try:
            return json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError):
            text = raw[:80].decode("utf-8", "replace")
            raise self._error(f"sent a malformed reply, not JSON: {text!r}") from None


def _error_text(raw: bytes) -> str:
    try:
        obj = json.loads(raw.decode("utf-8"))
        if isinstance(obj, dict) and "error" in obj:
            return str(obj["error"])[:200]
    except (UnicodeDecodeError, ValueError, RecursionError):
        pass
    return raw[:200].decode("utf-8", "replace") or "(empty body)"
