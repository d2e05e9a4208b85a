"""One local Ray instance (2 CPUs, no dashboard) shared by every Ray test of the session,
started as `cluster.connect` starts one (workers at niceness 0: at Ray's default of 15 they
starve beside any other job on the machine, and the tests then failed under load).

Before Ray starts, this process fills numba's cache with the kernels the workers step
with: on an empty cache each worker would otherwise compile them at the same time."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def ray_instance():
    ray = pytest.importorskip("ray")
    from swarm_marl.bench.compile_kernels import compile_kernels
    from swarm_marl.cluster import RayConfig, connect

    compile_kernels()  # every path: serial and parallel batches, the meta-solvers

    started = connect(RayConfig(num_cpus=2))
    yield ray
    if started:
        ray.shutdown()


def pytest_collection_modifyitems(items):
    """Under pytest-xdist (`--dist loadgroup`), every Ray test runs on one worker, which
    starts the one Ray instance (two instances would share the same two cores)."""
    here = Path(__file__).parent
    for item in items:
        if here in Path(item.path).parents:
            item.add_marker(pytest.mark.xdist_group("ray"))
