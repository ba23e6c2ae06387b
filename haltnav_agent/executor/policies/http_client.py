"""A local policy that asks a remote VLN model server, in the StreamVLN ``/eval_vln`` style.

The body is JSON (:mod:`.wire` documents every field); no pickle is sent or accepted. Only the
standard library is used. Every failure (connection refused or lost, a socket timeout, a non-200
status, malformed JSON, an out-of-range action) raises :class:`~haltnav_agent.errors.BackendError`
with a message that names the server and what went wrong; the executor turns it into a ``failed``
snippet. Nothing can hang: each socket operation is bounded by ``timeout_s``.
"""

from __future__ import annotations

import http.client
import json
from collections.abc import Sequence
from typing import Any
from urllib.parse import urlsplit

from haltnav_agent.errors import BackendError, UserError
from haltnav_agent.executor.policies.wire import parse_actions, request_body
from haltnav_agent.types import Observation, Snippet

__all__ = ["HttpPolicy"]

_TRANSPORT_ERRORS = (OSError, http.client.HTTPException)


class HttpPolicy:
    """:class:`~haltnav_agent.protocols.LocalPolicy` over ``POST /eval_vln``.

    Args:
        url: The server, e.g. ``http://127.0.0.1:5801`` (``/eval_vln`` is added when the URL has
            no path) or the full endpoint URL.
        timeout_s: Bound on connecting and on each read from the socket.
        retries: Extra attempts after a transport failure (refused, lost, timeout) or a 503.
            Replies that arrived but are wrong are never retried.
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
        retries: int = 1,
        send_pose: bool = True,
        send_target: bool = True,
    ) -> None:
        parts = urlsplit(url)
        if parts.scheme not in ("http", "https") or not parts.hostname:
            raise UserError(f"policy URL {url!r} must look like http://HOST:PORT[/eval_vln]")
        if timeout_s <= 0:
            raise UserError(f"timeout_s must be > 0, got {timeout_s}")
        if retries < 0:
            raise UserError(f"retries must be >= 0, got {retries}")
        self.scheme = parts.scheme
        self.host = parts.hostname
        self.port = parts.port or (443 if parts.scheme == "https" else 80)
        self.path = parts.path if parts.path not in ("", "/") else "/eval_vln"
        self.url = f"{self.scheme}://{self.host}:{self.port}{self.path}"
        self.timeout_s = timeout_s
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
            BackendError: The server could not be reached, timed out or answered wrongly.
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
        status, raw = self._request("GET", "/health", None)
        if status != 200:
            raise BackendError(f"policy server {self.url}: /health answered HTTP {status}")
        obj = _json(raw, self.url)
        if not isinstance(obj, dict):
            raise BackendError(f"policy server {self.url}: /health is not a JSON object")
        return obj

    # ---- transport -------------------------------------------------------------------------

    def _post(self, payload: bytes) -> Any:
        last: BackendError | None = None
        for _ in range(self.retries + 1):
            try:
                status, raw = self._request("POST", self.path, payload)
            except BackendError as e:
                last = e
                continue
            self.requests += 1
            if status == 503:
                last = BackendError(f"policy server {self.url} is busy (HTTP 503)")
                continue
            if status != 200:
                detail = _error_text(raw)
                raise BackendError(f"policy server {self.url} answered HTTP {status}: {detail}")
            return _json(raw, self.url)
        assert last is not None
        raise BackendError(f"{last.message} (after {self.retries + 1} attempts)")

    def _request(self, method: str, path: str, payload: bytes | None) -> tuple[int, bytes]:
        cls = http.client.HTTPSConnection if self.scheme == "https" else http.client.HTTPConnection
        conn = cls(self.host, self.port, timeout=self.timeout_s)
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        try:
            conn.request(method, path, body=payload, headers=headers)
            resp = conn.getresponse()
            return resp.status, resp.read()
        except TimeoutError:
            raise BackendError(
                f"policy server {self.url} did not answer within {self.timeout_s:g} s"
            ) from None
        except ConnectionRefusedError:
            raise BackendError(
                f"policy server {self.url} refused the connection (is it running? "
                f"`haltnav serve-policy` starts the reference server)"
            ) from None
        except (http.client.RemoteDisconnected, ConnectionResetError, BrokenPipeError) as e:
            raise BackendError(f"policy server {self.url} dropped the connection ({e})") from None
        except _TRANSPORT_ERRORS as e:
            raise BackendError(f"policy server {self.url} cannot be reached: {e}") from None
        finally:
            conn.close()


def _json(raw: bytes, url: str) -> Any:
    try:
        return json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        text = raw[:80].decode("utf-8", "replace")
        raise BackendError(f"policy server {url}: malformed reply, not JSON: {text!r}") from None


def _error_text(raw: bytes) -> str:
    try:
        obj = json.loads(raw.decode("utf-8"))
        if isinstance(obj, dict) and "error" in obj:
            return str(obj["error"])
    except (UnicodeDecodeError, json.JSONDecodeError):
        pass
    return raw[:200].decode("utf-8", "replace") or "(empty body)"
