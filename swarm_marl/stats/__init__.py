"""Swarm statistics: batched GMM (observations) and k-means (groups): torch, numba, sklearn.

`fit_gmm(points, mask=None, n_components=3, ...)` and `kmeans(points, k, mask=None, ...)`
work on `(B, N, 2)` batches in torch; `fit_gmm_numba` / `kmeans_numba` compute the same
with compiled per-environment CPU kernels; `fit_gmm_sklearn` / `kmeans_sklearn` have the
same interface and are the reference. `get_backend("torch" | "numba" | "sklearn")` picks
a pair.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from swarm_marl.stats.clustering import KMeansResult, kmeans, kmeans_plus_plus
from swarm_marl.stats.gmm import GaussianMixtureFit, fit_gmm
from swarm_marl.stats.numba_backend import fit_gmm_numba, kmeans_numba
from swarm_marl.stats.reference import fit_gmm_sklearn, kmeans_sklearn


@dataclass(frozen=True)
class StatsBackend:
    name: str
    fit_gmm: Any
    kmeans: Any


BACKENDS = {
    "torch": StatsBackend("torch", fit_gmm, kmeans),
    "numba": StatsBackend("numba", fit_gmm_numba, kmeans_numba),
    "sklearn": StatsBackend("sklearn", fit_gmm_sklearn, kmeans_sklearn),
}


def get_backend(name: str) -> StatsBackend:
    """The statistics backend called `name`; unknown names list the available ones."""
    if name not in BACKENDS:
        raise ValueError(f"stats_backend: unknown {name!r}; available: {', '.join(BACKENDS)}")
    return BACKENDS[name]


__all__ = [
    "BACKENDS",
    "GaussianMixtureFit",
    "KMeansResult",
    "StatsBackend",
    "fit_gmm",
    "fit_gmm_numba",
    "fit_gmm_sklearn",
    "get_backend",
    "kmeans",
    "kmeans_numba",
    "kmeans_plus_plus",
    "kmeans_sklearn",
]
