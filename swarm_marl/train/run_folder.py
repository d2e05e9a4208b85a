"""Run folders: unique default names, one run at a time, no silent reuse.

* `default_run_dir(...)` creates `runs/<curriculum>-<agent>-seed<s>-<time>` with an
  exclusive `mkdir`, adding `-2`, `-3`, ... when two runs start in the same second.
* `RunFolder.open(path, mode)` takes an exclusive lock (`.lock`, released by the OS
  when the process dies, so `kill -9` never leaves a stale lock) and checks the folder
  suits the mode: `new` refuses a folder that holds a run, `resume` needs one,
  `overwrite` deletes the run's files first, except in a self-play run's folder (a
  best response the self-play run snapshots and resumes): only its own jobs start those
  over (`selfplay_job=True`).
"""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path
from typing import Literal

from swarm_marl.files import describe_os_error

try:  # POSIX advisory locks; elsewhere runs are not locked
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]

RUN_FILES = ("config.yaml", "metrics.csv", "checkpoint.pt", "policy.pt", "reward_curve.png")
RUN_GLOBS = ("replay-*.pt", ".*.tmp*")
RUN_FOLDERS = ("episodes", "tensorboard")
LOCK_NAME = ".lock"
SELFPLAY_STATE = "selfplay_state.json"  # `swarm_marl.selfplay.loop.STATE_FILE` (a layer up)

Mode = Literal["new", "resume", "overwrite"]


class RunFolderError(RuntimeError):
    """A run folder that cannot be used as asked; the message says what to do instead."""


def default_run_dir(curriculum: str, agent: str, seed: int, root: str | Path = "runs") -> Path:
    """Create and return a fresh, unique run folder under `root`."""
    root = Path(root)
    stem = f"{curriculum}-{agent}-seed{seed}-{time.strftime('%Y%m%d-%H%M%S')}"
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunFolderError(describe_os_error(root, exc)) from None
    for attempt in range(1, 1000):
        path = root / (stem if attempt == 1 else f"{stem}-{attempt}")
        try:
            path.mkdir()
        except FileExistsError:
            continue
        except OSError as exc:
            raise RunFolderError(describe_os_error(path, exc)) from None
        return path
    raise RunFolderError(f"no free run folder name under {root} for {stem}")


def selfplay_root(path: Path) -> Path | None:
    """The self-play run folder `path` lies in (itself or a parent holding
    `selfplay_state.json`), or None."""
    resolved = path.resolve()
    for folder in (resolved, *resolved.parents):
        if (folder / SELFPLAY_STATE).is_file():
            return folder
    return None


def holds_a_run(path: Path) -> bool:
    """True when `path` has files a training run writes."""
    return any((path / name).exists() for name in (*RUN_FILES, *RUN_FOLDERS))


class RunFolder:
    """An open, locked run folder; `close()` (or the end of a `with`) releases it."""

    def __init__(self, path: Path, handle) -> None:
        self.path = path
        self._handle = handle

    @classmethod
    def open(cls, path: str | Path, mode: Mode = "new", *, selfplay_job: bool = False) -> RunFolder:
        """Lock `path` and check it suits `mode`; `selfplay_job`: the caller is the
        self-play run the folder belongs to, which may start its own runs over."""
        path = Path(path)
        if path.exists() and not path.is_dir():
            raise RunFolderError(f"run folder {path} is a file, not a folder")
        if mode == "resume" and not (path / "checkpoint.pt").is_file():
            raise RunFolderError(f"cannot resume {path}: it holds no checkpoint.pt")
        try:
            path.mkdir(parents=True, exist_ok=True)
            handle = open(path / LOCK_NAME, "a+")  # noqa: SIM115  (held for the run)
        except OSError as exc:
            raise RunFolderError(describe_os_error(path / LOCK_NAME, exc)) from None
        folder = cls(path, handle)
        try:
            folder._lock()
            if mode == "new" and holds_a_run(path):
                raise RunFolderError(
                    f"run folder {path} already holds a run; continue it with "
                    f"`swarm-marl train --resume {path}`, or start it over with --overwrite"
                )
            if mode == "overwrite":
                root = None if selfplay_job else selfplay_root(path)
                if root is not None and holds_a_run(path):
                    raise RunFolderError(
                        f"run folder {path} belongs to the self-play run {root} "
                        f"({SELFPLAY_STATE}); --overwrite would replace its run: train "
                        f"into another --run-dir, or continue the self-play with "
                        f"`swarm-marl selfplay --resume {root}`"
                    )
                folder._clear()
        except BaseException:
            folder.close()
            raise
        return folder

    def _lock(self) -> None:
        if fcntl is None:
            return
        try:
            fcntl.flock(self._handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._handle.seek(0)
            owner = self._handle.read().strip() or "unknown"
            raise RunFolderError(
                f"run folder {self.path} is in use by another run (pid {owner}); "
                "wait for it to finish or choose another --run-dir"
            ) from None
        self._handle.seek(0)
        self._handle.truncate()
        self._handle.write(str(os.getpid()))
        self._handle.flush()

    def _clear(self) -> None:
        """Delete the files of the run held here (nothing else in the folder)."""
        for name in RUN_FILES:
            (self.path / name).unlink(missing_ok=True)
        for pattern in RUN_GLOBS:
            for stale in self.path.glob(pattern):
                stale.unlink(missing_ok=True)
        for name in RUN_FOLDERS:
            shutil.rmtree(self.path / name, ignore_errors=True)

    def close(self) -> None:
        if self._handle is not None:
            self._handle.close()  # closing releases the lock
            self._handle = None

    def __enter__(self) -> RunFolder:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


__all__ = ["RunFolder", "RunFolderError", "default_run_dir", "holds_a_run", "selfplay_root"]
