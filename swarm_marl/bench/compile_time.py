"""Numba kernel compile time: a fresh process to its first steps (`benchmark_compile`)."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile

_FIRST_STEP = """
import time
start = time.perf_counter()
from swarm_marl.engine import SwarmEngagement
from swarm_marl.sides.baselines import RandomCommander
for num_envs in (1, 64):  # the serial and the parallel kernels
    engine = SwarmEngagement({scenario!r}, num_envs=num_envs, seed=0, backend="numba")
    engine.observe()
    engine.step(RandomCommander(0)(engine))
print(time.perf_counter() - start)
"""


def benchmark_compile(scenario: str = "paper_s1") -> dict[str, float]:
    """Seconds from a fresh process's start to its first numba steps (B = 1 and 64).

    `cold`: with an empty kernel cache (every kernel compiles); `cached`: a second
    process reading the cache the first one wrote (what every later run pays).
    """
    code = _FIRST_STEP.format(scenario=scenario)
    times = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label in ("cold", "cached"):
            done = subprocess.run(
                [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
            )
            times[label] = float(done.stdout.strip().splitlines()[-1])
    return times
