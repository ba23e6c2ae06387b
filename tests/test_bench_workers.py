"""Benchmark workers end when their parent is killed (no orphans after ``kill -9``)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(
    not Path("/proc/self/task").is_dir(), reason="finds processes through Linux /proc"
)

ORPHAN_EXIT_CODE = 70


def _children(pid: int) -> set[int]:
    kids: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*/children"):
        try:
            kids.update(int(k) for k in task.read_text().split())
        except OSError:  # the task ended meanwhile
            continue
    return kids


def _running(pid: int) -> bool:
    """Alive and not a zombie (an orphan's zombie may wait for a reaper that never comes)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] not in ("Z", "X")


def _wait_for(what: Callable[[], object], seconds: float) -> object:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        got = what()
        if got:
            return got
        time.sleep(0.2)
    return what()


def _kill_all(pids: set[int]) -> None:
    for pid in pids:
        if _running(pid):
            os.kill(pid, signal.SIGKILL)


def test_kill_9_of_bench_takes_its_workers_with_it(tmp_path) -> None:
    cmd = [sys.executable, "-m", "haltnav_agent", "bench", "--workers", "2", "--limit", "2",
           "--methods", "haltnav", "--levels", "L2", "--out", str(tmp_path)]  # fmt: skip
    parent = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers: set[int] = set()
    try:
        got = _wait_for(lambda: len(_children(parent.pid)) >= 2 and _children(parent.pid), 120)
        assert got, "the bench never started its two workers"
        workers = set(got)  # type: ignore[arg-type]
        parent.send_signal(signal.SIGKILL)
        parent.wait(30)
        left = _wait_for(lambda: not any(_running(w) for w in workers), 15)
        assert left, f"workers {sorted(w for w in workers if _running(w))} outlived their parent"
    finally:
        parent.kill()
        parent.wait(30)
        _kill_all(workers)


_PARENT = """
import multiprocessing, os, sys, time
from haltnav_agent.bench.workers import exit_with_parent

def child(parent_pid):
    how = exit_with_parent(parent_pid, use_prctl={use_prctl})
    print(os.getpid(), how, flush=True)  # armed: from here on only the mechanism can end it
    time.sleep(600)

if __name__ == "__main__":
    multiprocessing.get_context("fork").Process(target=child, args=(os.getpid(),)).start()
    time.sleep(600)
"""


@pytest.mark.parametrize("use_prctl", [True, False], ids=["prctl", "watch_thread"])
def test_a_worker_exits_when_its_parent_is_killed(use_prctl: bool, tmp_path) -> None:
    script = tmp_path / "parent.py"
    script.write_text(textwrap.dedent(_PARENT.format(use_prctl=use_prctl)))
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    child = 0
    try:
        assert parent.stdout is not None
        pid, how = parent.stdout.readline().split()
        child = int(pid)
        assert how == ("prctl" if use_prctl else "watch") and _running(child)
        parent.send_signal(signal.SIGKILL)
        parent.wait(30)
        assert _wait_for(lambda: not _running(child), 15), "the child outlived its parent"
    finally:
        parent.kill()
        parent.wait(30)
        _kill_all({child} if child else set())


def test_a_parent_gone_before_the_watch_began_ends_the_worker_at_once() -> None:
    # The parent died between fork and exit_with_parent: no death signal would come any more.
    code = "from haltnav_agent.bench.workers import exit_with_parent\n"
    code += "exit_with_parent(1)\nprint('survived')\n"  # pid 1 is not this process's parent
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == ORPHAN_EXIT_CODE and "survived" not in proc.stdout
