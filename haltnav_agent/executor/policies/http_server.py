"""The reference ``/eval_vln`` server: any local policy (the built-in one by default) over HTTP.

Routes: ``POST /eval_vln`` (the JSON body of :mod:`.wire`) and ``GET /health``. The server keeps
one session (like StreamVLN's, which holds one model state) guarded by a lock, so concurrent
clients are served one request at a time. Like StreamVLN it latches STOP: once it has answered
``[0]`` it keeps answering ``[0]`` until the next ``reset``.

The request carries the snippet target (and passage) in the robot frame, so the server needs no
map: it places them on the odometry frame of the request's ``pose``. A client that sends no pose
gets dead reckoning from the actions the server returned (exact only while nothing collides).

Every request gets an answer, and no client can hold the server (see :class:`ServerLimits`):

- a request is validated and its images decoded *before* the session lock is taken, and an image
  whose header claims more than ``max_image_pixels`` is refused (413) without being decoded;
- bad input gets a 400 (413 for sizes) ``{"error": ..., "field": ...}`` naming the field, never a
  500; bodies nested deeper than ``max_json_depth`` are refused;
- a connection must deliver each whole request within ``request_timeout_s`` of the server
  starting to wait for it (idle keep-alive connections and slowloris drips are shut then);
- at most ``max_connections`` connections are served at once; one over that gets a 503 with
  ``Retry-After`` (its request is read and dropped so the reply is not lost to a TCP reset), as
  does a request that waits more than ``busy_timeout_s`` for the session lock.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import selectors
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import BadRequest, HaltnavError, UserError
from haltnav_agent.executor.policies.wire import (
    DEPTH_SCALE,
    MAX_ACTION,
    MAX_IMAGE_PIXELS,
    decode_depth,
    decode_rgb,
    to_world,
)
from haltnav_agent.protocols import LocalPolicy
from haltnav_agent.types import Action, ActionSpace, Observation, Pose, Snippet, Target

__all__ = ["MAX_BODY_BYTES", "PolicyServer", "ServerLimits"]

log = logging.getLogger(__name__)

MAX_BODY_BYTES = 32 * 1024 * 1024
"""Default largest request body (a 640x480 RGB-D frame is well under 2 MB)."""

_MAX_COORD_M = 1e6
_MAX_TEXT = 10_000


@dataclass(frozen=True)
class ServerLimits:
    """What one client may ask of a :class:`PolicyServer`.

    Attributes:
        max_body_bytes: Largest request body (413 above).
        max_image_pixels: Largest image or depth frame, width x height, read from the file
            header before decoding (413 above).
        max_json_depth: Deepest nesting of the body (the wire format needs 3).
        max_target_m: Farthest target or passage end from the robot; the built-in policy's local
            grid grows with the leg, and a door-to-door leg is tens of metres.
        request_timeout_s: Time a connection has to deliver a whole request, counted from when
            the server starts waiting for it (so it is also the idle timeout of keep-alive).
        max_connections: Connections served at once; more get a 503.
        backlog: The listening socket's queue of connections not yet accepted.
        busy_timeout_s: How long a request may wait for the session lock before a 503.
        linger_s: How long a refused (503) connection is drained before it is closed.
    """

    max_body_bytes: int = MAX_BODY_BYTES
    max_image_pixels: int = MAX_IMAGE_PIXELS
    max_json_depth: int = 8
    max_target_m: float = 100.0
    request_timeout_s: float = 10.0
    max_connections: int = 32
    backlog: int = 256
    busy_timeout_s: float = 10.0
    linger_s: float = 2.0

    def __post_init__(self) -> None:
        for name in ("max_body_bytes", "max_image_pixels", "max_json_depth", "max_connections"):
            if getattr(self, name) < 1:
                raise UserError(f"ServerLimits.{name} must be >= 1, got {getattr(self, name)}")
        for name in ("max_target_m", "request_timeout_s", "busy_timeout_s", "linger_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise UserError(f"ServerLimits.{name} must be a finite number > 0, got {v}")
        if self.backlog < 1:
            raise UserError(f"ServerLimits.backlog must be >= 1, got {self.backlog}")


def _default_factory() -> LocalPolicy:
    from haltnav_agent.executor.policies.builtin import BuiltinPolicy

    return BuiltinPolicy()


# ---- request validation (no lock held) ---------------------------------------------------------


@dataclass(frozen=True)
class _Request:
    """One validated ``/eval_vln`` body with its images decoded (private)."""

    reset: bool
    instruction: str
    rgb: npt.NDArray[np.uint8]
    depth: npt.NDArray[np.float32]
    pose: tuple[float, float, float] | None
    level: str | None
    step: int | None
    hfov_deg: float
    info: dict[str, Any]
    target: tuple[float, float] | None
    segment: tuple[tuple[float, float], tuple[float, float]] | None
    arrive_radius: float


def _is_num(v: Any) -> bool:
    if isinstance(v, bool) or not isinstance(v, int | float):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer too large for a float
        return False


def _number(
    obj: dict[str, Any],
    key: str,
    default: float,
    *,
    field: str | None = None,
    lo: float = -math.inf,
    hi: float = math.inf,
    lo_open: bool = False,
) -> float:
    name = field or key
    v = obj.get(key, default)
    if not _is_num(v):
        raise BadRequest(f"'{name}' must be a finite number", field=name)
    x = float(v)
    if x < lo or x > hi or (lo_open and x == lo):
        low = f"> {lo:g}" if lo_open else f">= {lo:g}"
        raise BadRequest(f"'{name}' is {x:g}; it must be {low} and <= {hi:g}", field=name)
    return x


def _point(v: Any, field: str, reach: float) -> tuple[float, float]:
    if not (isinstance(v, list) and len(v) == 2 and all(_is_num(c) for c in v)):
        raise BadRequest(f"'{field}' must be [forward, left] in metres", field=field)
    f, left = float(v[0]), float(v[1])
    if math.hypot(f, left) > reach:
        raise BadRequest(
            f"'{field}' is {math.hypot(f, left):.3g} m from the robot, over the server's "
            f"limit of {reach:g} m (max_target_m)",
            field=field,
        )
    return (f, left)


def _depth_of(obj: Any, limit: int) -> int:
    """Nesting depth of a parsed JSON value, stopping once it passes ``limit``."""
    deepest = 0
    stack: list[tuple[Any, int]] = [(obj, 1)]
    while stack:
        v, d = stack.pop()
        if not isinstance(v, dict | list):
            continue
        deepest = max(deepest, d)
        if deepest > limit:
            return deepest
        stack.extend((c, d + 1) for c in (v.values() if isinstance(v, dict) else v))
    return deepest


def _parse_body(raw: bytes, limits: ServerLimits) -> dict[str, Any]:
    """The request body as a JSON object, or :class:`BadRequest`."""
    try:
        body = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise BadRequest("body is not UTF-8 JSON") from None
    except RecursionError:
        raise BadRequest(f"body nests deeper than {limits.max_json_depth} levels") from None
    except ValueError as e:  # JSONDecodeError, and integers over Python's digit limit
        raise BadRequest(f"body is not JSON: {e}") from None
    if not isinstance(body, dict):
        raise BadRequest("body must be a JSON object")
    if _depth_of(body, limits.max_json_depth) > limits.max_json_depth:
        raise BadRequest(f"body nests deeper than {limits.max_json_depth} levels")
    return body


def _validate(body: dict[str, Any], limits: ServerLimits) -> _Request:
    reset = body.get("reset", False)
    if not isinstance(reset, bool):
        raise BadRequest("'reset' must be true or false", field="reset")
    instruction = body.get("instruction", "")
    if not isinstance(instruction, str) or len(instruction) > _MAX_TEXT:
        raise BadRequest(
            f"'instruction' must be a string of at most {_MAX_TEXT} characters",
            field="instruction",
        )
    if "image" not in body:
        raise BadRequest("the request has no 'image'", field="image")
    rgb = decode_rgb(body["image"], limits.max_image_pixels)
    scale = _number(body, "depth_scale", DEPTH_SCALE, lo=1e-3, hi=1e7)
    if "depth" in body:
        depth = decode_depth(body["depth"], scale, limits.max_image_pixels)
        if depth.shape != rgb.shape[:2]:
            raise BadRequest(
                f"'depth' is {depth.shape}, 'image' is {rgb.shape[:2]}: they must match",
                field="depth",
            )
    else:
        depth = np.zeros(rgb.shape[:2], dtype=np.float32)
    cam = body.get("camera")
    if cam is None:
        cam = {}
    if not isinstance(cam, dict):
        raise BadRequest("'camera' must be an object", field="camera")
    # A pinhole camera needs 0 < hfov < 180 degrees (the policy divides by tan(hfov / 2)).
    hfov = _number(cam, "hfov_deg", 79.0, field="camera.hfov_deg", lo=0.0, hi=179.0, lo_open=True)
    info: dict[str, Any] = {}
    if "height_m" in cam:
        info["camera_height_m"] = _number(
            cam, "height_m", 0.0, field="camera.height_m", lo=0.0, hi=100.0
        )
    level = body.get("level")
    if level is not None and not (isinstance(level, str) and len(level) <= 200):
        raise BadRequest("'level' must be a string (at most 200 characters) or null", field="level")
    pose = None
    if "pose" in body:
        p = body["pose"]
        if not (isinstance(p, list) and len(p) == 3 and all(_is_num(v) for v in p)):
            raise BadRequest("'pose' must be [x, y, yaw] of finite numbers", field="pose")
        if max(abs(float(v)) for v in p) > _MAX_COORD_M:
            raise BadRequest(
                f"'pose' has a coordinate beyond {_MAX_COORD_M:g} (metres, radians)", field="pose"
            )
        pose = (float(p[0]), float(p[1]), float(p[2]))
    step = None
    if "step" in body:
        s = body["step"]
        if not _is_num(s) or not 0 <= s <= 1e12:
            raise BadRequest("'step' must be a number from 0 to 1e12", field="step")
        step = int(s)
    target = _point(body["target"], "target", limits.max_target_m) if "target" in body else None
    segment = None
    if body.get("passage_segment") is not None:
        seg = body["passage_segment"]
        if not (isinstance(seg, list) and len(seg) == 2):
            raise BadRequest(
                "'passage_segment' must be [[forward, left], [forward, left]]",
                field="passage_segment",
            )
        segment = (
            _point(seg[0], "passage_segment", limits.max_target_m),
            _point(seg[1], "passage_segment", limits.max_target_m),
        )
    radius = _number(body, "arrive_radius", 0.5, lo=0.0, hi=limits.max_target_m, lo_open=True)
    return _Request(
        reset=reset,
        instruction=instruction,
        rgb=rgb,
        depth=depth,
        pose=pose,
        level=level,
        step=step,
        hfov_deg=hfov,
        info=info,
        target=target,
        segment=segment,
        arrive_radius=radius,
    )


# ---- the session (lock held) ------------------------------------------------------------------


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

    def handle(self, req: _Request) -> list[int]:
        if req.reset or self.snippet is None:
            self.terminated = False
            self.dead_reckoned = Pose(0.0, 0.0)
            self.snippet = None
            self.policy.reset(req.instruction)
        if self.terminated:
            return [int(Action.STOP)]
        obs = self._observation(req)
        if self.snippet is None:
            self.snippet = _snippet(req, obs.pose)
        actions = [int(a) for a in self.policy.act(obs, self.snippet)]
        for a in actions:
            self._reckon(a)
            if a == Action.STOP:
                self.terminated = True
                return actions[: actions.index(a) + 1]
        return actions

    def _observation(self, req: _Request) -> Observation:
        if req.pose is not None:
            pose = Pose(req.pose[0], req.pose[1], req.level, req.pose[2])
        else:
            d = self.dead_reckoned
            pose = Pose(d.x, d.y, req.level, d.yaw)
        return Observation(
            rgb=req.rgb,
            depth=req.depth,
            pose=pose,
            step=req.step if req.step is not None else self.requests,
            hfov_deg=req.hfov_deg,
            info=req.info,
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


def _snippet(req: _Request, pose: Pose) -> Snippet:
    if req.target is None:
        raise BadRequest(
            "the request has no 'target' ([forward, left] in the robot frame); "
            "this server's policy needs to know where the snippet ends",
            field="target",
        )
    tx, ty = to_world(pose, *req.target)
    segment = None
    if req.segment is not None:
        segment = (to_world(pose, *req.segment[0]), to_world(pose, *req.segment[1]))
    return Snippet(
        instruction=req.instruction,
        target=Target(tx, ty, pose.level),
        passage_segment=segment,
        arrive_radius=req.arrive_radius,
    )


# ---- connection housekeeping ------------------------------------------------------------------


def _busy_reply(message: str) -> bytes:
    data = json.dumps({"error": message}).encode("utf-8")
    head = (
        "HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/json\r\n"
        f"Content-Length: {len(data)}\r\nRetry-After: 1\r\nConnection: close\r\n\r\n"
    )
    return head.encode("ascii") + data


class _Reaper:
    """Shuts connections that have not delivered a request by their deadline (private).

    Per-read socket timeouts cannot catch a client that sends one byte just in time, forever;
    shutting the socket from this thread wakes the handler blocked on it.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._deadlines: dict[socket.socket, float] = {}
        self.reaped: set[socket.socket] = set()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="haltnav-policy-reaper", daemon=True)
        self._thread.start()

    def arm(self, sock: socket.socket, timeout_s: float) -> None:
        with self._lock:
            self._deadlines[sock] = time.monotonic() + timeout_s

    def disarm(self, sock: socket.socket) -> None:
        with self._lock:
            self._deadlines.pop(sock, None)

    def forget(self, sock: socket.socket) -> None:
        with self._lock:
            self._deadlines.pop(sock, None)
            self.reaped.discard(sock)

    def was_reaped(self, sock: socket.socket) -> bool:
        with self._lock:
            return sock in self.reaped

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)

    def _run(self) -> None:
        while not self._stop.wait(0.1):
            now = time.monotonic()
            with self._lock:
                late = [s for s, t in self._deadlines.items() if t <= now]
                for s in late:
                    del self._deadlines[s]
                    self.reaped.add(s)
            for s in late:
                with contextlib.suppress(OSError):
                    s.shutdown(socket.SHUT_RDWR)


class _Rejecter:
    """Answers connections over capacity with a 503, then drains and closes them (private).

    Closing a socket with unread input makes the kernel send a reset, which can destroy the reply
    before the client reads it; so the request is read and dropped for up to ``linger_s``.
    """

    def __init__(self, linger_s: float, limit: int) -> None:
        self.linger_s = linger_s
        self.limit = limit
        self._sel = selectors.DefaultSelector()
        self._lock = threading.Lock()
        self._new: list[socket.socket] = []
        self._until: dict[socket.socket, float] = {}
        self._stop = threading.Event()
        self.refused = 0
        self._thread = threading.Thread(target=self._run, name="haltnav-policy-503", daemon=True)
        self._thread.start()

    def add(self, sock: socket.socket, message: str) -> None:
        with self._lock:
            self.refused += 1
            crowded = len(self._until) + len(self._new) >= self.limit
            if not crowded:
                self._new.append(sock)
        try:
            sock.setblocking(False)
            sock.send(_busy_reply(message))
            sock.shutdown(socket.SHUT_WR)
        except OSError:
            pass
        if crowded:  # a flood far over capacity: answered, but not drained
            log.warning("policy server: %d refused connections still draining", self.limit)
            sock.close()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        for s in list(self._until):
            self._close(s)
        self._sel.close()

    def _close(self, sock: socket.socket) -> None:
        self._until.pop(sock, None)
        with contextlib.suppress(KeyError, ValueError):
            self._sel.unregister(sock)
        sock.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                new, self._new = self._new, []
            for s in new:
                self._until[s] = time.monotonic() + self.linger_s
                self._sel.register(s, selectors.EVENT_READ)
            events = self._sel.select(timeout=0.05) if self._until else []
            if not self._until:
                self._stop.wait(0.05)
            for key, _ in events:
                sock = key.fileobj
                assert isinstance(sock, socket.socket)
                try:
                    data = sock.recv(65536)
                except BlockingIOError:
                    continue
                except OSError:
                    data = b""
                if not data:
                    self._close(sock)
            now = time.monotonic()
            for s in [s for s, t in self._until.items() if t <= now]:
                self._close(s)


class _HTTPServer(ThreadingHTTPServer):
    """A threading server with a bounded number of live connections (private)."""

    daemon_threads = True

    def __init__(
        self, address: tuple[str, int], handler: type[BaseHTTPRequestHandler], limits: ServerLimits
    ) -> None:
        self.limits = limits
        self.request_queue_size = limits.backlog
        self.reaper = _Reaper()
        self.rejecter = _Rejecter(limits.linger_s, limit=max(4 * limits.max_connections, 64))
        self._active = 0
        self._active_lock = threading.Lock()
        self._conns: set[socket.socket] = set()
        try:
            super().__init__(address, handler)
        except BaseException:
            self.reaper.stop()
            self.rejecter.stop()
            raise

    def process_request(self, request: Any, client_address: Any) -> None:
        with self._active_lock:
            full = self._active >= self.limits.max_connections
            if not full:
                self._active += 1
                self._conns.add(request)
        if full:
            self.rejecter.add(
                request,
                f"server busy: {self.limits.max_connections} connections are being served; "
                f"retry shortly",
            )
            return
        try:
            super().process_request(request, client_address)
        except BaseException:
            self._release(request)
            raise

    def process_request_thread(self, request: Any, client_address: Any) -> None:
        try:
            super().process_request_thread(request, client_address)
        finally:
            self.reaper.forget(request)
            self._release(request)

    def _release(self, request: Any) -> None:
        with self._active_lock:
            self._active -= 1
            self._conns.discard(request)

    def handle_error(self, request: Any, client_address: Any) -> None:
        # A client that vanished mid-reply is routine; the stdlib would print a traceback.
        log.debug("policy server: connection from %s failed", client_address, exc_info=True)

    def server_close(self) -> None:
        # Wake every handler (idle, reading or writing) so that joining them is quick.
        with self._active_lock:
            live = list(self._conns)
        for s in live:
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_RDWR)
        super().server_close()
        self.reaper.stop()
        self.rejecter.stop()


class PolicyServer:
    """Serves a local policy over ``POST /eval_vln`` and ``GET /health``.

    Args:
        policy_factory: Builds the served policy once, at :meth:`start` (the built-in one by
            default).
        host: Interface to bind; loopback by default.
        port: TCP port; 0 picks a free one (see :attr:`port` after :meth:`start`).
        action_space: Step sizes used for dead reckoning when a client sends no pose.
        limits: What one client may ask (sizes, timeouts, capacity).
    """

    def __init__(
        self,
        policy_factory: Callable[[], LocalPolicy] = _default_factory,
        host: str = "127.0.0.1",
        port: int = 0,
        *,
        action_space: ActionSpace | None = None,
        limits: ServerLimits | None = None,
    ) -> None:
        self.policy_factory = policy_factory
        self.host = host
        self.port = port
        self.action_space = action_space or ActionSpace()
        self.limits = limits or ServerLimits()
        self._httpd: _HTTPServer | None = None
        self._thread: threading.Thread | None = None
        self.session: _Session | None = None

    @property
    def url(self) -> str:
        """The base URL (``http://host:port``)."""
        return f"http://{self.host}:{self.port}"

    @property
    def refused(self) -> int:
        """Connections answered 503 because the server was at capacity."""
        return self._httpd.rejecter.refused if self._httpd is not None else 0

    def bind(self) -> PolicyServer:
        """Build the policy and bind the port (so :attr:`url` is final); returns self."""
        if self._httpd is not None:
            raise UserError(f"policy server {self.url} is already running")
        self.session = _Session(self.policy_factory(), self.action_space)
        httpd = _HTTPServer(
            (self.host, self.port), _handler(self.session, self.limits), self.limits
        )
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


def _handler(session: _Session, limits: ServerLimits) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        server_version = "haltnav-policy/1"
        protocol_version = "HTTP/1.1"
        # Per-read bound; the reaper bounds the whole request.
        timeout = limits.request_timeout_s

        def _reaper(self) -> _Reaper:
            srv = self.server
            assert isinstance(srv, _HTTPServer)
            return srv.reaper

        def handle_one_request(self) -> None:
            self._reaper().arm(self.connection, limits.request_timeout_s)
            try:
                super().handle_one_request()
            finally:
                self._reaper().disarm(self.connection)
            if self._reaper().was_reaped(self.connection):
                self.close_connection = True

        def _received(self) -> bool:
            """Stop the deadline once the request is in; False if the reaper got there first."""
            self._reaper().disarm(self.connection)
            if self._reaper().was_reaped(self.connection):
                self.close_connection = True
                return False
            return True

        def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 (stdlib name)
            log.debug("%s %s", self.address_string(), format % args)

        def send_error(
            self, code: int, message: str | None = None, explain: str | None = None
        ) -> None:
            # Protocol errors the stdlib detects (a bad request line, a header over 64 KB, an
            # unknown method) get JSON like every other answer.
            self._try_reply(code, {"error": message or HTTPStatus(code).phrase})

        def do_GET(self) -> None:  # noqa: N802 (stdlib name)
            if not self._received():
                return
            if self.path.rstrip("/") != "/health":
                self._reply(404, {"error": f"no route {self.path}; use POST /eval_vln"})
                return
            name = getattr(session.policy, "name", type(session.policy).__name__)
            self._reply(200, {"status": "ok", "policy": name, "max_action": MAX_ACTION})

        def do_POST(self) -> None:  # noqa: N802 (stdlib name)
            try:
                self._post()
            except OSError:
                self.close_connection = True  # the client is gone; nobody to answer
            except Exception as e:  # a bug must answer, not drop the connection
                log.exception("policy server failed")
                self._try_reply(500, {"error": f"server failed: {type(e).__name__}: {e}"})

        def _post(self) -> None:
            if self.path.rstrip("/") != "/eval_vln":
                self._drain()
                self._reply(404, {"error": f"no route {self.path}; use POST /eval_vln"})
                return
            try:
                length = int(self.headers.get("Content-Length", ""))
            except ValueError:
                self.close_connection = True
                self._reply(411, {"error": "Content-Length is required"})
                return
            if length < 0 or length > limits.max_body_bytes:
                self.close_connection = True  # the body is not read: no keep-alive after it
                self._reply(413, {"error": f"body over {limits.max_body_bytes} bytes"})
                return
            raw = self.rfile.read(length)
            if not self._received():
                return
            if len(raw) < length:
                self.close_connection = True
                self._reply(400, {"error": f"body ended after {len(raw)} of {length} bytes"})
                return
            try:
                req = _validate(_parse_body(raw, limits), limits)
            except BadRequest as e:
                self._reply(e.status, {"error": e.message, "field": e.field})
                return
            except UserError as e:
                self._reply(400, {"error": e.message, "field": ""})
                return
            if not session.lock.acquire(timeout=limits.busy_timeout_s):
                self._reply(
                    503,
                    {"error": f"server busy: no turn within {limits.busy_timeout_s:g} s"},
                    retry_after=True,
                )
                return
            try:
                session.requests += 1
                actions = session.handle(req)
                reason = getattr(session.policy, "last_reason", "")
            except BadRequest as e:
                self._reply(e.status, {"error": e.message, "field": e.field})
                return
            except HaltnavError as e:
                self._reply(500, {"error": e.message})
                return
            except Exception as e:  # a policy bug must answer, not kill the handler
                log.exception("policy failed")
                self._reply(500, {"error": f"policy failed: {type(e).__name__}: {e}"})
                return
            finally:
                session.lock.release()
            reply: dict[str, Any] = {"action": actions}
            if isinstance(reason, str) and reason:
                reply["reason"] = reason
            self._reply(200, reply)

        def _drain(self) -> None:
            try:
                length = int(self.headers.get("Content-Length", "0"))
            except ValueError:
                length = 0
            if 0 < length <= limits.max_body_bytes:
                self.rfile.read(length)
            else:
                self.close_connection = True
            self._received()

        def _try_reply(self, status: int, obj: dict[str, Any]) -> None:
            try:
                self.close_connection = True
                self._reply(status, obj)
            except OSError:
                pass

        def _reply(self, status: int, obj: dict[str, Any], *, retry_after: bool = False) -> None:
            data = json.dumps(obj).encode("utf-8")
            self.send_response(status)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            if retry_after:
                self.send_header("Retry-After", "1")
            if self.close_connection:
                self.send_header("Connection", "close")
            self.end_headers()
            self.wfile.write(data)

    return Handler
