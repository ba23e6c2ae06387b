"""Writing results to files without losing them or hiding why a write failed.

Every command and library call that writes a result goes through here, so that the rules are the
same everywhere:

- Missing parent folders are created (as ``mkdir -p`` would); a path through a regular file, a
  folder where a file is expected, a read-only place or a full disk raise :class:`OutputError`
  naming the path, the operating system's reason and what to do.
- Regular files are replaced atomically (a temporary file in the same folder, then a rename), so
  a failed write leaves the previous file intact. An existing device, FIFO or socket (``/dev/null``,
  ``/dev/stdout``) is written into as a shell redirection would, never replaced.
- A symlink is written through: its target changes, the link stays.
"""

from __future__ import annotations

import errno as errnos
import os
import secrets
import stat
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from haltnav_agent.errors import OutputError, UserError

__all__ = [
    "WriteOutcome",
    "ensure_dir",
    "ensure_parent",
    "output_error",
    "output_errors",
    "write_bytes",
    "write_each",
    "write_image",
    "write_text",
]

_HINTS = {
    errnos.ENOSPC: "free some space or choose another place",
    errnos.EFBIG: "the file is over a size limit; free space, raise the limit or write elsewhere",
    errnos.EACCES: "choose a folder you can write to",
    errnos.EPERM: "choose a folder you can write to",
    errnos.EROFS: "the file system is read-only; choose another place",
    errnos.EISDIR: "that is a folder; give a file name",
    errnos.ENOTDIR: "a part of the path is a file, not a folder; choose another path",
    errnos.ENOENT: "no file can be made there; choose another path",
    errnos.ENAMETOOLONG: "use a shorter name",
}
if hasattr(errnos, "EDQUOT"):
    _HINTS[errnos.EDQUOT] = "the disk quota is used up; free some space or choose another place"


def _file_in_the_way(path: Path) -> Path | None:
    """The nearest existing ancestor of ``path`` that is not a folder, if any."""
    for parent in path.parents:
        try:
            st = parent.stat()
        except OSError:
            continue
        return None if stat.S_ISDIR(st.st_mode) else parent
    return None


def output_error(path: str | Path, exc: OSError) -> OutputError:
    """An :class:`OutputError` for ``path`` from the OS error that stopped its write."""
    code = exc.errno
    reason = exc.strerror or str(exc)
    if code == errnos.ENOTDIR or isinstance(exc, FileExistsError):
        blocker = _file_in_the_way(Path(path))
        if blocker is not None:
            return OutputError(
                path, f"{blocker} is a file, not a folder", errno=code,
                hint="choose another path, or move that file away",
            )  # fmt: skip
    return OutputError(path, reason, errno=code, hint=_HINTS.get(code or 0, "choose another path"))


@contextmanager
def output_errors(path: str | Path) -> Iterator[Path]:
    """Turn any ``OSError`` raised in the block into an :class:`OutputError` naming ``path``."""
    try:
        yield Path(path)
    except OSError as exc:
        raise output_error(path, exc) from None


def _a_folder(path: Path) -> OutputError:
    return OutputError(path, "it is a folder", errno=errnos.EISDIR, hint="give a file name")


def _refuse_file_in_the_way(path: Path) -> None:
    blocker = _file_in_the_way(path)
    if blocker is not None:
        raise OutputError(
            path, f"{blocker} is a file, not a folder", errno=errnos.ENOTDIR,
            hint="choose another path, or move that file away",
        )  # fmt: skip


def ensure_dir(path: str | Path) -> Path:
    """Make the folder ``path`` (and its parents) if missing; return it.

    Raises:
        OutputError: ``path`` is a file, lies under a file, or cannot be made.
    """
    p = Path(path)
    with output_errors(p):
        if p.exists() and not p.is_dir():
            raise OutputError(
                p, "it is a file, not a folder", errno=errnos.ENOTDIR,
                hint="give a folder name, or move that file away",
            )  # fmt: skip
        _refuse_file_in_the_way(p)
        p.mkdir(parents=True, exist_ok=True)
    return p


def ensure_parent(path: str | Path) -> Path:
    """Check that ``path`` can be a file and make its missing parent folders; return it.

    Raises:
        OutputError: ``path`` is an existing folder, lies under a file, or its folder cannot be
            made.
    """
    p = Path(path)
    with output_errors(p):
        if p.is_dir():
            raise _a_folder(p)
        _refuse_file_in_the_way(p)
        p.parent.mkdir(parents=True, exist_ok=True)
    return p


def _open_new(folder: Path, name: str) -> tuple[int, Path]:
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    for _ in range(100):
        # Short enough that a name near the file system's limit still has a temporary twin.
        tmp = folder / f".{name[:200]}.{secrets.token_hex(4)}.tmp"
        try:
            # Mode 0o666 lets the kernel apply the umask, as it would for a plain open().
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(errnos.EEXIST, "no free temporary name", str(folder))


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to the file ``path`` (see the module notes); return ``path``.

    Raises:
        OutputError: The file cannot be written; a regular file that was there is unchanged.
    """
    target = Path(path)
    with output_errors(target):
        real = Path(os.path.realpath(target)) if target.is_symlink() else target
        try:
            st: os.stat_result | None = real.stat()
        except FileNotFoundError:
            st = None
        if st is not None and stat.S_ISDIR(st.st_mode):
            raise _a_folder(target)
        if st is not None and not stat.S_ISREG(st.st_mode):
            with real.open("wb") as fh:
                fh.write(data)
            return target
        ensure_parent(real)
        fd, tmp = _open_new(real.parent, real.name)
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            if st is not None:
                os.chmod(tmp, stat.S_IMODE(st.st_mode))
            os.replace(tmp, real)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
    return target


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` as UTF-8 to the file ``path`` (see :func:`write_bytes`)."""
    return write_bytes(path, text.encode("utf-8"))


def write_image(path: str | Path, image: Any) -> Path:
    """Write an OpenCV image (BGR or one channel); the suffix picks the format (``.png``...).

    Raises:
        UserError: OpenCV has no encoder for the suffix, or cannot encode this image.
        OutputError: The file cannot be written.
    """
    import cv2  # only the writers of images need it

    p = Path(path)
    try:
        ok, buf = cv2.imencode(p.suffix, image)
    except cv2.error:
        ok = False
    if not ok:
        raise UserError(
            f"cannot write image {p}: no encoder for the suffix {p.suffix!r} and this image; "
            "use a .png name"
        )
    return write_bytes(p, buf.tobytes())


@dataclass(frozen=True)
class WriteOutcome:
    """What became of the files a call was asked to write.

    Attributes:
        status: ``written`` (all), ``partial`` (some), ``failed`` (none), ``none`` (none asked).
        written: The files written.
        errors: Why each of the others was not.
    """

    status: Literal["written", "partial", "failed", "none"]
    written: tuple[Path, ...] = ()
    errors: tuple[OutputError, ...] = ()

    @property
    def ok(self) -> bool:
        """Nothing failed."""
        return not self.errors


def write_each(jobs: Iterable[tuple[Path, Callable[[Path], object]]]) -> WriteOutcome:
    """Run each ``write(path)``; a failed one is recorded and the later ones still run."""
    written: list[Path] = []
    errors: list[OutputError] = []
    for path, write in jobs:
        try:
            write(path)
        except OutputError as exc:
            errors.append(exc)
        else:
            written.append(path)
    status: Literal["written", "partial", "failed", "none"] = (
        ("partial" if written else "failed") if errors else ("written" if written else "none")
    )
    return WriteOutcome(status, tuple(written), tuple(errors))
