"""Benchmark worker processes that end when the process that started them dies.

A process pool's workers wait on their task queue. When the parent is killed outright
(``kill -9``, the OOM killer) nobody tells them to stop, and they would run on as orphans. Each
worker therefore asks the kernel for SIGKILL on its parent's death (Linux ``PR_SET_PDEATHSIG``)
or, where that is not available, watches its parent from a thread.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
from concurrent.futures import ProcessPoolExecutor
from multiprocessing.connection import wait
from typing import Literal

__all__ = ["exit_with_parent", "orphan_safe_pool"]

PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>
ORPHAN_EXIT_CODE = 70
WATCH_INTERVAL_S = 0.5


def _set_parent_death_signal(sig: int) -> bool:
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)  # the running libc, whichever it is
        prctl = libc.prctl
    except (OSError, AttributeError):
        return False
    return int(prctl(PR_SET_PDEATHSIG, ctypes.c_ulong(sig), 0, 0, 0)) == 0


def _parent_gone(parent_pid: int | None) -> bool:
    # A POSIX orphan is re-parented at once, so its parent id changes; the sentinel (a pipe the
    # parent holds, or its process handle on Windows) covers start methods where the direct
    # parent is not the pool's owner (forkserver) and systems that do not re-parent.
    if parent_pid is not None and os.name == "posix" and os.getppid() != parent_pid:
        return True
    parent = multiprocessing.parent_process()
    return parent is not None and not parent.is_alive()


def _watch(parent_pid: int | None) -> None:
    parent = multiprocessing.parent_process()
    while True:
        if parent is not None:
            wait([parent.sentinel], timeout=WATCH_INTERVAL_S)
        else:
            threading.Event().wait(WATCH_INTERVAL_S)
        if _parent_gone(parent_pid):
            os._exit(ORPHAN_EXIT_CODE)


def exit_with_parent(
    parent_pid: int | None, *, use_prctl: bool = True
) -> Literal["prctl", "watch"]:
    """Make this process end as soon as its parent dies; returns how.

    Call it first thing in a child process (a pool initializer). With ``prctl`` the kernel
    sends SIGKILL when the thread that started this process ends, so start pools from a thread
    that outlives them (as :func:`orphan_safe_pool` users do inside a ``with`` block).

    Args:
        parent_pid: The direct parent's pid if known (fork and spawn), else ``None``.
        use_prctl: Use Linux's parent-death signal where available; ``False`` forces the
            watching thread.
    """
    how: Literal["prctl", "watch"] = "watch"
    if use_prctl and _set_parent_death_signal(signal.SIGKILL):
        how = "prctl"
    else:
        watcher = threading.Thread(
            target=_watch, args=(parent_pid,), name="haltnav-parent-watch", daemon=True
        )
        watcher.start()
    # The parent may have died before the signal was asked for: then none will come.
    if _parent_gone(parent_pid):
        os._exit(ORPHAN_EXIT_CODE)
    return how


def orphan_safe_pool(workers: int) -> ProcessPoolExecutor:
    """A process pool whose workers exit when this process dies, even by SIGKILL."""
    ctx = multiprocessing.get_context()
    # Under fork and spawn this process is each worker's direct parent; under forkserver the
    # fork server is, so there the sentinel check alone decides.
    direct = os.getpid() if ctx.get_start_method() in ("fork", "spawn") else None
    return ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=exit_with_parent, initargs=(direct,)
    )
