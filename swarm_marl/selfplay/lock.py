"""The run lock: one process at a time in a self-play run folder."""

from __future__ import annotations

from pathlib import Path

from swarm_marl.config.loading import ConfigError

try:  # POSIX advisory lock: one process per self-play run folder
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]

LOCK_FILE = ".lock"
"""The lock's file in the run folder (never copied with the folder's outputs)."""


class RunLock:
    """An exclusive advisory lock on `<folder>/.lock`, held until `close()`.

    A second process that asks for the same folder gets a ConfigError at once (it does
    not wait). Where `fcntl` is missing (Windows) the file is opened but not locked.
    """

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self._handle = open(self.folder / LOCK_FILE, "a+")  # noqa: SIM115  (held for the run)
        if fcntl is not None:
            try:
                fcntl.flock(self._handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                self._handle.close()
                raise ConfigError(f"{self.folder} is in use by another self-play run") from None

    def close(self) -> None:
        """Release the lock (closing the file drops it)."""
        self._handle.close()


__all__ = ["LOCK_FILE", "RunLock"]
