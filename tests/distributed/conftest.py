"""One local Ray instance (2 CPUs, no dashboard) shared by every Ray test of the session,
started as `cluster.connect` starts one (workers at niceness 0: at Ray's default of 15 they
starve beside any other job on the machine, and the tests then failed under load)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def ray_instance():
    ray = pytest.importorskip("ray")
    from swarm_marl.cluster import RayConfig, connect

    started = connect(RayConfig(num_cpus=2))
    yield ray
    if started:
        ray.shutdown()
