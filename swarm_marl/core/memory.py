"""Memory estimate of one decision step, checked before an engine allocates its tensors.

Peak resident memory of building an engine and running one decision step (torch, CPU,
float32), measured with `resource.getrusage` over a range of sizes, is modelled as

    bytes ≈ 64 MiB + B·(Nc + Na)·(130 + 24·(K+1)) + B·Nc·Na·(16 + K²)

with B environments, Nc controlled and Na adversary units, K substeps per decision step.
The unit term is the states, trajectories `(B, N, K+1)`, controls, clustering and
mixture fits; the pair term is the contact search while the swarms are engaged: the
dense `(B, Na, Nc)` distance pass, the candidate pairs it keeps, and the closest-approach
pass over the `(P, K)` candidates that pass close (its share grows with K, as longer
decision steps bring more pairs close). Measured at K = 10: 380-405 B per unit with the
swarms apart; 64-72 B per pair with them intermixed (150 m spreads), so the model is
conservative there. Swarms packed within the impact distance of each other can need up
to about 60 B per pair and substep; the estimate does not cover that extreme.

The limit is `SWARM_MARL_MEMORY_LIMIT_GB` (gigabytes, `off` to disable) or, by default,
75% of the machine's memory (its cgroup limit if lower) on the CPU and 90% of the
device's memory on CUDA.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from swarm_marl.config import ConfigError, ScenarioConfig

FIXED_BYTES = 64 * 2**20  # interpreter-side buffers, allocator slack
BYTES_PER_UNIT = 130  # per environment and unit: state, controls, fits, masks
BYTES_PER_UNIT_SUBSTEP = 24  # per environment, unit and substep boundary: trajectories
BYTES_PER_PAIR = 16  # per environment and unit pair: the dense distance pass
BYTES_PER_PAIR_SUBSTEP_SQUARED = 1  # × K²: candidate and closest-approach passes

MEMORY_LIMIT_ENV = "SWARM_MARL_MEMORY_LIMIT_GB"
CPU_MEMORY_FRACTION = 0.75
CUDA_MEMORY_FRACTION = 0.9
_GB = 1e9


def estimate_step_bytes(
    num_envs: int,
    num_commander_units: int,
    num_adversary_units: int,
    substeps: int,
    dense_pairs: bool = True,
) -> int:
    """Estimated peak bytes of an engine of this size through one decision step.

    `dense_pairs=False` for the numba backend: its contact search keeps only the pairs
    that pass close (a sort-and-sweep, no (B, Na, Nc) pass), so the pair term goes.
    """
    units = num_envs * (num_commander_units + num_adversary_units)
    pairs = num_envs * num_commander_units * num_adversary_units if dense_pairs else 0
    per_unit = BYTES_PER_UNIT + BYTES_PER_UNIT_SUBSTEP * (substeps + 1)
    per_pair = BYTES_PER_PAIR + BYTES_PER_PAIR_SUBSTEP_SQUARED * substeps**2
    return FIXED_BYTES + units * per_unit + pairs * per_pair


def _machine_bytes() -> int | None:
    """Physical memory, or the cgroup's memory limit when lower; None if unknown."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):
        return None
    for limit_file in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            text = Path(limit_file).read_text().strip()
        except OSError:
            continue
        if text.isdigit():
            total = min(total, int(text))
    return total


def memory_limit_bytes(device: torch.device | str = "cpu") -> int | None:
    """The limit an engine on `device` is held to, in bytes; None means no limit."""
    text = os.environ.get(MEMORY_LIMIT_ENV, "").strip()
    if text:
        if text.lower() in ("off", "none"):
            return None
        try:
            limit = float(text)
        except ValueError:
            limit = float("nan")
        if not limit > 0 or limit == float("inf"):
            raise ConfigError(
                f"{MEMORY_LIMIT_ENV}={text!r}: expected a positive number of gigabytes or 'off'"
            )
        return int(limit * _GB)
    device = torch.device(device)
    if device.type == "cuda" and torch.cuda.is_available():
        total = torch.cuda.get_device_properties(device).total_memory
        return int(CUDA_MEMORY_FRACTION * total)
    if device.type == "cpu":
        total = _machine_bytes()
        return None if total is None else int(CPU_MEMORY_FRACTION * total)
    return None


def check_memory(
    config: ScenarioConfig,
    num_envs: int,
    device: torch.device | str,
    dense_pairs: bool = True,
) -> None:
    """Raise ConfigError when an engine of this size would need more than the limit.

    `dense_pairs`: whether the backend's contact search has a dense pair pass (torch).
    """
    limit = memory_limit_bytes(device)
    if limit is None:
        return
    need = estimate_step_bytes(
        num_envs,
        config.commander.num_units,
        config.adversary.num_units,
        config.dynamics.substeps,
        dense_pairs,
    )
    if need > limit:
        raise ConfigError(
            f"{config.name}: num_envs={num_envs} with {config.commander.num_units} controlled "
            f"vs {config.adversary.num_units} adversary units ({config.dynamics.substeps} "
            f"substeps) needs about {need / _GB:.1f} GB, over the limit of {limit / _GB:.1f} GB "
            f"on {torch.device(device)}; use fewer environments or units, or set "
            f"{MEMORY_LIMIT_ENV} (gigabytes, or 'off')"
        )


__all__ = [
    "MEMORY_LIMIT_ENV",
    "check_memory",
    "estimate_step_bytes",
    "memory_limit_bytes",
]
