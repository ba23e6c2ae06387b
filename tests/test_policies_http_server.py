"""``serve-policy`` limits over real sockets: bombs, slowloris, floods, bad input, deep JSON."""

from __future__ import annotations

import base64
import contextlib
import http.client
import json
import socket
import struct
import threading
import time
import zlib
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

import haltnav_agent.executor.policies.wire as wire
from haltnav_agent.errors import UserError
from haltnav_agent.executor.policies.http_server import PolicyServer, ServerLimits
from haltnav_agent.executor.policies.wire import encode_depth, image_header, request_body
from haltnav_agent.testing import GridWorldBackend, two_rooms
from haltnav_agent.types import Pose

START = Pose(1.0, 1.0, None, 0.0)


def _body(**over: Any) -> dict[str, Any]:
    walls, snippet = two_rooms()
    obs = GridWorldBackend(walls, width=32, height=24).reset(START)
    return {**request_body(obs, snippet, reset=True, instruction="go"), **over}


def _post(port: int, body: bytes, timeout: float = 30.0) -> tuple[int, dict[str, Any], Any]:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=timeout)
    try:
        conn.request("POST", "/eval_vln", body=body, headers={"Content-Type": "application/json"})
        resp = conn.getresponse()
        return resp.status, json.loads(resp.read()), resp.headers
    finally:
        conn.close()


@pytest.fixture
def server() -> Iterator[PolicyServer]:
    with PolicyServer() as s:
        yield s


def _png_bomb(width: int, height: int) -> bytes:
    """A valid all-black RGB PNG of ``width`` x ``height`` that compresses to almost nothing.

    Each 100-row block is deflated once and repeated: a full flush resets the compressor, so
    every block after the first compresses to the same bytes.
    """
    rows = 100
    block = b"\x00" * ((width * 3 + 1) * rows)
    c = zlib.compressobj(6)
    first = c.compress(block) + c.flush(zlib.Z_FULL_FLUSH)
    again = c.compress(block) + c.flush(zlib.Z_FULL_FLUSH)
    n = height // rows
    # Adler-32 of zeros: A stays 1 and B grows by 1 per byte.
    adler = ((n * len(block)) % 65521) << 16 | 1
    stream = first + again * (n - 1) + b"\x03\x00" + struct.pack(">I", adler)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", stream) + chunk(b"IEND", b"")
    )


def _jpeg_header(width: int, height: int) -> bytes:
    sof = struct.pack(">BHHB", 8, height, width, 3) + b"\x01\x22\x00\x02\x11\x01\x03\x11\x01"
    return b"\xff\xd8\xff\xe0\x00\x04JF" + b"\xff\xc0" + struct.pack(">H", len(sof) + 2) + sof


def test_the_bomb_helper_makes_a_real_png() -> None:
    import cv2

    raw = _png_bomb(300, 200)
    img = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_UNCHANGED)
    assert img is not None and img.shape == (200, 300, 3) and not img.any()
    assert image_header(raw) == wire.ImageHeader("png", 300, 200, 8, False)
    assert image_header(_jpeg_header(640, 480)) == wire.ImageHeader("jpeg", 640, 480, 8, False)


def test_a_decompression_bomb_is_refused_from_its_header(
    server: PolicyServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    decoded: list[int] = []
    real = wire.cv2.imdecode

    def counting(buf: Any, flags: int) -> Any:
        decoded.append(len(buf))
        return real(buf, flags)

    monkeypatch.setattr(wire.cv2, "imdecode", counting)
    bomb = _png_bomb(16000, 16000)  # 768 MB of pixels in under 1 MB of PNG
    assert len(bomb) < 1_000_000
    for raw, size in [(bomb, "16000x16000"), (_jpeg_header(60000, 60000), "60000x60000")]:
        image = base64.b64encode(raw).decode()
        status, reply, _ = _post(server.port, json.dumps(_body(image=image)).encode())
        assert status == 413 and reply["field"] == "image"
        assert size in reply["error"] and "over the limit of 4194304" in reply["error"]
    assert decoded == []  # refused from the header: nothing was decoded
    assert server.session is not None and server.session.requests == 0  # nor the lock taken
    status, _, _ = _post(server.port, json.dumps(_body()).encode())
    assert status == 200 and len(decoded) == 2  # a normal frame: image and depth


def _closed(sock: socket.socket) -> bool:
    """True once the server has closed ``sock`` (EOF or reset); reads and drops what came."""
    try:
        while True:
            data = sock.recv(65536)
            if not data:
                return True
    except BlockingIOError:
        return False
    except OSError:
        return True


def test_idle_and_slowloris_connections_are_closed_after_the_request_timeout() -> None:
    limits = ServerLimits(request_timeout_s=0.5, max_connections=8, linger_s=0.5)
    with PolicyServer(limits=limits) as server:
        socks = [socket.create_connection(("127.0.0.1", server.port)) for _ in range(12)]
        for s in socks:
            s.setblocking(False)
        stop = threading.Event()

        def drip() -> None:
            # Half the sockets send a header one byte at a time, each byte well inside the
            # per-read timeout: only a deadline on the whole request ends them.
            for s in socks[::2]:
                s.send(b"POST /eval_vln HTTP/1.1\r\nHost: x\r\n")
            for _ in range(80):
                if stop.wait(0.1):
                    return
                for s in socks[::2]:
                    with contextlib.suppress(OSError):
                        s.send(b"X")

        dripper = threading.Thread(target=drip, daemon=True)
        dripper.start()
        open_ = list(socks)
        for _ in range(100):  # at most 10 s
            open_ = [s for s in open_ if not _closed(s)]
            if not open_:
                break
            time.sleep(0.1)
        stop.set()
        dripper.join(timeout=5.0)
        for s in socks:
            s.close()
        assert open_ == [], f"{len(open_)} of 12 connections still open"
        # The server is free again.
        status, _, _ = _post(server.port, json.dumps(_body()).encode())
        assert status == 200


def test_a_connection_over_capacity_gets_503_not_silence() -> None:
    limits = ServerLimits(request_timeout_s=5.0, max_connections=2)
    with PolicyServer(limits=limits) as server:
        hogs = [socket.create_connection(("127.0.0.1", server.port)) for _ in range(2)]
        try:
            for _ in range(50):  # the hogs are being served once the server counts them
                if server._httpd is not None and server._httpd._active == 2:
                    break
                time.sleep(0.05)
            status, reply, headers = _post(server.port, json.dumps(_body()).encode())
            assert status == 503 and "2 connections" in reply["error"]
            assert headers["Retry-After"] == "1" and server.refused == 1
        finally:
            for h in hogs:
                h.close()


def test_200_concurrent_requests_all_get_an_answer() -> None:
    payload = json.dumps(_body()).encode()
    limits = ServerLimits(max_connections=8, backlog=256)
    results: list[int | str] = []
    lock = threading.Lock()

    def one() -> None:
        try:
            status, _, _ = _post(port, payload, timeout=60.0)
            out: int | str = status
        except (OSError, http.client.HTTPException) as e:
            out = f"{type(e).__name__}: {e}"
        with lock:
            results.append(out)

    with PolicyServer(limits=limits) as server:
        port = server.port
        threads = [threading.Thread(target=one, daemon=True) for _ in range(200)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=90.0)
    assert len(results) == 200
    unanswered = [r for r in results if r not in (200, 503)]
    assert unanswered == []
    assert 200 in results


@pytest.mark.parametrize(
    ("over", "field"),
    [
        ({"pose": [1e300, 1e300, 0.0]}, "pose"),
        ({"pose": [1.0, 1.0, 1e300]}, "pose"),
        ({"pose": [1.0, "x", 0.0]}, "pose"),
        ({"target": [1e300, 1e300]}, "target"),
        ({"target": [5000.0, 0.0]}, "target"),
        ({"passage_segment": [[1e9, 0.0], [1.0, 0.0]]}, "passage_segment"),
        ({"camera": {"hfov_deg": 0}}, "camera.hfov_deg"),
        ({"camera": {"hfov_deg": -5}}, "camera.hfov_deg"),
        ({"camera": {"hfov_deg": 180}}, "camera.hfov_deg"),
        ({"camera": {"hfov_deg": 79, "height_m": 1e300}}, "camera.height_m"),
        ({"camera": [79]}, "camera"),
        ({"image": ""}, "image"),
        ({"image": "@@"}, "image"),
        ({"image": base64.b64encode(b"GIF89a....").decode()}, "image"),
        ({"image": base64.b64encode(b"\x89PNG\r\n\x1a\n\x00").decode()}, "image"),
        ({"image": base64.b64encode(_png_bomb(300, 200)[:-200]).decode()}, "image"),
        ({"depth": encode_depth(np.zeros((5, 5)))}, "depth"),
        ({"depth_scale": 1e-300}, "depth_scale"),
        ({"arrive_radius": 0}, "arrive_radius"),
        ({"arrive_radius": 1e300}, "arrive_radius"),
        ({"step": 10**400}, "step"),
        ({"step": -1}, "step"),
        ({"level": 3}, "level"),
        ({"reset": "yes"}, "reset"),
        ({"instruction": "x" * 20_000}, "instruction"),
    ],
)
def test_bad_input_is_400_naming_the_field(
    server: PolicyServer, over: dict[str, Any], field: str
) -> None:
    status, reply, _ = _post(server.port, json.dumps(_body(**over)).encode())
    assert status == 400, reply
    assert reply["field"] == field and f"'{field}'" in reply["error"]


def test_a_missing_target_and_image_are_named(server: PolicyServer) -> None:
    body = _body()
    del body["target"]
    status, reply, _ = _post(server.port, json.dumps(body).encode())
    assert status == 400 and reply["field"] == "target"
    del body["image"]
    status, reply, _ = _post(server.port, json.dumps(body).encode())
    assert status == 400 and reply["field"] == "image"


@pytest.mark.parametrize(
    ("raw", "needle"),
    [
        (b"[" * 100_000, "nests deeper than 8 levels"),
        (json.dumps({"a": json.loads("[" * 30 + "]" * 30)}).encode(), "nests deeper than 8"),
        (b'{"step": ' + b"9" * 5000 + b"}", "not JSON"),
        (b"\xff\xfe", "UTF-8"),
    ],
)
def test_hostile_bodies_are_400_and_the_server_keeps_serving(
    server: PolicyServer, raw: bytes, needle: str
) -> None:
    status, reply, _ = _post(server.port, raw)
    assert status == 400 and needle in reply["error"]
    status, _, _ = _post(server.port, json.dumps(_body()).encode())
    assert status == 200


def test_protocol_errors_get_json(server: PolicyServer) -> None:
    with socket.create_connection(("127.0.0.1", server.port), timeout=10) as s:
        s.sendall(b"BREW /pot HTTP/1.1\r\nHost: x\r\n\r\n")
        data = b""
        while b"}" not in data:
            chunk = s.recv(4096)
            if not chunk:
                break
            data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    assert head.startswith(b"HTTP/1.1 501") and "error" in json.loads(body)


def test_limits_are_checked() -> None:
    with pytest.raises(UserError, match="max_connections must be >= 1"):
        ServerLimits(max_connections=0)
    with pytest.raises(UserError, match="request_timeout_s must be a finite number > 0"):
        ServerLimits(request_timeout_s=float("nan"))
