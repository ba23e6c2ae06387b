"""The reference ``/eval_vln`` server: any local policy (the built-in one by default) over HTTP.

Routes: ``POST /eval_vln`` (the JSON body of :mod:`.wire`) and ``GET /health``. The server keeps
one session (like StreamVLN's, which holds one model state) guarded by a lock, so concurrent
clients are served one request at a time. Like StreamVLN it latches STOP: once it has answered
``[0]`` it keeps answering ``[0]`` until the next ``reset``.

The request carries the snippet target (and passage) in the robot frame, so the server needs no
map: it places them on the odometry frame of the request's ``pose``. A client that sends no pose
gets dead reckoning from the actions the server returned (exact only while nothing collides).
"""

from __future__ import annotations

import json
import logging
import math
import threading
from collections.abc import Callable
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import numpy as np

from haltnav_agent.errors import HaltnavError, UserError
from haltnav_agent.executor.policies.wire import (
    DEPTH_SCALE,
    MAX_ACTION,
    decode_depth,
    decode_rgb,
    to_world,
)
from haltnav_agent.protocols import LocalPolicy
from haltnav_agent.types import Action, ActionSpace, Observation, Pose, Snippet, Target

__all__ = ["PolicyServer"]

log = logging.getLogger(__name__)

MAX_BODY_BYTES = 32 * 1024 * 1024
"""Largest request body accepted (a 640x480 RGB-D frame is well under 2 MB)."""


def _default_factory() -> LocalPolicy:
    from haltnav_agent.executor.policies.builtin import BuiltinPolicy

    return BuiltinPolicy()


class _Session:
    """The one policy session of a server (private)."""

    def __init__(self, policy: LocalPolicy, action_space: ActionSpace) -> None:
        self.policy = policy
        self.space = action_space
        self.lock = threading.Lock()
        self.snippet: Snippet | None = None
        self.terminated = False
        self.dead_reckoned = Pose(0.0, 0.0)
        self.requests = 0

    def handle(self, body: dict[str, Any]) -> list[int]:
        reset = body.get("reset", False)
        if not isinstance(reset, bool):
            raise UserError("'reset' must be true or false")
        instruction = body.get("instruction", "")
        if not isinstance(instruction, str):
            raise UserError("'instruction' must be a string")
        if reset or self.snippet is None:
            self.terminated = False
            self.dead_reckoned = Pose(0.0, 0.0)
            self.snippet = None
            self.policy.reset(instruction)
        if self.terminated:
            return [int(Action.STOP)]
        obs = self._observation(body)
        if self.snippet is None:
            self.snippet = _snippet(body, obs.pose, instruction)
        actions = [int(a) for a in self.policy.act(obs, self.snippet)]
        for a in actions:
            self._reckon(a)
            if a == Action.STOP:
                self.terminated = True
                return actions[: actions.index(a) + 1]
        return actions

    def _observation(self, body: dict[str, Any]) -> Observation:
        if "image" not in body:
            raise UserError("the request has no 'image'")
        rgb = decode_rgb(body["image"])
        scale = _number(body, "depth_scale", DEPTH_SCALE)
        if scale <= 0:
            raise UserError("'depth_scale' must be > 0")
        if "depth" in body:
            depth = decode_depth(body["depth"], scale)
            if depth.shape != rgb.shape[:2]:
                raise UserError(f"'depth' is {depth.shape}, 'image' is {rgb.shape[:2]}")
        else:
            depth = np.zeros(rgb.shape[:2], dtype=np.float32)
        cam = body.get("camera") or {}
        if not isinstance(cam, dict):
            raise UserError("'camera' must be an object")
        info: dict[str, Any] = {}
        if "height_m" in cam:
            info["camera_height_m"] = _number(cam, "height_m", 0.0)
        level = body.get("level")
        if level is not None and not isinstance(level, str):
            raise UserError("'level' must be a string or null")
        if "pose" in body:
            p = body["pose"]
            if not (isinstance(p, list) and len(p) == 3 and all(_is_num(v) for v in p)):
                raise UserError("'pose' must be [x, y, yaw]")
            pose = Pose(float(p[0]), float(p[1]), level, float(p[2]))
        else:
            d = self.dead_reckoned
            pose = Pose(d.x, d.y, level, d.yaw)
        step = body.get("step", self.requests)
        return Observation(
            rgb=rgb,
            depth=depth,
            pose=pose,
            step=int(step) if _is_num(step) else 0,
            hfov_deg=_number(cam, "hfov_deg", 79.0),
            info=info,
        )

    def _reckon(self, action: int) -> None:
        d = self.dead_reckoned
        if action == Action.FORWARD:
            f = self.space.forward_m
            self.dead_reckoned = Pose(
                d.x + f * math.cos(d.yaw), d.y + f * math.sin(d.yaw), d.level, d.yaw
            )
        elif action in (Action.TURN_LEFT, Action.TURN_RIGHT):
            sign = 1.0 if action == Action.TURN_LEFT else -1.0
            self.dead_reckoned = Pose(d.x, d.y, d.level, d.yaw + sign * self.space.turn_rad)


def _is_num(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _number(obj: dict[str, Any], key: str, default: float) -> float:
    v = obj.get(key, default)
    if not _is_num(v):
        raise UserError(f"'{key}' must be a finite number")
    return float(v)


def _point(v: Any, field: str) -> tuple[float, float]:
    if not (isinstance(v, list) and len(v) == 2 and all(_is_num(c) for c in v)):
        raise UserError(f"'{field}' must be [forward, left] in metres")
    return (float(v[0]), float(v[1]))


def _snippet(body: dict[str, Any], pose: Pose, instruction: str) -> Snippet:
    if "target" not in body:
        raise UserError(
            "the request has no 'target' ([forward, left] in the robot frame); "
            "this server's policy needs to know where the snippet ends"
        )
    tx, ty = to_world(pose, *_point(body["target"], "target"))
    segment = None
    if body.get("passage_segment") is not None:
        seg = body["passage_segment"]
        if not (isinstance(seg, list) and len(seg) == 2):
            raise UserError("'passage_segment' must be [[forward, left], [forward, left]]")
        a = to_world(pose, *_point(seg[0], "passage_segment"))
        b = to_world(pose, *_point(seg[1], "passage_segment"))
        segment = (a, b)
    radius = _number(body, "arrive_radius", 0.5)
    return Snippet(
        instruction=instruction,
        target=Target(tx, ty, pose.level),
        passage_segment=segment,
        arrive_radius=radius,
    )


class PolicyServer:
    """Serves a local policy over ``POST /eval_vln`` and ``GET /health``.

    Args:
        policy_factory: Builds the served policy once, at :meth:`start` (the built-in one by
            default).
        host: Interface to bind; loopback by default.
        port: TCP port; 0 picks a free one (see :attr:`port` after :meth:`start`).
        action_space: Step sizes used for dead reckoning when a client sends no pose.
    """

    def __init__(
        self,
        policy_factory: Callable[[], LocalPolicy] = _default_factory,
        host: str = "127.0.0.1",
        port: int = 0,
        *,
        action_space: ActionSpace | None = None,
    ) -> None:
        self.policy_factory = policy_factory
        self.host = host
        self.port = port
        self.action_space = action_space or ActionSpace()
        self._httpd: ThreadingHTTPServer | None = None
        self._thread: threading.Thread | None = None
        self.session: _Session | None = None

    @property
    def url(self) -> str:
        """The base URL (``http://host:port``)."""
        return f"http://{self.host}:{self.port}"

    def bind(self) -> PolicyServer:
        """Build the policy and bind the port (so :attr:`url` is final); returns self."""
        if self._httpd is not None:
            raise UserError(f"policy server {self.url} is already running")
        self.session = _Session(self.policy_factory(), self.action_space)
        httpd = ThreadingHTTPServer((self.host, self.port), _handler(self.session))
        httpd.daemon_threads = True
        self.port = int(httpd.server_address[1])
        self._httpd = httpd
        return self

    def start(self) -> PolicyServer:
        """Bind and serve in a background thread; returns self."""
        self.bind()
        assert self._httpd is not None
        # A short poll interval makes stop() quick (shutdown waits for the next poll).
        self._thread = threading.Thread(
            target=self._httpd.serve_forever,
            kwargs={"poll_interval": 0.05},
            name="haltnav-policy-server",
            daemon=True,
        )
        self._thread.start()
        return self

    def serve_forever(self) -> None:
        """Serve in this thread (binding first if needed) until :meth:`stop` or Ctrl-C."""
        if self._httpd is None:
            self.bind()
        assert self._httpd is not None
        try:
            self._httpd.serve_forever()
        finally:
            self._close()

    def stop(self) -> None:
        """Stop serving and release the port."""
        if self._httpd is None:
            return
        self._httpd.shutdown()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self._close()

    def __enter__(self) -> PolicyServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _close(self) -> None:
        if self._httpd is not None:
            self._httpd.server_close()
            self._httpd = None


def _handler(session: _Session) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        server_version = "haltnav-policy/1"
        protocol_version = "HTTP/1.1"

        def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 (stdlib name)
            log.debug("%s %s", self.address_string(), format % args)

        def do_GET(self) -> None:  # noqa: N802 (stdlib name)
            if self.path.rstrip("/") != "/health":
                self._reply(404, {"error": f"no route {self.path}; use POST /eval_vln"})
                return
            name = getattr(session.policy, "name", type(session.policy).__name__)
            self._reply(200, {"status": "ok", "policy": name, "max_action": MAX_ACTION})

        def do_POST(self) -> None:  # noqa: N802 (stdlib name)
            if self.path.rstrip("/") != "/eval_vln":
                self._reply(404, {"error": f"no route {self.path}; use POST /eval_vln"})
                return
            try:
                length = int(self.headers.get("Content-Length", ""))
            except ValueError:
                self._reply(411, {"error": "Content-Length is required"})
                return
            if length < 0 or length > MAX_BODY_BYTES:
                self._reply(413, {"error": f"body over {MAX_BODY_BYTES} bytes"})
                return
            raw = self.rfile.read(length)
            try:
                body = json.loads(raw.decode("utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError) as e:
                self._reply(400, {"error": f"body is not JSON: {e}"})
                return
            if not isinstance(body, dict):
                self._reply(400, {"error": "body must be a JSON object"})
                return
            with session.lock:
                session.requests += 1
                try:
                    actions = session.handle(body)
                    reason = getattr(session.policy, "last_reason", "")
                except UserError as e:
                    self._reply(400, {"error": e.message})
                    return
                except HaltnavError as e:
                    self._reply(500, {"error": e.message})
                    return
                except Exception as e:  # a policy bug must answer, not kill the handler
                    log.exception("policy failed")
                    self._reply(500, {"error": f"policy failed: {type(e).__name__}: {e}"})
                    return
            reply: dict[str, Any] = {"action": actions}
            if isinstance(reason, str) and reason:
                reply["reason"] = reason
            self._reply(200, reply)

        def _reply(self, status: int, obj: dict[str, Any]) -> None:
            data = json.dumps(obj).encode("utf-8")
            self.send_response(status)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

    return Handler
