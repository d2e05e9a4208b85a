"""Swarm statistics against scikit-learn: `benchmark_stats` (GMM fit and k-means)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from swarm_marl.stats import fit_gmm, fit_gmm_sklearn, kmeans, kmeans_sklearn
from swarm_marl.stats.numba_backend import fit_gmm_numba, kmeans_numba


def random_blob_swarms(count: int, points: int = 100, seed: int = 0) -> torch.Tensor:
    """(count, points, 2) float64 swarms, each drawn from 1-3 random anisotropic blobs."""
    gen = np.random.default_rng(seed)
    swarms = []
    for _ in range(count):
        blobs = gen.integers(1, 4)
        sizes = gen.multinomial(points, np.ones(blobs) / blobs)
        parts = [
            gen.normal(size=(n, 2)) @ gen.normal(0, 0.15, (2, 2)) + gen.uniform(-1, 1, 2)
            for n in sizes
        ]
        swarms.append(np.concatenate(parts))
    return torch.tensor(np.stack(swarms))


@dataclass
class StatsBenchRow:
    """One statistic at one batch size: seconds per batch for torch and scikit-learn.

    scikit-learn is timed single-threaded (its fastest setting on 100-point swarms, and
    what the reference backend uses) and with its default threads.
    """

    name: str
    num_envs: int
    torch_seconds: float
    sklearn_seconds: float  # the per-environment loop, extrapolated from `sklearn_measured`
    sklearn_measured: int
    sklearn_default_seconds: float  # the same loop with scikit-learn's default threads
    numba_seconds: float = math.nan

    @property
    def speedup(self) -> float:
        """numba against single-threaded scikit-learn."""
        return self.sklearn_seconds / self.numba_seconds

    @property
    def torch_speedup(self) -> float:
        return self.sklearn_seconds / self.torch_seconds


def _best_time(call: Callable[[], Any], repeats: int) -> float:
    """Fastest of `repeats` timed calls after one warm-up (least disturbed by the machine)."""
    call()
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - start)
    return best


_STATISTICS = {  # name: (torch, scikit-learn, numba function, keyword arguments)
    "fit_gmm": (fit_gmm, fit_gmm_sklearn, fit_gmm_numba, {}),
    "kmeans": (kmeans, kmeans_sklearn, kmeans_numba, {"k": 3}),
}


def _single_swarm_rows(points: int, swarms: int = 32) -> list[StatsBenchRow]:
    """B = 1 rows: mean seconds per fit over `swarms` different swarms, one at a time."""
    singles = list(random_blob_swarms(swarms, points, seed=1).float().split(1))
    rows = []
    for name, (ours, reference, compiled, kwargs) in _STATISTICS.items():
        torch_seconds = _best_time(lambda f=ours, kw=kwargs: [f(x, **kw) for x in singles], 3)
        numba_seconds = _best_time(lambda f=compiled, kw=kwargs: [f(x, **kw) for x in singles], 3)
        sklearn_seconds = [
            _best_time(
                lambda f=reference, kw=kwargs, one=one: [
                    f(x, **kw, single_thread=one) for x in singles
                ],
                3,
            )
            / swarms
            for one in (True, False)
        ]
        rows.append(
            StatsBenchRow(
                name,
                1,
                torch_seconds / swarms,
                sklearn_seconds[0],
                1,
                sklearn_seconds[1],
                numba_seconds / swarms,
            )
        )
    return rows


def benchmark_stats(
    sizes: Sequence[int] = (1, 1024), points: int = 100, sklearn_envs: int = 64
) -> list[StatsBenchRow]:
    """`fit_gmm` (3 components) and `kmeans` (k = 3) against scikit-learn on the same swarms.

    B = 1 is averaged over 32 different swarms fitted one at a time. For larger B the
    scikit-learn loop is timed on the first `sklearn_envs` swarms and scaled to B (it is
    a plain loop, so its cost is linear in B).
    """
    rows = []
    for num_envs in sizes:
        if num_envs == 1:  # one swarm at a time, averaged over many different swarms
            rows += _single_swarm_rows(points)
            continue
        data = random_blob_swarms(num_envs, points, seed=num_envs).float()
        measured = min(num_envs, sklearn_envs)
        subset = data[:measured]
        for name, (ours, reference, compiled, kwargs) in _STATISTICS.items():
            torch_seconds = _best_time(lambda f=ours, kw=kwargs, d=data: f(d, **kw), 3)
            numba_seconds = _best_time(lambda f=compiled, kw=kwargs, d=data: f(d, **kw), 3)
            sklearn_seconds = [
                _best_time(
                    lambda f=reference, kw=kwargs, s=subset, one=one: f(s, **kw, single_thread=one),
                    1,
                )
                * num_envs
                / measured
                for one in (True, False)
            ]
            rows.append(
                StatsBenchRow(
                    name,
                    num_envs,
                    torch_seconds,
                    sklearn_seconds[0],
                    measured,
                    sklearn_seconds[1],
                    numba_seconds,
                )
            )
    return rows
