"""Self-play jobs: independent units of work (paths, seeds and config in; files out).

Three kinds:

* `best_response`: train one role for a frame budget against a pool folder whose
  `mixture.json` the job writes first; output: the run folder (`policy.pt`, checkpoint,
  metrics). A run folder that already holds a checkpoint is resumed
  (`train(resume=True)`), so an interrupted job continues where it stopped.
* `payoff`: play `episodes` episodes of one commander against one adversary in one
  batched engine (environments 0..N-1 of `seed`, frozen policies acting
  deterministically) and write the `PayoffEntry` as JSON.
* `train`: one training run (a `RunConfig` dump) into its run folder, resumed when the
  folder holds a checkpoint (e.g. one seed of a multi-seed experiment).

A job is a frozen, JSON-serialisable dataclass; `run_job` is the local executor (an
`Executor`: one job in, its output path out). A `JobMap` takes a batch of independent
jobs and yields `(job, output)` as each completes: `swarm_marl.selfplay.ray_jobs.RayJobMap`
runs the same `Job`s as Ray tasks elsewhere and hands back the same files; the self-play
loop does not change.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from rich.console import Console

from swarm_marl import train as training  # `training.train` at call time: tests may wrap it
from swarm_marl.config.loading import validate_config
from swarm_marl.engine import SwarmEngagement
from swarm_marl.evaluation import play_episodes
from swarm_marl.files import atomic_write_text
from swarm_marl.selfplay.payoff import PayoffEntry
from swarm_marl.sides.policies import POOL_WEIGHTS_FILE
from swarm_marl.train.checkpoint import load_checkpoint
from swarm_marl.train.config import RunConfig
from swarm_marl.train.run_folder import RunFolder

JobKind = Literal["best_response", "payoff", "train"]
JOB_KINDS = ("best_response", "payoff", "train")


class JobInterrupted(Exception):  # noqa: N818  (a stop request, not a failure)
    """A job stopped by SIGINT/SIGTERM after saving what it had; resume to continue."""

    def __init__(self, job: Job, exit_code: int) -> None:
        super().__init__(f"job {job.name} interrupted")
        self.job = job
        self.exit_code = exit_code


@dataclass(frozen=True)
class Job:
    """One unit of self-play work; `inputs` and `output` are plain JSON data."""

    kind: JobKind
    name: str
    """Unique within a run (`g001/br-commander`, `payoff/commander/g001|scripted:direct`)."""
    inputs: dict[str, Any] = field(default_factory=dict)
    output: str = ""
    """The file (payoff) or folder (best response) the job writes."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Job:
        return cls(**data)


Executor = Callable[[Job], Path]
"""Runs one job and returns its output path (`run_job` runs it here)."""
JobMap = Callable[[Sequence[Job]], Iterable[tuple[Job, Path]]]
"""Runs a batch of independent jobs, yielding `(job, output)` as each completes."""


def best_response_job(
    name: str,
    *,
    run_config: dict[str, Any],
    run_dir: str | Path,
    pool_folder: str | Path,
    mixture: dict[str, float],
    init_from: str | None = None,
    parent: str | None = None,
    seed: int | None = None,
) -> Job:
    """Train `run_config` (a `RunConfig` dump whose opponent is `pool:<pool_folder>`).

    `init_from`: a run folder to continue (warm start); `parent` and `seed` are recorded
    for the snapshot's metadata.
    """
    return Job(
        "best_response",
        name,
        {
            "run_config": run_config,
            "pool_folder": str(pool_folder),
            "mixture": dict(mixture),
            "init_from": init_from,
            "parent": parent,
            "seed": seed,
        },
        str(run_dir),
    )


def payoff_job(
    name: str,
    *,
    commander: str,
    adversary: str,
    commander_spec: str,
    adversary_spec: str,
    scenario: str,
    overrides: list[str],
    episodes: int,
    seed: int,
    output: str | Path,
) -> Job:
    """Evaluate `commander_spec` against `adversary_spec`; names label the payoff entry."""
    return Job(
        "payoff",
        name,
        {
            "commander": commander,
            "adversary": adversary,
            "commander_spec": commander_spec,
            "adversary_spec": adversary_spec,
            "scenario": scenario,
            "overrides": list(overrides),
            "episodes": int(episodes),
            "seed": int(seed),
        },
        str(output),
    )


def train_job(name: str, *, run_config: dict[str, Any], run_dir: str | Path) -> Job:
    """Train `run_config` (a `RunConfig` dump) into `run_dir`."""
    return Job("train", name, {"run_config": run_config}, str(run_dir))


def run_job(job: Job, console: Console | None = None) -> Path:
    """Run `job` here and return its output path (the local executor)."""
    if job.kind == "best_response":
        return _run_best_response(job, console or Console(quiet=True))
    if job.kind == "payoff":
        return _run_payoff(job)
    if job.kind == "train":
        return _run_training(job, console or Console(quiet=True))
    raise ValueError(f"unknown job kind {job.kind!r}; allowed: {', '.join(JOB_KINDS)}")


def write_mixture(pool_folder: str | Path, mixture: dict[str, float]) -> Path:
    """`<pool_folder>/mixture.json` = {"members": mixture} (the pool driver's weights)."""
    folder = Path(pool_folder)
    folder.mkdir(parents=True, exist_ok=True)
    text = json.dumps({"members": mixture}, indent=2, sort_keys=True) + "\n"
    return atomic_write_text(folder / POOL_WEIGHTS_FILE, text)


def _run_best_response(job: Job, console: Console) -> Path:
    inputs = job.inputs
    run_dir = Path(job.output)
    write_mixture(inputs["pool_folder"], inputs["mixture"])
    config = validate_config(RunConfig, inputs["run_config"], job.name)
    resume = (run_dir / "checkpoint.pt").is_file()
    if not resume and inputs.get("init_from"):
        # Warm start (br_init: latest): continue the parent's training state here, with
        # the budget counted on top of the parent's frames.
        parent = Path(inputs["init_from"])
        run_dir.mkdir(parents=True, exist_ok=True)
        payload = load_checkpoint(parent / "checkpoint.pt")
        replay = payload.get("replay_file")
        if replay and (parent / replay).is_file():
            shutil.copyfile(parent / replay, run_dir / replay)
        shutil.copyfile(parent / "checkpoint.pt", run_dir / "checkpoint.pt")
        resume = True
    result = _train_here(config, run_dir, resume, console)
    if result.interrupted:
        raise JobInterrupted(job, result.exit_code or 130)
    return run_dir


def _run_training(job: Job, console: Console) -> Path:
    run_dir = Path(job.output)
    config = validate_config(RunConfig, job.inputs["run_config"], job.name)
    resume = (run_dir / "checkpoint.pt").is_file()
    result = _train_here(config, run_dir, resume, console)
    if result.interrupted:
        raise JobInterrupted(job, result.exit_code or 130)
    return run_dir


def _train_here(config: RunConfig, run_dir: Path, resume: bool, console: Console):
    """Train into a job's folder; a fresh job starts the folder over (a run folder refuses
    --overwrite inside a self-play run to everyone else)."""
    if not resume:
        RunFolder.open(run_dir, "overwrite", selfplay_job=True).close()
    return training.train(config, run_dir, resume=resume, console=console)


def _run_payoff(job: Job) -> Path:
    inputs = job.inputs
    engine = SwarmEngagement(
        inputs["scenario"],
        num_envs=inputs["episodes"],
        seed=inputs["seed"],
        overrides=inputs["overrides"],
        commander=inputs["commander_spec"],
        adversary=inputs["adversary_spec"],
    )
    figures = play_episodes(engine)
    attackers = figures.num_attackers
    returns = figures.returns.double().numpy()
    entry = PayoffEntry.from_episodes(
        inputs["commander"],
        inputs["adversary"],
        returns,
        (figures.eliminated / attackers).double().numpy(),
        (figures.leaked / attackers).double().numpy(),
    )
    return write_entry(job.output, entry, returns=returns.tolist())


def write_entry(
    path: str | Path, entry: PayoffEntry, returns: Sequence[float] | None = None
) -> Path:
    """A payoff job's output: the entry's fields, and with `returns` the episode returns
    in environment order (what the bootstrap intervals of the meta-game resample)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data: dict[str, Any] = asdict(entry)
    if returns is not None:
        data["returns"] = [float(value) for value in returns]
    return atomic_write_text(path, json.dumps(data, indent=2) + "\n")


def _read_job_file(path: str | Path) -> dict[str, Any]:
    data = json.loads(Path(path).read_text())
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a payoff job file holds a JSON object")
    return data


def read_entry(path: str | Path) -> PayoffEntry:
    """The `PayoffEntry` of a payoff job's output."""
    return PayoffEntry.from_dict(_read_job_file(path))


def read_returns(path: str | Path) -> np.ndarray | None:
    """The episode returns a payoff job's output recorded (None: written without them)."""
    returns = _read_job_file(path).get("returns")
    if returns is None:
        return None
    values = np.asarray(returns, dtype=np.float64)
    if values.ndim != 1 or not values.size or not np.all(np.isfinite(values)):
        raise ValueError(f"{path}: `returns` must be a non-empty list of finite numbers")
    return values


__all__ = [
    "JOB_KINDS",
    "Executor",
    "Job",
    "JobInterrupted",
    "JobMap",
    "best_response_job",
    "payoff_job",
    "read_entry",
    "read_returns",
    "run_job",
    "train_job",
    "write_entry",
    "write_mixture",
]
