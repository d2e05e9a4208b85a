"""Self-play jobs as Ray tasks: `RayJobMap` runs a batch of independent `Job`s on a cluster.

`RayJobMap(config)` is a self-play job map: it takes a batch of independent `Job`s,
submits each as a Ray task with the resources of its kind, and yields `(job, output)`
in completion order. Nothing needs a shared file system: the driver packs the files a
job reads (policy files, pool folders, a run folder to resume) into the task, the task
runs the job in a temporary folder on its worker and returns the files it wrote, and
the driver writes them into the run folder. A task whose worker dies (process or node)
is retried by Ray up to `max_retries` times; the driver receives one result per job, so
a result is recorded once. Joining or starting Ray is `swarm_marl.cluster`'s.

What crosses the network per job (measured in `docs/scaling.md`): a payoff job sends its
policy files (467 KiB for `td3_small`, 2.9 MiB for the paper network; once per batch
through the object store) and returns one JSON entry (233 bytes); a best response sends
the opponent pool (its `*.pt` files) and, when resuming or warm-starting, the checkpoint
and replay file, and returns its whole run folder (policy, checkpoint, replay file,
metrics, plots).
"""

from __future__ import annotations

import hashlib
import json
import math
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swarm_marl.cluster import connect, require_ray, use_threads
from swarm_marl.files import atomic_write_bytes
from swarm_marl.selfplay import jobs
from swarm_marl.selfplay.config import JobsRayConfig
from swarm_marl.selfplay.jobs import Job, write_mixture
from swarm_marl.selfplay.lock import LOCK_FILE

STAGE = "@@swarm_marl_stage@@"
"""Placeholder for the task's temporary folder in a staged job (replaced on the worker)."""
OUTPUT = "out"
"""Where a staged job writes its output, under the task's folder."""
TEXT_SUFFIXES = (".yaml", ".yml", ".json", ".csv", ".txt")
WorkerHook = Callable[[Job], None]


# ---------------------------------------------------------------------------- staging
@dataclass
class StagedJob:
    """A job rewritten to run in a fresh folder, with the files it reads packed in.

    `job` is `Job.to_dict()` with driver paths replaced by `STAGE/...`; `files` maps paths
    relative to the stage folder to their bytes; `origins` maps staged paths back to
    the driver's (text outputs such as `config.yaml` are rewritten with them).
    """

    job: dict[str, Any]
    files: dict[str, Any] = field(default_factory=dict)
    """Bytes, or a Ray object reference to them (files shared by many tasks)."""
    origins: dict[str, str] = field(default_factory=dict)

    @property
    def input_bytes(self) -> int:
        return sum(len(data) for data in self.files.values() if isinstance(data, bytes))


class _Stager:
    """Collects the files a job reads and gives each driver path its staged name."""

    def __init__(self) -> None:
        self.files: dict[str, bytes] = {}
        self.places: dict[Path, str] = {}
        self.origins: dict[str, str] = {}

    def _slot(self) -> str:
        return f"in-{len(self.places):03d}"

    def file(self, path: str | Path) -> str:
        source = Path(path).resolve()
        if source not in self.places:
            relative = f"{self._slot()}/{source.name}"
            self.files[relative] = source.read_bytes()
            self.places[source] = relative
            self.origins[f"{STAGE}/{relative}"] = str(path)
        return f"{STAGE}/{self.places[source]}"

    def folder(self, path: str | Path, patterns: Sequence[str]) -> str:
        source = Path(path).resolve()
        if source not in self.places:
            slot = self._slot()
            for pattern in patterns:
                for item in sorted(source.glob(pattern)):
                    if item.is_file() and item.name != LOCK_FILE:
                        self.files[f"{slot}/{item.relative_to(source).as_posix()}"] = (
                            item.read_bytes()
                        )
            self.places[source] = slot
            self.origins[f"{STAGE}/{slot}"] = str(path)
        return f"{STAGE}/{self.places[source]}"

    def spec(self, spec: str | None) -> str | None:
        """A driver spec whose files travel with the job."""
        if spec is None:
            return None
        kind, _, target = spec.partition(":")
        if kind == "policy":
            path = Path(target)
            return f"policy:{self.file(path / 'policy.pt' if path.is_dir() else path)}"
        if kind == "pool":
            return f"pool:{self.folder(target, ['*.pt', 'mixture.json'])}"
        return spec  # external, scripted:<name>

    def scenario(self, name: str) -> str:
        """A scenario given as a file path travels; a bare name resolves on the worker."""
        looks_like_path = "/" in name or name.endswith((".yaml", ".yml"))
        return self.file(name) if looks_like_path and Path(name).is_file() else name


def _stage_run_config(stager: _Stager, run_config: dict[str, Any]) -> dict[str, Any]:
    config = {**run_config, "opponent": stager.spec(run_config.get("opponent"))}
    curriculum = dict(config["curriculum"])
    stages = []
    for stage in curriculum["stages"]:
        renamed = {name: stager.scenario(name) for name in stage["scenarios"]}
        stages.append(
            {
                **stage,
                "scenarios": {renamed[n]: w for n, w in stage["scenarios"].items()},
                "overrides": {renamed[n]: o for n, o in stage.get("overrides", {}).items()},
            }
        )
    curriculum["stages"] = stages
    config["curriculum"] = curriculum
    return config


def stage_job(job: Job) -> StagedJob:
    """Pack `job`'s inputs and point its paths into the task's folder (see `StagedJob`)."""
    stager = _Stager()
    inputs = dict(job.inputs)
    output = Path(job.output)
    staged_output = f"{STAGE}/{OUTPUT}"
    if job.kind == "payoff":
        inputs["commander_spec"] = stager.spec(inputs["commander_spec"])
        inputs["adversary_spec"] = stager.spec(inputs["adversary_spec"])
        inputs["scenario"] = stager.scenario(inputs["scenario"])
        staged_output = f"{STAGE}/{OUTPUT}/{output.name}"
    elif job.kind in ("best_response", "train"):
        if job.kind == "best_response":
            inputs["pool_folder"] = stager.folder(inputs["pool_folder"], ["*.pt"])
        inputs["run_config"] = _stage_run_config(stager, inputs["run_config"])
        if inputs.get("init_from"):
            inputs["init_from"] = stager.folder(
                inputs["init_from"], ["checkpoint.pt", "replay-*.pt"]
            )
        if output.is_dir():  # an interrupted run continues where it stopped
            for item in sorted(output.rglob("*")):
                if item.is_file() and item.name != LOCK_FILE:
                    relative = item.relative_to(output).as_posix()
                    stager.files[f"{OUTPUT}/{relative}"] = item.read_bytes()
    else:
        raise ValueError(f"unknown job kind {job.kind!r}")
    stager.origins[staged_output] = str(output)
    return StagedJob(
        {**job.to_dict(), "inputs": inputs, "output": staged_output}, stager.files, stager.origins
    )


def _safe_relative(name: str) -> Path:
    relative = Path(name)
    if relative.is_absolute() or ".." in relative.parts or not relative.parts:
        raise ValueError(f"staged file {name!r} escapes its folder")
    return relative


def _replace_paths(text: str, root: str, origins: Mapping[str, str]) -> str:
    for staged in sorted(origins, key=len, reverse=True):
        text = text.replace(staged.replace(STAGE, root), origins[staged])
    return text


def run_staged(staged: StagedJob, hook: WorkerHook | None = None) -> dict[str, bytes]:
    """Run a staged job in a temporary folder here; returns its output files by
    relative path (one entry named after the file for a payoff job)."""
    with tempfile.TemporaryDirectory(prefix="swarm-marl-job-") as folder:
        root = Path(folder).resolve()
        for name, data in staged.files.items():
            if not isinstance(data, bytes):  # shared through the object store
                data = require_ray("a staged job").get(data)
            target = root / _safe_relative(name)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        (root / OUTPUT).mkdir(exist_ok=True)
        job = Job.from_dict(json.loads(json.dumps(staged.job).replace(STAGE, str(root))))
        if hook is not None:
            hook(job)
        output = Path(jobs.run_job(job))  # looked up at call time: tests may wrap it
        base = output.parent if output.is_file() else output
        files = [output] if output.is_file() else sorted(output.rglob("*"))
        result = {}
        for item in files:
            if not item.is_file() or item.name == ".lock":
                continue
            data = item.read_bytes()
            if item.suffix in TEXT_SUFFIXES:  # name the driver's paths, not the task's
                data = _replace_paths(data.decode(), str(root), staged.origins).encode()
            result[item.relative_to(base).as_posix()] = data
        return result


def unpack_output(job: Job, files: Mapping[str, bytes]) -> Path:
    """Write a task's output files into the driver's run folder; returns `job.output`.

    A folder output is mirrored: files the task no longer has (e.g. an older replay
    file) are removed, so the folder is exactly what the task left.
    """
    output = Path(job.output)
    if job.kind == "payoff":
        (data,) = files.values()
        atomic_write_bytes(output, data)
        return output
    if job.kind == "best_response":  # as the local executor leaves it: the weights it met
        write_mixture(job.inputs["pool_folder"], job.inputs["mixture"])
    output.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        target = output / _safe_relative(name)
        target.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(target, data)
    for item in sorted(output.rglob("*")):
        relative = item.relative_to(output).as_posix()
        if item.is_file() and item.name != LOCK_FILE and relative not in files:
            item.unlink()
    return output


def run_job_staged_here(job: Job, hook: WorkerHook | None = None) -> Path:
    """Stage, run and unpack `job` in this process (what a Ray task does, without Ray)."""
    return unpack_output(job, run_staged(stage_job(job), hook))


# ---------------------------------------------------------------------------- Ray tasks
def _task(staged: StagedJob, hook: WorkerHook | None, threads: int) -> dict[str, bytes]:
    use_threads(threads)
    return run_staged(staged, hook)


@dataclass
class TransferLog:
    """Bytes the driver sent to (new object-store entries and inline files) and received
    from the tasks of one job map, per job name."""

    sent: dict[str, int] = field(default_factory=dict)
    received: dict[str, int] = field(default_factory=dict)


class RayJobMap:
    """Run batches of independent self-play jobs as Ray tasks (a `JobMap`, see
    `swarm_marl.selfplay.loop.run_selfplay`).

    Each job reserves `best_response_cpus` or `payoff_cpus` CPUs; a task whose worker
    dies is retried up to `max_retries` times. An input file of `SHARED_BYTES` or more
    (a policy file, a checkpoint) goes into Ray's object store once per batch and
    content, so a tournament sends each policy to each node once, not once per task.
    `worker_hook(job)` runs in the task before the job (instrumentation and failure
    tests).
    """

    SHARED_BYTES = 4096

    def __init__(self, config: JobsRayConfig, worker_hook: WorkerHook | None = None) -> None:
        self.config = config
        self.worker_hook = worker_hook
        self.transfers = TransferLog()
        self._remote = None
        self._shared: dict[bytes, Any] = {}  # sha256 of a file -> its object reference

    def _share(self, staged: StagedJob) -> int:
        """Put large input files into the object store (once each); returns the bytes
        this job adds to what the driver sends."""
        ray = require_ray("executor: ray")
        added = 0
        for name, data in staged.files.items():
            if len(data) < self.SHARED_BYTES:
                added += len(data)
                continue
            digest = hashlib.sha256(data).digest()
            if digest not in self._shared:
                self._shared[digest] = ray.put(data)
                added += len(data)
            staged.files[name] = self._shared[digest]
        return added

    def _submit(self, job: Job):
        ray = require_ray("executor: ray")
        if self._remote is None:
            self._remote = ray.remote(_task)
        cpus = self.config.payoff_cpus if job.kind == "payoff" else self.config.best_response_cpus
        staged = stage_job(job)
        self.transfers.sent[job.name] = self._share(staged)
        return self._remote.options(
            num_cpus=cpus,
            max_retries=self.config.max_retries,
            retry_exceptions=False,  # a job's own error repeats; only lost workers retry
            name=job.name,
        ).remote(staged, self.worker_hook, max(1, math.floor(cpus)))

    def __call__(self, pending: Sequence[Job]) -> Iterator[tuple[Job, Path]]:
        ray = require_ray("executor: ray")
        connect(self.config, "executor: ray")
        refs = {self._submit(job): job for job in pending}
        try:
            while refs:
                (ready,), _ = ray.wait(list(refs), num_returns=1)
                job = refs.pop(ready)
                try:
                    files = ray.get(ready)
                except ray.exceptions.RayTaskError as exc:
                    raise exc.as_instanceof_cause() from None
                except ray.exceptions.RayError as exc:
                    raise RuntimeError(
                        f"job {job.name} failed after {self.config.max_retries} retries: "
                        f"{str(exc).splitlines()[0]}"
                    ) from None
                self.transfers.received[job.name] = sum(len(d) for d in files.values())
                yield job, unpack_output(job, files)
        finally:
            for ref in refs:  # interrupted or failed: stop what is still running
                ray.cancel(ref, force=True)
            self._shared.clear()  # the object store may free this batch's inputs


__all__ = [
    "OUTPUT",
    "STAGE",
    "TEXT_SUFFIXES",
    "RayJobMap",
    "StagedJob",
    "TransferLog",
    "WorkerHook",
    "run_job_staged_here",
    "run_staged",
    "stage_job",
    "unpack_output",
]
