"""A throwaway PostgreSQL server on 127.0.0.1 for the belief-store tests.

It runs Debian's binaries (``$PGBIN`` or the newest ``/usr/lib/postgresql/*/bin``), as the
``postgres`` user when the tests run as root (``initdb`` refuses root), in the foreground as a
child process, so it is stopped by its own pid. ``tools/check.sh`` installs the binaries; without
them the tests skip with the reason (and fail under ``CI=true``, so they never silently stop).
"""

from __future__ import annotations

import contextlib
import glob
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest


def _bindir() -> Path | None:
    cands = [os.environ.get("PGBIN", ""), *sorted(glob.glob("/usr/lib/postgresql/*/bin"))[::-1]]
    for c in cands:
        if c and (Path(c) / "postgres").exists() and (Path(c) / "initdb").exists():
            return Path(c)
    return None


def _as_postgres() -> list[str]:
    if os.geteuid() != 0:
        return []
    import pwd

    pw = pwd.getpwnam("postgres")
    return ["setpriv", f"--reuid={pw.pw_uid}", f"--regid={pw.pw_gid}", "--init-groups", "--"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextlib.contextmanager
def postgres_server() -> Iterator[str]:
    """Start a server; yields its ``postgresql://`` URL; stops it and removes its files."""
    bindir = _bindir()
    if bindir is None:
        why = "no PostgreSQL server binaries (apt-get install postgresql, or set PGBIN)"
        if os.environ.get("CI") == "true":
            pytest.fail(why)
        pytest.skip(why)
    prefix = _as_postgres()
    if prefix:
        try:
            import pwd

            pwd.getpwnam("postgres")
        except KeyError:
            pytest.skip("running as root without a postgres user to run the server as")
    tmp = Path(tempfile.mkdtemp(prefix="haltnav-pg-"))
    data = tmp / "data"
    if prefix:
        shutil.chown(tmp, "postgres", "postgres")
    tmp.chmod(0o700)
    port = _free_port()
    subprocess.run(
        [*prefix, str(bindir / "initdb"), "-D", str(data), "-U", "postgres", "--auth=trust",
         "--encoding=UTF8", "--locale=C.UTF-8", "--no-sync"],
        check=True, capture_output=True,
    )  # fmt: skip
    log = (tmp / "server.log").open("wb")
    proc = subprocess.Popen(
        [*prefix, str(bindir / "postgres"), "-D", str(data), "-c", "listen_addresses=127.0.0.1",
         "-c", f"port={port}", "-c", f"unix_socket_directories={tmp}", "-c", "fsync=off",
         "-c", "synchronous_commit=off", "-c", "full_page_writes=off"],
        stdout=log, stderr=subprocess.STDOUT,
    )  # fmt: skip
    url = f"postgresql://postgres@127.0.0.1:{port}/postgres"
    try:
        import psycopg

        deadline = time.monotonic() + 30
        while True:
            # The port accepts before the server does ("the database system is starting up").
            try:
                psycopg.connect(url, connect_timeout=2).close()
                break
            except psycopg.OperationalError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError((tmp / "server.log").read_text()) from None
                time.sleep(0.02)
        yield url
    finally:
        proc.send_signal(signal.SIGINT)  # fast shutdown
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()
        shutil.rmtree(tmp, ignore_errors=True)


def fresh_database(url: str, name: str) -> str:
    """A new empty database on the server at ``url``; its URL."""
    import psycopg

    with psycopg.connect(url, autocommit=True) as conn:
        conn.execute(f'DROP DATABASE IF EXISTS "{name}"')
        conn.execute(f'CREATE DATABASE "{name}"')
    return url.rsplit("/", 1)[0] + f"/{name}"
