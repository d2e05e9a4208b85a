"""scikit-learn backend with the same interface as the torch one (the reference).

Loops over environments with `sklearn.mixture.GaussianMixture` and
`sklearn.cluster.KMeans`, then applies the same degenerate-swarm encoding and canonical
component order as the torch backend, so the two are interchangeable.

scikit-learn runs single-threaded here by default (`single_thread=True`): on swarms of
~100 points its default OpenMP/BLAS threading costs more than it gains (measured on
2 cores: GaussianMixture 8.2 ms per fit with default threads, 2.8 ms with one).
"""

from __future__ import annotations

import warnings
from contextlib import AbstractContextManager, nullcontext
from functools import cache

import numpy as np
import torch
from sklearn.cluster import KMeans
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture
from threadpoolctl import ThreadpoolController

from swarm_marl.core.rng import BatchRandom
from swarm_marl.stats.clustering import KMeansResult, as_cluster_counts, as_point_mask
from swarm_marl.stats.gmm import GaussianMixtureFit, canonical_fit


@cache
def _thread_controller() -> ThreadpoolController:
    """The process's OpenMP/BLAS pools, inspected once (a fresh inspection costs ~0.3 ms)."""
    return ThreadpoolController()


def _threads(single_thread: bool) -> AbstractContextManager:
    """Limit the native thread pools to one thread for the duration, or leave them."""
    return _thread_controller().limit(limits=1) if single_thread else nullcontext()


def _seeds(num_envs: int, rng: BatchRandom | None, seed: int) -> list[int]:
    """One integer seed per environment for scikit-learn's random_state."""
    if rng is None:
        rng = BatchRandom(num_envs)
        rng.seed(seed)
    return (rng.bits((1,))[:, 0] & 0x7FFFFFFF).tolist()


def fit_gmm_sklearn(
    points: torch.Tensor,
    mask: torch.Tensor | None = None,
    n_components: int = 3,
    *,
    tol: float = 0.01,
    max_iter: int = 100,
    reg_covar: float = 1e-6,
    init: GaussianMixtureFit | None = None,
    init_responsibilities: torch.Tensor | None = None,
    rng: BatchRandom | None = None,
    seed: int = 0,
    single_thread: bool = True,
) -> GaussianMixtureFit:
    """`fit_gmm` computed with scikit-learn, one environment at a time.

    No warm start: `init` and `init_responsibilities` are accepted for the common
    interface and ignored (every fit starts from seeded k-means++).
    """
    mask = as_point_mask(points, mask)
    num_envs = points.shape[0]
    data = points.detach().cpu().double().numpy()
    alive_np = mask.cpu().numpy()
    weights = np.zeros((num_envs, n_components))
    means = np.zeros((num_envs, n_components, 2))
    cov = np.tile(np.eye(2) * reg_covar, (num_envs, n_components, 1, 1))
    enabled = np.zeros((num_envs, n_components), dtype=bool)
    mean_ll = np.zeros(num_envs)
    converged = np.ones(num_envs, dtype=bool)
    n_iter = 0
    with _threads(single_thread):
        for env, random_state in enumerate(_seeds(num_envs, rng, seed)):
            x = data[env][alive_np[env]]
            k = min(n_components, len(x))
            if k == 0:
                continue
            if len(x) == 1:  # scikit-learn needs two samples; the fit is the point itself
                weights[env, 0], means[env, 0] = 1.0, x[0]
                enabled[env, 0] = True
                mean_ll[env] = -np.log(2 * np.pi) - np.log(reg_covar)  # log N(x | x, reg·I)
                continue
            model = GaussianMixture(
                k,
                covariance_type="full",
                tol=tol,
                max_iter=max_iter,
                reg_covar=reg_covar,
                random_state=random_state,
            )
            with warnings.catch_warnings():  # duplicate points: fewer distinct clusters is fine
                warnings.simplefilter("ignore", ConvergenceWarning)
                model.fit(x)
            weights[env, :k], means[env, :k], cov[env, :k] = (
                model.weights_,
                model.means_,
                model.covariances_,
            )
            enabled[env, :k] = True
            mean_ll[env] = model.score(x)
            converged[env] = model.converged_
            n_iter = max(n_iter, model.n_iter_)
    as_t = lambda a: torch.as_tensor(a, dtype=points.dtype, device=points.device)  # noqa: E731
    alive = mask.to(points.dtype)
    return canonical_fit(
        points,
        alive,
        alive.sum(1),
        as_t(weights),
        as_t(means),
        as_t(cov),
        torch.as_tensor(enabled, device=points.device),
        reg_covar,
        as_t(mean_ll),
        n_iter,
        torch.as_tensor(converged, device=points.device),
    )


def kmeans_sklearn(
    points: torch.Tensor,
    k: int | torch.Tensor,
    mask: torch.Tensor | None = None,
    *,
    init: torch.Tensor | None = None,
    warm: torch.Tensor | None = None,
    tol: float = 0.01,
    max_iter: int = 100,
    rng: BatchRandom | None = None,
    seed: int = 0,
    single_thread: bool = True,
) -> KMeansResult:
    """`kmeans` computed with scikit-learn, one environment at a time."""
    mask = as_point_mask(points, mask)
    num_envs, num_points, dim = points.shape
    ks_tensor, k_max = as_cluster_counts(k, num_envs, points.device)
    ks = ks_tensor.tolist()
    data = points.detach().cpu().double().numpy()
    alive_np = mask.cpu().numpy()
    labels = np.zeros((num_envs, num_points), dtype=np.int64)
    centroids = np.zeros((num_envs, k_max, dim))
    inertia = np.zeros(num_envs)
    n_iter = 0
    with _threads(single_thread):
        for env, random_state in enumerate(_seeds(num_envs, rng, seed)):
            x = data[env][alive_np[env]]
            k_env = min(ks[env], len(x))
            if k_env == 0:
                continue
            use_init = init is not None and (warm is None or bool(warm[env]))
            start = init[env, :k_env].detach().cpu().double().numpy() if use_init else "k-means++"
            model = KMeans(
                k_env, init=start, n_init=1, tol=tol, max_iter=max_iter, random_state=random_state
            )
            with warnings.catch_warnings():  # duplicate points: fewer distinct clusters is fine
                warnings.simplefilter("ignore", ConvergenceWarning)
                model.fit(x)
            labels[env, alive_np[env]] = model.labels_
            centroids[env, :k_env] = model.cluster_centers_
            centroids[env, k_env:] = model.cluster_centers_[0]
            inertia[env] = model.inertia_
            n_iter = max(n_iter, model.n_iter_)
    as_t = lambda a: torch.as_tensor(a, device=points.device)  # noqa: E731
    return KMeansResult(
        labels=as_t(labels),
        centroids=as_t(centroids).to(points.dtype),
        inertia=as_t(inertia).to(points.dtype),
        n_iter=n_iter,
    )
