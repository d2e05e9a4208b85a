"""Atomic file writes: a unique temporary file beside the target, fsync, then rename.

Readers never see a half-written file, two processes writing the same target never
share a temporary file, and a failed write (disk full, read-only folder) leaves no
temporary file behind and raises `FileWriteError` with a message a user can act on.
"""

from __future__ import annotations

import contextlib
import errno
import os
import uuid
from collections.abc import Callable
from pathlib import Path

_HINTS = {
    errno.ENOSPC: "the disk is full; free some space",
    errno.EDQUOT: "the disk quota is exhausted; free some space",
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


def temporary_path(path: Path) -> Path:
    """A temporary name beside `path`, unique to this process and call."""
    return path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp{path.suffix}")


def atomic_write(path: str | Path, write: Callable[[Path], object]) -> Path:
    """Call `write(temporary)` and move the result onto `path` in one rename.

    The temporary file is fsynced before the rename, and removed if anything fails.
    OS errors come back as `FileWriteError` naming `path`.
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
    except OSError as exc:
        raise FileWriteError(describe_os_error(path, exc), exc.errno) from exc
    finally:
        temporary.unlink(missing_ok=True)
    return path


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
    "describe_os_error",
]
