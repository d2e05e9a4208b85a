"""Deprecated path of `swarm_marl.cluster` (joining / starting Ray) and
`swarm_marl.selfplay.ray_jobs` (self-play jobs as Ray tasks); removed in 0.3.0."""

import warnings

from swarm_marl._deprecated import REMOVED_IN
from swarm_marl.cluster import (
    PROBE_SECONDS,
    RAY_EXTRA,
    connect,
    ray_runtime,
    require_ray,
    use_threads,
)
from swarm_marl.selfplay.ray_jobs import (
    OUTPUT,
    STAGE,
    TEXT_SUFFIXES,
    RayJobMap,
    StagedJob,
    TransferLog,
    WorkerHook,
    run_job_staged_here,
    run_staged,
    stage_job,
    unpack_output,
)

warnings.warn(
    f"swarm_marl.distributed moved to swarm_marl.cluster (Ray) and "
    f"swarm_marl.selfplay.ray_jobs (RayJobMap); the old path is removed in swarm_marl "
    f"{REMOVED_IN}",
    DeprecationWarning,
    stacklevel=2,
)

__all__ = [
    "OUTPUT",
    "PROBE_SECONDS",
    "RAY_EXTRA",
    "STAGE",
    "TEXT_SUFFIXES",
    "RayJobMap",
    "StagedJob",
    "TransferLog",
    "WorkerHook",
    "connect",
    "ray_runtime",
    "require_ray",
    "run_job_staged_here",
    "run_staged",
    "stage_job",
    "unpack_output",
    "use_threads",
]
