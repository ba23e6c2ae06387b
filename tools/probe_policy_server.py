"""Probe ``haltnav serve-policy`` the way issue 11 did: a bomb, slowloris, a flood, bad input.

Starts the server as a subprocess (``python -m haltnav_agent.cli serve-policy --port 0``, so it
works on any checkout: run it before and after a change), then:

- posts a 16000 x 16000 all-black PNG (under 1 MB) and reports the status, the time to the answer
  and the server's peak memory (``VmHWM``) afterwards;
- opens ``--slowloris`` sockets that drip header bytes and counts how many the server has closed
  after ``--wait`` seconds;
- fires ``--concurrent`` requests at once and counts the answers by status (and those with none);
- posts each hostile body of the issue and prints the status it got (``dropped`` when none).

    python tools/probe_policy_server.py
    python tools/probe_policy_server.py --slowloris 170 --concurrent 200 --json

Nothing here is asserted by tests (tests/test_policies_http_server.py holds those).
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import http.client
import json
import os
import re
import socket
import struct
import subprocess
import sys
import threading
import time
import zlib
from collections import Counter
from typing import Any

from haltnav_agent.executor.policies.wire import request_body
from haltnav_agent.testing import GridWorldBackend, two_rooms
from haltnav_agent.types import Pose


def png_bomb(width: int, height: int) -> bytes:
    """A valid all-black RGB PNG whose deflate stream repeats one fully flushed block."""
    rows = 100
    block = b"\x00" * ((width * 3 + 1) * rows)
    c = zlib.compressobj(6)
    first = c.compress(block) + c.flush(zlib.Z_FULL_FLUSH)
    again = c.compress(block) + c.flush(zlib.Z_FULL_FLUSH)
    n = height // rows
    adler = ((n * len(block)) % 65521) << 16 | 1
    stream = first + again * (n - 1) + b"\x03\x00" + struct.pack(">I", adler)

    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = struct.pack(">I", zlib.crc32(kind + data))
        return struct.pack(">I", len(data)) + kind + data + crc

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", stream) + chunk(b"IEND", b"")
    )


def body(**over: Any) -> dict[str, Any]:
    walls, snippet = two_rooms()
    obs = GridWorldBackend(walls, width=32, height=24).reset(Pose(1.0, 1.0, None, 0.0))
    return {**request_body(obs, snippet, reset=True, instruction="go"), **over}


def post(port: int, raw: bytes, timeout: float) -> int | str:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=timeout)
    try:
        conn.request("POST", "/eval_vln", body=raw, headers={"Content-Type": "application/json"})
        resp = conn.getresponse()
        resp.read()
        return resp.status
    except TimeoutError:
        return "timeout"
    except (OSError, http.client.HTTPException):
        return "dropped"
    finally:
        conn.close()


def peak_rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        m = re.search(r"VmHWM:\s+(\d+) kB", f.read())
    return int(m.group(1)) / 1024 if m else float("nan")


def closed(sock: socket.socket) -> bool:
    try:
        while True:
            if not sock.recv(65536):
                return True
    except BlockingIOError:
        return False
    except OSError:
        return True


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--slowloris", type=int, default=170)
    ap.add_argument("--wait", type=float, default=15.0, help="seconds before counting closed")
    ap.add_argument("--concurrent", type=int, default=200)
    ap.add_argument("--client-timeout", type=float, default=30.0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    proc = subprocess.Popen(
        [sys.executable, "-m", "haltnav_agent.cli", "serve-policy", "--port", "0"],
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ},
    )
    out: dict[str, Any] = {}
    try:
        assert proc.stderr is not None
        line = proc.stderr.readline()
        m = re.search(r"http://127\.0\.0\.1:(\d+)", line)
        if not m:
            raise SystemExit(f"server did not start: {line!r}")
        port = int(m.group(1))
        threading.Thread(target=proc.stderr.read, daemon=True).start()  # keep the pipe empty
        post(port, json.dumps(body()).encode(), 30.0)
        out["rss_before_mb"] = round(peak_rss_mb(proc.pid), 1)

        bomb = png_bomb(16000, 16000)
        raw = json.dumps(body(image=base64.b64encode(bomb).decode())).encode()
        t0 = time.perf_counter()
        status = post(port, raw, 120.0)
        out["bomb"] = {
            "request_kb": round(len(raw) / 1024),
            "status": status,
            "answer_s": round(time.perf_counter() - t0, 3),
            "server_peak_rss_mb": round(peak_rss_mb(proc.pid), 1),
        }

        socks = []
        for _ in range(args.slowloris):
            s = socket.create_connection(("127.0.0.1", port))
            s.sendall(b"POST /eval_vln HTTP/1.1\r\nHost: x\r\n")
            s.setblocking(False)
            socks.append(s)
        t_end = time.monotonic() + args.wait
        while time.monotonic() < t_end:
            for s in socks:
                with contextlib.suppress(OSError):
                    s.send(b"X")
            time.sleep(1.0)
        still_open = sum(not closed(s) for s in socks)
        for s in socks:
            s.close()
        out["slowloris"] = {"opened": args.slowloris, "open_after_s": args.wait, "open": still_open}

        payload = json.dumps(body()).encode()
        results: list[int | str] = []
        lock = threading.Lock()

        def one() -> None:
            r = post(port, payload, args.client_timeout)
            with lock:
                results.append(r)

        t0 = time.perf_counter()
        threads = [threading.Thread(target=one, daemon=True) for _ in range(args.concurrent)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=args.client_timeout + 30.0)
        out["concurrent"] = {
            "requests": args.concurrent,
            "answers": dict(Counter(str(r) for r in results)),
            "wall_s": round(time.perf_counter() - t0, 2),
        }

        hostile = {
            "pose 1e300": json.dumps(body(pose=[1e300, 1e300, 0.0])).encode(),
            "target 1e300": json.dumps(body(target=[1e300, 1e300])).encode(),
            "hfov_deg 0": json.dumps(body(camera={"hfov_deg": 0})).encode(),
            "empty image": json.dumps(body(image="")).encode(),
            "step 10**400": json.dumps(body(step=10**400)).encode(),
            "nested [ x 100000": b"[" * 100_000,
            "5000-digit int": b'{"step": ' + b"9" * 5000 + b"}",
        }
        out["hostile"] = {k: post(port, v, 30.0) for k, v in hostile.items()}
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    if args.json:
        print(json.dumps(out, indent=2))
        return
    for k, v in out.items():
        print(f"{k}: {v}")


if __name__ == "__main__":
    main()
