"""A self-play run's state on disk: what it completed (`selfplay_state.json`) and its header.

Every completed job (best response, payoff entry) and step (snapshot, meta-game) is
recorded in `selfplay_state.json` before the next starts, under its name and with the job
as planned (run-folder paths written `<run>`, so a moved folder still resumes). Resuming
replays the plan and skips what is recorded; a recorded job that differs from the one the
config plans now is an error.
"""

from __future__ import annotations

import json
import platform
from importlib import metadata
from pathlib import Path
from typing import Any

import yaml

from swarm_marl.config.loading import ConfigError
from swarm_marl.files import atomic_write_text
from swarm_marl.selfplay.config import SelfPlayConfig
from swarm_marl.selfplay.jobs import Job

STATE_FILE = "selfplay_state.json"
STATE_FORMAT = "swarm_marl.selfplay_state.v1"


def check_resume(run_dir: str | Path, *, resume: bool) -> None:
    """`resume` needs a state file in `run_dir`, a fresh run needs none (before any write)."""
    holds_a_run = (Path(run_dir).resolve() / STATE_FILE).is_file()
    if resume and not holds_a_run:
        raise ConfigError(f"cannot resume {run_dir}: it holds no {STATE_FILE}")
    if not resume and holds_a_run:
        raise ConfigError(
            f"{run_dir} already holds a self-play run; continue it with "
            f"`swarm-marl selfplay --resume {run_dir}`"
        )


class RunStateError(ConfigError):
    """A `selfplay_state.json` that cannot be used; the message names the file."""


_DAMAGED = (
    "it is only ever replaced whole, so it was edited or damaged: restore it from a "
    "backup, or start the run again in a new folder"
)


def read_state(path: Path) -> dict[str, Any]:
    """The state file at `path`, checked: a JSON object of this format whose `completed`
    is an object (anything else is a `RunStateError` naming the file)."""
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError:
        raise RunStateError(
            f"{path}: not a self-play state file (not UTF-8 text); {_DAMAGED}"
        ) from None
    except json.JSONDecodeError as exc:
        raise RunStateError(
            f"{path}: not a self-play state file (invalid JSON at line {exc.lineno}, column "
            f"{exc.colno}: {exc.msg}); {_DAMAGED}"
        ) from None
    if not isinstance(data, dict) or data.get("format") != STATE_FORMAT:
        raise RunStateError(f"{path}: not a self-play state file (no format {STATE_FORMAT!r})")
    if not isinstance(data.get("completed"), dict):
        raise RunStateError(
            f"{path}: not a self-play state file (`completed` is not an object); {_DAMAGED}"
        )
    return data


class RunState:
    """The completed jobs and steps of the run in `root`, saved after each record."""

    def __init__(self, root: Path, *, resume: bool) -> None:
        self.root = root
        self.path = root / STATE_FILE
        self.data: dict[str, Any] = (
            read_state(self.path) if resume else {"format": STATE_FORMAT, "completed": {}}
        )

    def save(self) -> None:
        atomic_write_text(self.path, json.dumps(self.data, indent=1) + "\n")

    def key(self, data: Any) -> str:
        """A job's identity, independent of where the run folder lies."""
        return json.dumps(data, sort_keys=True).replace(str(self.root), "<run>")

    def done(self, name: str) -> bool:
        return name in self.data["completed"]

    def record(self, name: str, record: Any) -> None:
        self.data["completed"][name] = json.loads(self.key(record))
        self.save()

    def recorded(self, job: Job) -> bool:
        """Whether `job` is complete (and recorded exactly as planned now)."""
        recorded = self.data["completed"].get(job.name)
        if recorded is not None and recorded != json.loads(self.key(job.to_dict())):
            raise ConfigError(
                f"{self.path}: completed job {job.name} differs from the one this "
                "config plans; resume with the run's own config.yaml"
            )
        return recorded is not None


def package_versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for package in ("torch", "torchrl", "tensordict", "numpy", "swarm_marl"):
        try:
            versions[package] = metadata.version(package.replace("_", "-"))
        except metadata.PackageNotFoundError:
            versions[package] = "unknown"
    return versions


def write_header(root: Path, config: SelfPlayConfig) -> None:
    """`config.yaml` (the resolved config) and `versions.json`, rewritten at each start."""
    atomic_write_text(root / "config.yaml", yaml.safe_dump(config.model_dump(), sort_keys=False))
    atomic_write_text(root / "versions.json", json.dumps(package_versions(), indent=2) + "\n")


__all__ = [
    "STATE_FILE",
    "STATE_FORMAT",
    "RunState",
    "RunStateError",
    "check_resume",
    "package_versions",
    "read_state",
    "write_header",
]
