"""Checks every belief-store backend must pass: run against sqlite and postgres alike."""

from __future__ import annotations

import multiprocessing as mp
import time
from pathlib import Path

from planning_support import strip_map

from haltnav_agent.beliefstore import open_store
from haltnav_agent.planning import Planner
from haltnav_agent.planning.belief import Entry, Evidence

WRITERS = 4
PER_WRITER = 1000


def _write_many(spec: str, writer: int, start: mp.synchronize.Event) -> None:
    store = open_store(spec, writer=f"w{writer}")
    start.wait()
    for i in range(PER_WRITER):
        ev = Evidence(f"w{writer} #{i}", 1000.0 + i, "detector", 1.0, None, (float(i), 0.0, 1))
        store.write([Entry("object_seen", f"A|w{writer}-{i}", ev)])  # one transaction each
    store.close()


def concurrent_writers_lose_nothing(spec: str) -> None:
    """4 processes append 1000 entries each at once: every one is there, once, in order."""
    ctx = mp.get_context("fork")
    start = ctx.Event()
    procs = [ctx.Process(target=_write_many, args=(spec, w, start)) for w in range(WRITERS)]
    for p in procs:
        p.start()
    start.set()
    for p in procs:
        p.join(60)
        assert p.exitcode == 0
    batch = open_store(spec).read(0)
    targets = [e.target for e in batch.entries]
    assert len(targets) == WRITERS * PER_WRITER == len(set(targets))
    for w in range(WRITERS):
        mine = [int(t.rsplit("-", 1)[1]) for t in targets if t.startswith(f"A|w{w}-")]
        assert mine == list(range(PER_WRITER))  # each writer's entries in the order written
    assert batch.last_seq >= WRITERS * PER_WRITER


def _robot_b(spec: str, cache: str, out: mp.Queue) -> None:
    pl = Planner(strip_map(), cache_dir=cache)
    learnt = pl.attach_store(open_store(spec, writer="robot-b"))
    ev = pl.belief.closed.get("ad")
    route = pl.route("D", "A")
    out.put((learnt, ev.source if ev else None, ev.reason if ev else None, route.passages))


def second_robot_routes_around_the_first_ones_halt(spec: str, cache: Path) -> None:
    """Robot A halts at a door; robot B, another process planning afterwards, avoids it."""
    a = Planner(strip_map(), cache_dir=cache)
    a.attach_store(open_store(spec, writer="robot-a"))
    assert a.route("D", "A").passages == ("ad",)
    a.invalidate_passage("ad", "depth: blocked 0.8 m ahead", source="halt", confidence=0.9)
    ctx = mp.get_context("fork")
    out: mp.Queue = ctx.Queue()
    p = ctx.Process(target=_robot_b, args=(spec, str(cache), out))
    p.start()
    learnt, source, reason, passages = out.get(timeout=30)
    p.join(30)
    assert learnt == 1 and "ad" not in passages
    assert source == "robot" and reason == "robot-a (halt): depth: blocked 0.8 m ahead"


def _listener(spec: str, after: int, ready: mp.synchronize.Event, out: mp.Queue) -> None:
    store = open_store(spec, writer="listener")
    ready.set()
    got = store.wait(after, timeout_s=10.0)
    out.put((got, time.time(), [e.target for e in store.read(after).entries]))


def a_waiting_robot_hears_of_news_within_a_second(spec: str) -> float:
    """A robot blocked in ``wait`` wakes when another process writes; returns the delay."""
    store = open_store(spec, writer="robot-a")
    after = store.read(0).last_seq
    ctx = mp.get_context("fork")
    ready, out = ctx.Event(), ctx.Queue()
    p = ctx.Process(target=_listener, args=(spec, after, ready, out))
    p.start()
    assert ready.wait(10)
    time.sleep(0.3)  # let it reach its wait
    sent = time.time()
    store.write([Entry("passage_closed", "ad", Evidence("halt", sent, "halt"))])
    got, woke, targets = out.get(timeout=15)
    p.join(10)
    assert got and targets == ["ad"]
    delay = woke - sent
    assert delay < 1.0
    assert not store.wait(store.read(0).last_seq, timeout_s=0.2)  # nothing new: times out
    return delay
