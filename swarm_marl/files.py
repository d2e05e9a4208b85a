"""Atomic file writes: a unique temporary file beside the target, fsync, then rename.

Readers never see a half-written file, two processes writing the same target never
share a temporary file, and a failed write (disk full, read-only folder) leaves no
temporary file behind and the old file as it was, and raises `FileWriteError` with a
message a user can act on.

A writer may fail with an `OSError` or with a `RuntimeError`: `torch.save` reports a
failed write as `RuntimeError: [enforce fail at inline_container.cc:...] unexpected pos`
or `PytorchStreamWriter failed writing file ...`, without an errno. Whether such a
failure was a full disk is read from the folder's free space (`os.statvfs`) before the
temporary file is removed.
"""

from __future__ import annotations

import contextlib
import errno
import os
import traceback
import uuid
from collections.abc import Callable
from pathlib import Path

_HINTS = {
    errno.ENOSPC: "the disk is full; free some space and resume",
    errno.EDQUOT: "the disk quota is exhausted; free some space and resume",
    errno.EROFS: "the file system is read-only; choose another folder",
    errno.EACCES: "permission denied; choose a folder you can write to",
    errno.EPERM: "permission denied; choose a folder you can write to",
}


class FileWriteError(RuntimeError):
    """A file could not be written; the message names the file, the cause and a remedy."""

    def __init__(self, message: str, errno_code: int | None = None) -> None:
        super().__init__(message)
        self.errno = errno_code


def describe_os_error(path: Path, exc: OSError) -> str:
    """`path: cause (remedy)` for an OSError raised while writing `path`."""
    hint = _HINTS.get(exc.errno or 0)
    cause = exc.strerror or str(exc)
    return f"cannot write {path}: {cause}" + (f" ({hint})" if hint else "")


FULL_BELOW_BYTES = 1 << 20
"""A folder with less free space than this (1 MiB) after a failed write is full."""


def _disk_full(folder: Path) -> bool:
    """Whether the file system holding `folder` has (almost) no space left."""
    try:
        info = os.statvfs(folder)
    except (OSError, AttributeError):  # no statvfs on Windows
        return False
    return info.f_bavail * info.f_frsize < FULL_BELOW_BYTES


def describe_writer_error(path: Path, exc: Exception) -> str:
    """`cannot write path: cause` for a writer's failure that carries no errno (torch)."""
    if _disk_full(path.parent) or "no space left" in str(exc).lower():
        cause = os.strerror(errno.ENOSPC)
        return f"cannot write {path}: {cause} ({_HINTS[errno.ENOSPC]})"
    lines = str(exc).strip().splitlines()
    return f"cannot write {path}: {lines[0] if lines else type(exc).__name__}"


def describe_file_error(exc: OSError) -> str:
    """`file: cause (remedy)` for any OSError (a read or a write), on one line."""
    if exc.strerror is None:
        return str(exc)
    hint = _HINTS.get(exc.errno or 0)
    where = "" if exc.filename is None else f"{exc.filename}: "
    if exc.filename2 is not None:  # a copy or a rename: from -> to
        where = f"{exc.filename} -> {exc.filename2}: "
    return f"{where}{exc.strerror}" + (f" ({hint})" if hint else "")


def temporary_path(path: Path) -> Path:
    """A temporary name beside `path`, unique to this process and call."""
    return path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp{path.suffix}")


def atomic_write(path: str | Path, write: Callable[[Path], object]) -> Path:
    """Call `write(temporary)` and move the result onto `path` in one rename.

    The temporary file is fsynced before the rename, and removed if anything fails;
    `path` is untouched until the rename. OS errors, and the `RuntimeError`s torch's
    writer raises for a failed write, come back as `FileWriteError` naming `path` (a full
    disk says so, see `describe_writer_error`).
    """
    path = Path(path)
    temporary = temporary_path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write(temporary)
        with open(temporary, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(temporary, path)
        _fsync_directory(path.parent)
    except FileWriteError:
        raise
    except OSError as exc:
        raise FileWriteError(describe_os_error(path, exc), exc.errno) from exc
    except RuntimeError as exc:  # torch.save: "unexpected pos", "failed writing file"
        full = _disk_full(path.parent)  # before the temporary file frees its space
        message = describe_writer_error(path, exc)
        _release_frames(exc)
        raise FileWriteError(message, errno.ENOSPC if full else None) from exc
    finally:
        temporary.unlink(missing_ok=True)
    return path


def _release_frames(exc: BaseException) -> None:
    """Drop the locals of the finished frames behind `exc` and the errors it chains.

    torch.save's writer skips closing its file when writing the end of the file fails
    (a full disk), and the traceback's frames keep that writer alive: the removed
    temporary file would hold its space for as long as the error is kept."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        traceback.clear_frames(exc.__traceback__)  # skips the frames still running
        exc = exc.__cause__ or exc.__context__


def _fsync_directory(folder: Path) -> None:
    """Make the rename itself durable (not every platform can open a directory)."""
    try:
        descriptor = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        with contextlib.suppress(OSError):
            os.fsync(descriptor)
    finally:
        os.close(descriptor)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write `data` to `path` atomically (see `atomic_write`)."""
    return atomic_write(path, lambda temporary: temporary.write_bytes(data))


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write `text` to `path` atomically (see `atomic_write`)."""
    return atomic_write(path, lambda temporary: temporary.write_text(text))


__all__ = [
    "FileWriteError",
    "atomic_write",
    "atomic_write_bytes",
    "atomic_write_text",
    "describe_file_error",
    "describe_os_error",
    "describe_writer_error",
]
