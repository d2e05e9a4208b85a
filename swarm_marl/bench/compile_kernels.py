"""Compile every numba kernel once, into the on-disk cache (`compile_kernels`).

numba compiles a kernel on its first call in each process that finds no cached copy, so
processes started together on an empty cache (collector workers, Ray actors) each compile
the same kernels. `swarm-marl compile` fills the cache ahead, e.g. in an image build.

It plays a few decision steps on the numba backend with every path the engine takes:
serial and parallel batches, the fused step and the phases one by one, the attackers
with compiled steering, and the meta-solvers' compiled loops.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from swarm_marl.engine import SwarmEngagement
from swarm_marl.kernels.parallel import PARALLEL_FROM
from swarm_marl.selfplay.solvers import alpharank, prd
from swarm_marl.sides.baselines import RandomCommander
from swarm_marl.stats import fit_gmm_numba, kmeans_numba

KERNEL_PACKAGES = ("kernels", "selfplay")
"""The package folders whose `__pycache__` holds the cached kernels."""


@dataclass(frozen=True)
class CompileReport:
    seconds: float
    cached_before: int
    cached_after: int
    """Cached kernel builds (numba's `.nbc` files) before and after."""


def cached_kernels(root: Path | None = None) -> int:
    """How many kernel builds numba has cached: beside the package's sources, or under
    `NUMBA_CACHE_DIR` when that is set."""
    if root is None and os.environ.get("NUMBA_CACHE_DIR"):
        return sum(1 for _ in Path(os.environ["NUMBA_CACHE_DIR"]).rglob("*.nbc"))
    root = root or Path(__file__).resolve().parents[1]
    return sum(len(list((root / name / "__pycache__").glob("*.nbc"))) for name in KERNEL_PACKAGES)


def _play(num_envs: int, adversary: str, commander: str | None, fused: bool) -> None:
    """A few steps and a reset of one engine on the numba backend."""
    engine = SwarmEngagement(
        "paper_s1",
        num_envs=num_envs,
        seed=0,
        backend="numba",
        adversary=adversary,
        commander=commander or "external",
    )
    engine.use_fused_step = engine.use_fused_step and fused
    random = RandomCommander(0)
    for _ in range(3):
        engine.step(None if commander else random(engine))
    engine.reset(seed=1)


def _fit(num_envs: int, dtype: torch.dtype) -> None:
    """The mixture and k-means kernels on their own (`swarm_marl.stats`, both dtypes)."""
    points = torch.rand(num_envs, 16, 2, generator=torch.Generator().manual_seed(0)).to(dtype)
    kmeans_numba(points, 3)
    fit_gmm_numba(points, n_components=3)


def compile_kernels() -> CompileReport:
    """Run every numba kernel once (a cached kernel only loads); what it took."""
    before, start = cached_kernels(), time.perf_counter()
    for num_envs in (1, PARALLEL_FROM):
        for adversary in ("scripted:direct", "scripted:spread", "scripted:zigzag"):
            for fused in (True, False):
                _play(num_envs, adversary, None, fused)
        _play(num_envs, "scripted:direct", "scripted:heuristic", fused=False)
        for dtype in (torch.float32, torch.float64):
            _fit(num_envs, dtype)
    payoff = np.array([[0.0, 1.0, -1.0], [-1.0, 0.0, 1.0], [1.0, -1.0, 0.0]])
    alpharank(payoff)
    prd(payoff)
    return CompileReport(time.perf_counter() - start, before, cached_kernels())


__all__ = ["CompileReport", "cached_kernels", "compile_kernels"]
