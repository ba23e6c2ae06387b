"""HttpPolicy against the reference PolicyServer over loopback, and every fault case."""

from __future__ import annotations

import dataclasses
import json
import socket
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import numpy as np
import pytest

from haltnav_agent.agent.compose import build_sim_session
from haltnav_agent.agent.episode import Episode
from haltnav_agent.agent.loop import LoopConfig
from haltnav_agent.agent.navigator import NavigatorConfig
from haltnav_agent.errors import BackendError, UserError
from haltnav_agent.executor.executor import Executor
from haltnav_agent.executor.policies.builtin import BuiltinPolicy
from haltnav_agent.executor.policies.http_client import HttpPolicy
from haltnav_agent.executor.policies.http_server import PolicyServer
from haltnav_agent.executor.policies.wire import (
    decode_depth,
    decode_rgb,
    encode_depth,
    encode_rgb,
    request_body,
    to_robot,
    to_world,
)
from haltnav_agent.protocols import LocalPolicy
from haltnav_agent.testing import GridWorldBackend, two_rooms
from haltnav_agent.types import Observation, Pose, Snippet, SnippetResult

START = Pose(1.0, 1.0, None, 0.0)


def _episode(policy: LocalPolicy, *, closed: bool = False) -> SnippetResult:
    walls, snippet = two_rooms(closed=closed)
    ex = Executor(GridWorldBackend(walls, width=96, height=72), policy)
    ex.reset(START)
    return ex.run(snippet)


# ---- a real episode over loopback -----------------------------------------------------------


class _AsOverTheWire:
    """The built-in policy fed depth as the wire carries it (millimetres), to compare runs."""

    def __init__(self) -> None:
        self.policy = BuiltinPolicy()

    def reset(self, instruction: str) -> None:
        self.policy.reset(instruction)

    def act(self, observation: Observation, snippet: Snippet) -> Sequence[int]:
        depth = decode_depth(encode_depth(observation.depth))
        return self.policy.act(dataclasses.replace(observation, depth=depth), snippet)


def test_episode_end_to_end_matches_the_local_policy() -> None:
    local = _episode(_AsOverTheWire())
    with PolicyServer() as server:
        client = HttpPolicy(server.url)
        assert client.health()["policy"] == "builtin"
        remote = _episode(client)
        assert server.session is not None and server.session.requests == remote.steps
    assert remote.status == "arrived" and remote.collisions == 0
    # Both see depth in millimetres (a door's edge can turn on a sub-millimetre difference):
    # the same observations give the same route.
    assert remote.steps == local.steps
    assert remote.final_pose.x == pytest.approx(local.final_pose.x, abs=1e-6)


def test_dead_reckoning_without_pose_and_closed_door() -> None:
    with PolicyServer() as server:
        r = _episode(HttpPolicy(server.url, send_pose=False))
        assert r.status == "arrived"
        blocked = _episode(HttpPolicy(server.url), closed=True)
    assert blocked.status == "stopped" and blocked.stop_called
    assert all(p.x < 4.0 for p in blocked.trajectory)


def test_server_latches_stop_until_reset() -> None:
    walls, snippet = two_rooms()
    sim = GridWorldBackend(walls, width=32, height=24)
    obs = sim.reset(Pose(4.9, 2.0))  # already at the target: the built-in policy stops
    with PolicyServer() as server:
        client = HttpPolicy(server.url)
        client.reset(snippet.instruction)
        assert list(client.act(obs, snippet)) == [0]
        far = sim.reset(START)
        assert list(client.act(far, snippet)) == [0]  # latched
        client.reset(snippet.instruction)
        assert list(client.act(far, snippet)) != [0]


def test_server_rejects_bad_requests_with_400() -> None:
    walls, snippet = two_rooms()
    obs = GridWorldBackend(walls, width=32, height=24).reset(START)
    with PolicyServer() as server:
        client = HttpPolicy(server.url, send_target=False)
        client.reset("go")
        with pytest.raises(BackendError, match="HTTP 400: the request has no 'target'"):
            client.act(obs, snippet)
        for body, needle in [
            (b"{not json", "not JSON"),
            (b"[1, 2]", "JSON object"),
            (json.dumps({"reset": True, "image": "@@"}).encode(), "base64"),
            (json.dumps({"reset": "yes"}).encode(), "'reset'"),
        ]:
            status, reply = _raw_post(server.port, body)
            assert status == 400 and needle in reply["error"]
        status, reply = _raw_post(server.port, b"{}", path="/nope")
        assert status == 404


def _raw_post(port: int, body: bytes, path: str = "/eval_vln") -> tuple[int, Any]:
    import http.client

    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    conn.request("POST", path, body=body, headers={"Content-Type": "application/json"})
    resp = conn.getresponse()
    out = resp.status, json.loads(resp.read())
    conn.close()
    return out


# ---- faults: every one is a failed snippet with a clear message, never a hang ---------------


@contextmanager
def _fake_server(
    reply: Callable[[BaseHTTPRequestHandler, int], None], *, keep_body: bool = False
) -> Iterator[str]:
    calls = [0]

    class H(BaseHTTPRequestHandler):
        def log_message(self, format: str, *args: Any) -> None:  # noqa: A002
            pass

        def do_POST(self) -> None:  # noqa: N802
            body = self.rfile.read(int(self.headers.get("Content-Length", "0")))
            if keep_body:
                self._body = body
            calls[0] += 1
            reply(self, calls[0])

    httpd = ThreadingHTTPServer(("127.0.0.1", 0), H)
    httpd.daemon_threads = True
    t = threading.Thread(target=httpd.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    t.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}"
    finally:
        httpd.shutdown()
        httpd.server_close()


def _send(h: BaseHTTPRequestHandler, status: int, data: bytes) -> None:
    try:
        h.send_response(status)
        h.send_header("Content-Length", str(len(data)))
        h.end_headers()
        h.wfile.write(data)
    except OSError:  # the client gave up first (the timeout test)
        pass


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_server_down_is_failed_with_refused() -> None:
    r = _episode(HttpPolicy(f"http://127.0.0.1:{_free_port()}", retries=1))
    assert r.status == "failed" and r.steps == 0
    assert "refused the connection" in r.message and "after 2 attempts" in r.message


def test_slow_server_times_out() -> None:
    def slow(h: BaseHTTPRequestHandler, n: int) -> None:
        time.sleep(1.5)
        _send(h, 200, b'{"action": [1]}')

    with _fake_server(slow) as url:
        t0 = time.perf_counter()
        r = _episode(HttpPolicy(url, timeout_s=0.3, retries=0))
        elapsed = time.perf_counter() - t0
    assert r.status == "failed" and "did not answer within 0.3 s" in r.message
    assert elapsed < 1.4


@pytest.mark.parametrize(
    ("status", "body", "needle"),
    [
        (200, b"<html>oops</html>", "not JSON"),
        (200, b'{"actions": [1]}', "no 'action' field"),
        (200, b'{"action": []}', "non-empty list"),
        (200, b'{"action": [1, "2"]}', "is not an integer"),
        (200, b'{"action": [true]}', "is not an integer"),
        (200, b'{"action": [9]}', "out-of-range action 9"),
        (200, b'{"action": [-1]}', "out-of-range action -1"),
        (500, b'{"error": "model exploded"}', "HTTP 500: model exploded"),
    ],
)
def test_bad_replies_fail_clearly(status: int, body: bytes, needle: str) -> None:
    with _fake_server(lambda h, n: _send(h, status, body)) as url:
        r = _episode(HttpPolicy(url, retries=0))
    assert r.status == "failed" and needle in r.message


def test_dropped_connection_is_retried_then_succeeds() -> None:
    def flaky(h: BaseHTTPRequestHandler, n: int) -> None:
        if n == 1:
            h.close_connection = True
            h.connection.shutdown(socket.SHUT_RDWR)
            return
        _send(h, 200, b'{"action": [0]}')

    with _fake_server(flaky) as url:
        client = HttpPolicy(url, retries=1)
        r = _episode(client)
        assert r.status == "stopped" and r.stop_called
        with _fake_server(lambda h, n: flaky(h, 1)) as url2:
            r2 = _episode(HttpPolicy(url2, retries=0))
    assert r2.status == "failed" and "dropped the connection" in r2.message


def test_action_chunks_run_in_order() -> None:
    with _fake_server(lambda h, n: _send(h, 200, b'{"action": [2, 2, 1, 3]}')) as url:
        walls, snippet = two_rooms()
        sim = GridWorldBackend(walls, width=32, height=24)
        ex = Executor(sim, HttpPolicy(url), stop_on_arrival=False)
        ex.reset(START)
        r = ex.run(snippet, max_steps=8)
    assert r.status == "budget_exhausted"
    assert sim.actions == [2, 2, 1, 3, 2, 2, 1, 3]


# ---- wire format ----------------------------------------------------------------------------


def test_wire_roundtrip_and_frames() -> None:
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)
    assert np.array_equal(decode_rgb(encode_rgb(rgb)), rgb)
    depth = rng.uniform(0.0, 12.0, (24, 32)).astype(np.float32)
    depth[0, 0] = 0.0
    back = decode_depth(encode_depth(depth))
    assert back.dtype == np.float32 and np.max(np.abs(back - depth)) <= 0.0005 + 1e-6
    assert back[0, 0] == 0.0
    assert decode_depth(encode_depth(np.full((2, 2), 99.0)))[0, 0] == pytest.approx(65.535)
    pose = Pose(2.0, -1.0, None, 1.2)
    f, left = to_robot(pose, 3.0, 0.5)
    assert to_world(pose, f, left) == pytest.approx((3.0, 0.5))
    assert to_robot(Pose(0, 0, None, np.pi / 2), 0.0, 2.0) == pytest.approx((2.0, 0.0))
    walls, snippet = two_rooms()
    obs = GridWorldBackend(walls, width=32, height=24).reset(START)
    body = request_body(obs, snippet, reset=True, instruction="go")
    assert body["target"] == pytest.approx([4.0, 1.0])
    assert body["passage_segment"][0] == pytest.approx([3.0, 0.55])
    assert body["camera"] == {"hfov_deg": 79.0, "height_m": 0.88}
    json.dumps(body)  # plain JSON, nothing else


def test_bad_urls_are_user_errors() -> None:
    for url in ("ftp://x", "127.0.0.1:5801", "http://"):
        with pytest.raises(UserError, match="must look like"):
            HttpPolicy(url)
    assert HttpPolicy("http://h:1").url == "http://h:1/eval_vln"
    assert HttpPolicy("http://h:1/custom").url == "http://h:1/custom"


# ---- hostile servers: a whole-request deadline, a reply cap, and an episode that ends ----------


@contextmanager
def _socket_server(serve: Callable[[socket.socket], None]) -> Iterator[str]:
    """A raw TCP server on 127.0.0.1 that hands each connection to ``serve`` in a thread."""
    lsock = socket.socket()
    lsock.bind(("127.0.0.1", 0))
    lsock.listen(8)
    lsock.settimeout(0.05)
    stop = threading.Event()
    workers: list[threading.Thread] = []

    def accept() -> None:
        while not stop.is_set():
            try:
                conn, _ = lsock.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            t = threading.Thread(target=_serve_one, args=(serve, conn), daemon=True)
            t.start()
            workers.append(t)

    acceptor = threading.Thread(target=accept, daemon=True)
    acceptor.start()
    try:
        yield f"http://127.0.0.1:{lsock.getsockname()[1]}"
    finally:
        stop.set()
        acceptor.join(timeout=5.0)
        lsock.close()
        for t in workers:
            t.join(timeout=15.0)


def _serve_one(serve: Callable[[socket.socket], None], conn: socket.socket) -> None:
    with conn:
        conn.settimeout(5.0)
        try:
            _read_request(conn)
            serve(conn)
        except OSError:  # the client hung up: what these servers are waiting for
            pass


def _read_request(conn: socket.socket) -> None:
    data = b""
    while b"\r\n\r\n" not in data:
        data += conn.recv(65536)
    head, _, body = data.partition(b"\r\n\r\n")
    length = next(
        int(line.split(b":", 1)[1])
        for line in head.split(b"\r\n")
        if line.lower().startswith(b"content-length:")
    )
    while len(body) < length:
        body += conn.recv(65536)


def test_a_dripping_server_hits_the_whole_request_deadline() -> None:
    # One byte every 0.25 s never trips the 5 s per-read timeout; only a deadline on the whole
    # request stops it. The reply would take 12 s and then be valid.
    reply = b'HTTP/1.1 200 OK\r\nContent-Length: 15\r\n\r\n{"action": [1]}'
    sent = [0]

    def drip(conn: socket.socket) -> None:
        for b in reply:
            conn.sendall(bytes([b]))
            sent[0] += 1
            time.sleep(0.25)

    with _socket_server(drip) as url:
        r = _episode(HttpPolicy(url, timeout_s=5.0, deadline_s=1.0, retries=0))
    assert r.status == "failed" and r.steps == 0
    assert "within the 1 s deadline" in r.message and url in r.message
    assert r.backend_error == f"{url}/eval_vln"
    assert sent[0] < len(reply)  # the client hung up mid-reply


def test_the_deadline_covers_retries() -> None:
    def drip_forever(conn: socket.socket) -> None:
        for _ in range(60):
            conn.sendall(b"H")
            time.sleep(0.25)

    with _socket_server(drip_forever) as url:
        client = HttpPolicy(url, timeout_s=5.0, deadline_s=1.0, retries=5)
        r = _episode(client)
    assert r.status == "failed" and "1 s deadline" in r.message
    assert "(after 1 attempt)" in r.message


@pytest.mark.parametrize("announce", [True, False])
def test_a_huge_reply_is_refused_at_the_cap(announce: bool) -> None:
    total = 64 * 1024 * 1024
    sent = [0]

    def flood(conn: socket.socket) -> None:
        head = f"Content-Length: {total}\r\n" if announce else "Connection: close\r\n"
        conn.sendall(f"HTTP/1.1 200 OK\r\n{head}\r\n".encode())
        chunk = b"[" * 65536
        while sent[0] < total:
            conn.sendall(chunk)
            sent[0] += len(chunk)

    with _socket_server(flood) as url:
        r = _episode(HttpPolicy(url, max_reply_bytes=100_000, retries=2))
    assert r.status == "failed" and "over the 100000-byte cap" in r.message
    assert r.backend_error is not None
    # Refused from the header, or after reading just past the cap: never the whole flood.
    assert sent[0] < total // 4


def test_limits_come_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HALTNAV_POLICY_DEADLINE_S", "2.5")
    monkeypatch.setenv("HALTNAV_POLICY_MAX_REPLY_BYTES", "4096")
    p = HttpPolicy("http://127.0.0.1:1")
    assert (p.deadline_s, p.max_reply_bytes) == (2.5, 4096)
    assert HttpPolicy("http://127.0.0.1:1", deadline_s=7.0).deadline_s == 7.0
    monkeypatch.setenv("HALTNAV_POLICY_DEADLINE_S", "soon")
    with pytest.raises(UserError, match="HALTNAV_POLICY_DEADLINE_S='soon' must be a number"):
        HttpPolicy("http://127.0.0.1:1")
    monkeypatch.setenv("HALTNAV_POLICY_DEADLINE_S", "-1")
    with pytest.raises(UserError, match="must be a finite number > 0"):
        HttpPolicy("http://127.0.0.1:1")
    with pytest.raises(UserError, match="deadline_s"):
        HttpPolicy("http://127.0.0.1:1", deadline_s=float("inf"))


def test_a_deeply_nested_reply_is_a_backend_error() -> None:
    with _fake_server(lambda h, n: _send(h, 200, b"[" * 200_000)) as url:
        r = _episode(HttpPolicy(url, retries=0))
    assert r.status == "failed" and "not JSON" in r.message and r.backend_error is not None


def _nav_episode(policy: HttpPolicy, failures: int) -> Episode:
    cfg = NavigatorConfig(loop=LoopConfig(max_backend_failures=failures))
    s = build_sim_session("home_apartment", policy=policy, monitor="none", config=cfg)
    return s.navigator.run("kitchen", start="study")


def test_a_failing_backend_ends_the_episode_naming_it() -> None:
    # Before: the route follower redispatched 29 times and the episode ended "iteration budget".
    calls = [0]

    def fail(h: BaseHTTPRequestHandler, n: int) -> None:
        calls[0] = n
        _send(h, 500, b'{"error": "model crashed"}')

    with _fake_server(fail) as url:
        ep = _nav_episode(HttpPolicy(url, retries=0), failures=2)
    assert ep.status == "backend_error" and not ep.success
    assert f"the backend {url}/eval_vln failed 2 snippets in a row" in ep.message
    assert "model crashed" in ep.message
    assert ep.snippets == 2 and calls[0] == 2
    assert all(r.backend_error == f"{url}/eval_vln" for r in ep.snippet_results)


def test_only_failures_in_a_row_end_the_episode() -> None:
    # Two failed requests, then the real policy: a recovered backend lets the episode go on.
    inner = PolicyServer().start()
    try:

        def flaky(h: BaseHTTPRequestHandler, n: int) -> None:
            if n <= 2:
                _send(h, 500, b'{"error": "warming up"}')
                return
            body = getattr(h, "_body", b"")
            status, reply = _raw_post(inner.port, body)
            _send(h, status, json.dumps(reply).encode())

        with _fake_server(flaky, keep_body=True) as url:
            ep = _nav_episode(HttpPolicy(url, retries=0), failures=3)
    finally:
        inner.stop()
    assert ep.status == "succeeded", ep.message
    assert [r.backend_error is not None for r in ep.snippet_results[:3]] == [True, True, False]


def test_max_backend_failures_must_be_positive() -> None:
    with pytest.raises(UserError, match="max_backend_failures must be >= 1"):
        LoopConfig(max_backend_failures=0)
