"""Probe the HTTP policy client against misbehaving servers, the way issue 11 did.

Three servers on 127.0.0.1, each in this process:

- a **drip** server that answers a valid reply one byte every ``--drip-s`` seconds (each byte
  well inside the per-read timeout): how long one ``act`` call takes;
- a **huge** server that streams a ``--huge-mb`` reply: the client's peak memory afterwards
  (``ru_maxrss``; the server streams one 64 KB buffer, so the growth is the client's);
- a **failing** server (HTTP 500 every time): how a whole ``Navigator.run`` episode ends, with
  how many snippets and model calls.

    python tools/probe_policy_client.py
    python tools/probe_policy_client.py --huge-mb 300 --json

Nothing here is asserted by tests (tests/test_policies_http.py holds those).
"""

from __future__ import annotations

import argparse
import json
import resource
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

from haltnav_agent.agent.compose import build_sim_session
from haltnav_agent.executor.executor import Executor
from haltnav_agent.executor.policies.http_client import HttpPolicy
from haltnav_agent.testing import GridWorldBackend, two_rooms
from haltnav_agent.types import Pose


def serve(handle: Callable[[socket.socket], None]) -> tuple[str, Callable[[], None]]:
    lsock = socket.socket()
    lsock.bind(("127.0.0.1", 0))
    lsock.listen(16)
    lsock.settimeout(0.1)
    stop = threading.Event()

    def one(conn: socket.socket) -> None:
        with conn:
            conn.settimeout(10.0)
            try:
                data = b""
                while b"\r\n\r\n" not in data:
                    data += conn.recv(65536)
                head, _, rest = data.partition(b"\r\n\r\n")
                n = next(
                    int(x.split(b":")[1])
                    for x in head.split(b"\r\n")
                    if x.lower().startswith(b"content-length")
                )
                while len(rest) < n:
                    rest += conn.recv(65536)
                handle(conn)
            except OSError:
                pass

    def loop() -> None:
        while not stop.is_set():
            try:
                c, _ = lsock.accept()
            except TimeoutError:
                continue
            threading.Thread(target=one, args=(c,), daemon=True).start()

    threading.Thread(target=loop, daemon=True).start()

    def close() -> None:
        stop.set()
        lsock.close()

    return f"http://127.0.0.1:{lsock.getsockname()[1]}", close


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--drip-s", type=float, default=1.5)
    ap.add_argument("--drip-give-up-s", type=float, default=60.0, help="stop dripping after this")
    ap.add_argument("--huge-mb", type=int, default=300)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    out: dict[str, Any] = {}
    walls, snippet = two_rooms()
    obs = GridWorldBackend(walls, width=96, height=72).reset(Pose(1.0, 1.0, None, 0.0))

    reply = b'HTTP/1.1 200 OK\r\nContent-Length: 15\r\n\r\n{"action": [1]}'

    def drip(conn: socket.socket) -> None:
        t_end = time.monotonic() + args.drip_give_up_s
        for b in reply:
            if time.monotonic() > t_end:
                return
            conn.sendall(bytes([b]))
            time.sleep(args.drip_s)

    url, close = serve(drip)
    client = HttpPolicy(url, retries=0)
    client.reset("go")
    t0 = time.perf_counter()
    try:
        client.act(obs, snippet)
        what = "answered"
    except Exception as e:
        what = str(e)
    out["drip"] = {"act_s": round(time.perf_counter() - t0, 2), "result": what[:160]}
    close()

    total = args.huge_mb * 1024 * 1024

    def huge(conn: socket.socket) -> None:
        conn.sendall(f"HTTP/1.1 200 OK\r\nContent-Length: {total}\r\n\r\n".encode())
        buf, sent = b"[" * 65536, 0
        while sent < total:
            conn.sendall(buf)
            sent += len(buf)

    url, close = serve(huge)
    ex = Executor(GridWorldBackend(walls, width=96, height=72), HttpPolicy(url, retries=0))
    ex.reset(Pose(1.0, 1.0, None, 0.0))
    before = rss_mb()
    t0 = time.perf_counter()
    r = ex.run(snippet)
    out["huge"] = {
        "reply_mb": args.huge_mb,
        "status": r.status,
        "s": round(time.perf_counter() - t0, 2),
        "peak_rss_before_mb": round(before, 1),
        "peak_rss_after_mb": round(rss_mb(), 1),
        "message": r.message[:160],
    }
    close()

    def failing(conn: socket.socket) -> None:
        data = b'{"error": "model crashed"}'
        conn.sendall(b"HTTP/1.1 500 Oops\r\nContent-Length: %d\r\n\r\n" % len(data) + data)

    url, close = serve(failing)
    s = build_sim_session("home_apartment", policy=url, monitor="none")
    ep = s.navigator.run("kitchen", start="study")
    out["failing"] = {
        "status": ep.status,
        "snippets": ep.snippets,
        "llm_calls": ep.llm_calls,
        "message": ep.message[:200],
    }
    close()
    if args.json:
        print(json.dumps(out, indent=2))
        return
    for k, v in out.items():
        print(f"{k}: {v}")


if __name__ == "__main__":
    main()
