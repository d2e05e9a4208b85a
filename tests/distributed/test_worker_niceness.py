"""Ray workers of a local instance run at the niceness of `ray.worker_niceness` (0), not
Ray's 15, at which they starve beside any other job on the machine."""

from __future__ import annotations

import os

import pytest

from swarm_marl.cluster import RayConfig

pytestmark = pytest.mark.slow  # a local Ray instance

pytest.importorskip("ray")


def test_local_workers_run_at_the_configured_niceness(ray_instance):
    @ray_instance.remote
    class Probe:
        def niceness(self) -> int:
            return os.nice(0)

    assert ray_instance.get(Probe.remote().niceness.remote()) == 0


@pytest.mark.parametrize("value", [-1, 20])
def test_a_niceness_outside_0_to_19_is_refused(value):
    with pytest.raises(ValueError, match="worker_niceness"):
        RayConfig(worker_niceness=value)
