"""Writing result files: made folders, clear errors, nothing lost, devices never replaced."""

from __future__ import annotations

import errno
import os
import stat
import threading
from pathlib import Path

import numpy as np
import pytest

from haltnav_agent.errors import OutputError, UserError
from haltnav_agent.outputs import (
    ensure_dir,
    ensure_parent,
    output_error,
    write_bytes,
    write_each,
    write_image,
    write_text,
)

DEV_FULL = Path("/dev/full")
needs_dev_full = pytest.mark.skipif(
    not (DEV_FULL.exists() and stat.S_ISCHR(DEV_FULL.stat().st_mode)),
    reason="needs the /dev/full device",
)


def test_missing_folders_are_made_and_a_file_is_replaced_keeping_its_mode(tmp_path) -> None:
    target = tmp_path / "new" / "deeper" / "out.txt"
    assert write_text(target, "one\n") == target and target.read_text() == "one\n"
    target.chmod(0o640)
    write_text(target, "two\n")
    assert target.read_text() == "two\n" and stat.S_IMODE(target.stat().st_mode) == 0o640
    assert sorted(p.name for p in target.parent.iterdir()) == ["out.txt"]  # no temporary left


def test_a_path_through_a_file_names_that_file(tmp_path) -> None:
    blocker = tmp_path / "notes.txt"
    blocker.write_text("keep me")
    for call in (write_text, lambda p, _t: ensure_dir(p), lambda p, _t: ensure_parent(p)):
        with pytest.raises(OutputError) as info:
            call(blocker / "sub" / "out.osm", "x")
        assert info.value.errno == errno.ENOTDIR
        assert f"{blocker} is a file, not a folder" in info.value.message
        assert str(blocker / "sub" / "out.osm") in info.value.message
    with pytest.raises(OutputError, match="it is a file, not a folder"):
        ensure_dir(blocker)
    assert blocker.read_text() == "keep me"


def test_a_folder_where_a_file_is_expected(tmp_path) -> None:
    for call in (write_text, lambda p, _t: ensure_parent(p)):
        with pytest.raises(OutputError) as info:
            call(tmp_path, "x")
        assert info.value.errno == errno.EISDIR and "give a file name" in info.value.message


@needs_dev_full
def test_a_full_disk_says_so_and_the_symlink_stays(tmp_path) -> None:
    link = tmp_path / "belief.osm"
    link.symlink_to(DEV_FULL)
    with pytest.raises(OutputError) as info:
        write_text(link, "<osm/>\n")
    assert info.value.errno == errno.ENOSPC
    assert (
        "No space left on device" in info.value.message and "free some space" in info.value.message
    )
    assert link.is_symlink() and stat.S_ISCHR(DEV_FULL.stat().st_mode)


def test_a_fifo_is_written_into_not_replaced(tmp_path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()), daemon=True)
    reader.start()
    write_text(fifo, "through the pipe\n")
    reader.join(10)
    assert got == [b"through the pipe\n"] and stat.S_ISFIFO(fifo.stat().st_mode)


def test_a_failed_write_keeps_the_previous_file(tmp_path) -> None:
    resource = pytest.importorskip("resource")
    target = tmp_path / "report.md"
    target.write_text("the old report\n")
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    # Python ignores SIGXFSZ, so a write past the limit fails with EFBIG, as on a full disk.
    resource.setrlimit(resource.RLIMIT_FSIZE, (1000, hard))
    try:
        with pytest.raises(OutputError) as info:
            write_text(target, "x" * 5000)
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
    assert info.value.errno == errno.EFBIG and str(target) in info.value.message
    assert target.read_text() == "the old report\n"
    assert [p.name for p in tmp_path.iterdir()] == ["report.md"]


def test_os_reasons_get_advice() -> None:
    denied = output_error("/srv/out.png", PermissionError(errno.EACCES, "Permission denied"))
    assert denied.message == (
        "cannot write /srv/out.png: Permission denied; choose a folder you can write to"
    )
    ro = output_error("/mnt/x", OSError(errno.EROFS, "Read-only file system"))
    assert "read-only" in ro.message and ro.path == "/mnt/x" and ro.errno == errno.EROFS


@pytest.mark.skipif(not Path("/sys/kernel").is_dir(), reason="needs Linux sysfs")
def test_a_place_that_takes_no_files(tmp_path) -> None:
    # /sys refuses new files even to root (a chmod'ed folder would not stop root).
    with pytest.raises(OutputError) as info:
        write_text("/sys/kernel/haltnav-test.osm", "x")
    assert info.value.errno in (errno.EACCES, errno.EPERM, errno.ENOENT)
    assert "/sys/kernel/haltnav-test.osm" in info.value.message


def test_write_each_keeps_going_and_says_what_failed(tmp_path) -> None:
    blocker = tmp_path / "f"
    blocker.write_text("")
    ok = tmp_path / "ok.txt"
    out = write_each(
        [(blocker / "a.txt", lambda p: write_text(p, "a")), (ok, lambda p: write_text(p, "b"))]
    )
    assert out.status == "partial" and out.written == (ok,) and not out.ok
    assert len(out.errors) == 1 and out.errors[0].path == str(blocker / "a.txt")
    assert write_each([]).status == "none"
    assert write_each([(ok, lambda p: write_bytes(p, b"c"))]).status == "written"


def test_write_image_by_suffix(tmp_path) -> None:
    img = np.zeros((4, 5, 3), np.uint8)
    out = write_image(tmp_path / "a" / "x.png", img)
    assert out.read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(UserError, match="suffix"):
        write_image(tmp_path / "x.nope", img)
