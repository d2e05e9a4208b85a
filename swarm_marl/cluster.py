"""Ray: joining a cluster or starting a local instance, and stopping what was started.

Ray is an optional extra (`pip install "swarm-marl[ray]"`); nothing here imports it until
a Ray option is used, and then `require_ray` names the extra if it is missing.

* `connect(config)` joins `config.address` (`auto`, `host:port`, `ray://host:port`) or
  starts a local instance with `config.num_cpus` CPUs; `ray_runtime(config)` does the same
  for a `with` block and stops a local instance it started at the end. The Ray collector
  (`collector.backend=ray`, `swarm_marl.train.builders.make_collector`) and the self-play
  job map (`swarm_marl.selfplay.ray_jobs.RayJobMap`) both use `connect`.
* `use_threads(count)` runs torch and numba on a Ray worker's reserved CPUs.
"""

from __future__ import annotations

import contextlib
import os
import socket
from collections.abc import Iterator
from typing import Annotated

import numba
import torch
from pydantic import Field

from swarm_marl.config.loading import ConfigError
from swarm_marl.config.schema import PositiveInt, Section

RAY_EXTRA = 'pip install "swarm-marl[ray]"'
PROBE_SECONDS = 5.0
"""How long `connect` waits for a given address to answer before it gives up."""


class RayConfig(Section):
    """Where Ray runs (`collector.backend=ray`; self-play and tournaments with `executor: ray`)."""

    address: str | None = None
    """`auto` (the cluster this machine joined with `ray start`), `host:port` of a head node or
    `ray://host:port` (Ray Client); None: start a local Ray instance for the run and stop it at
    the end."""
    num_cpus: PositiveInt | None = None
    """CPUs of a local instance (None: the machine's cores); a cluster brings its own."""
    worker_niceness: Annotated[int, Field(ge=0, le=19)] = 0
    """Niceness of a local instance's workers. Ray's own default, 15, makes them yield to
    every other process on the machine: beside one other job, two collector workers took
    over 10 minutes to start. A cluster keeps its own (`RAY_worker_niceness=0 ray start`)."""


def require_ray(what: str):
    """The `ray` module, or a ConfigError naming the extra that installs it."""
    try:
        import ray  # the optional `ray` extra: imported only when a Ray option is used
    except ImportError:
        raise ConfigError(
            f"{what} needs Ray, an optional extra: {RAY_EXTRA} "
            "(in a source checkout: pip install -c constraints.txt -e '.[ray]')"
        ) from None
    return ray


def _probe(address: str) -> None:
    """Fail fast, with the address in the message, when nothing listens there (`ray.init`
    would retry for minutes)."""
    target = address.removeprefix("ray://")
    host, sep, port = target.rpartition(":")
    if not sep or not port.isdigit():
        raise ConfigError(
            f"ray.address={address!r}: expected 'auto', 'host:port' or 'ray://host:port'"
        )
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=PROBE_SECONDS):
            pass
    except OSError as exc:
        raise ConfigError(
            f"ray.address={address!r}: no Ray cluster answers there ({exc.strerror or exc}); "
            "start one with `ray start --head` on that machine, or leave ray.address unset "
            "to run a local Ray instance"
        ) from None


def connect(config: RayConfig, what: str = "ray") -> bool:
    """Join the cluster of `config.address`, or start a local Ray instance.

    Returns True when this call started Ray (a local instance that the caller may shut
    down); False when Ray was already running in this process (it is used as it is) or a
    cluster was joined. An address where nothing listens is a ConfigError at once.
    """
    ray = require_ray(what)
    address = config.address
    if address not in (None, "auto"):
        _probe(address)
    if ray.is_initialized():  # e.g. a driver that called ray.init itself: use that
        return False
    try:
        if address is None:
            ray.init(
                address="local",  # a new instance, even where `ray start` left a cluster
                num_cpus=config.num_cpus or os.cpu_count(),
                include_dashboard=False,
                log_to_driver=False,
                _system_config={"worker_niceness": config.worker_niceness},
            )
            return True
        ray.init(address=address, log_to_driver=False)
    except ConnectionError as exc:
        raise ConfigError(f"ray.address={address!r}: {exc}") from None
    return False


@contextlib.contextmanager
def ray_runtime(config: RayConfig, what: str = "ray") -> Iterator[None]:
    """Ray for the duration of a `with` block; a local instance started here stops at the end."""
    started = connect(config, what)
    try:
        yield
    finally:
        if started:
            require_ray(what).shutdown()


def use_threads(count: int) -> None:
    """Run torch (and numba's parallel kernels) on `count` threads in this process.

    Ray sets OMP_NUM_THREADS for a task's CPUs, but a worker process may have started
    torch before that; two 1-CPU tasks with two threads each on two cores ran payoff
    jobs about 3x slower than with one thread each (measured, docs/scaling.md).
    """
    torch.set_num_threads(count)
    numba.set_num_threads(min(count, numba.config.NUMBA_NUM_THREADS))


__all__ = [
    "PROBE_SECONDS",
    "RAY_EXTRA",
    "RayConfig",
    "connect",
    "ray_runtime",
    "require_ray",
    "use_threads",
]
