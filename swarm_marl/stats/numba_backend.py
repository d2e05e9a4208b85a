"""numba backend: `fit_gmm` and `kmeans` on CPU through the kernels of `swarm_marl.kernels.stats`.

Same signatures, results and random-stream use as the torch functions (`mixture.fit_gmm`,
`clustering.kmeans`): k-means++ picks are torch's (float32 race on the same hashes and
stream draws), Lloyd and EM run in float64 (results differ from torch's float32 by
rounding), and the streams of cold-started environments advance by one draw, as there.

Tensors may live on any device: they are computed on CPU and returned on the points'
device. float32 and float64 points are computed in their dtype (others as float32).
Batches of at least `kernels.parallel.PARALLEL_FROM` environments run in parallel
(numba threads over environments).
"""

from __future__ import annotations

import functools

import numpy as np
import torch

from swarm_marl.core.rng import BatchRandom, RandomSubset, check_seed, derive_keys
from swarm_marl.kernels import stats as kernels
from swarm_marl.kernels.parallel import runs_parallel
from swarm_marl.stats.clustering import KMeansResult, as_cluster_counts, as_point_mask
from swarm_marl.stats.gmm import GaussianMixtureFit


def _compute_dtype(points: torch.Tensor) -> torch.dtype:
    return points.dtype if points.dtype in (torch.float32, torch.float64) else torch.float32


def _host(tensor: torch.Tensor, dtype: torch.dtype) -> np.ndarray:
    """A C-contiguous CPU numpy view (a copy only where needed) of `tensor` as `dtype`."""
    if tensor.requires_grad:
        tensor = tensor.detach()
    if tensor.dtype != dtype or tensor.device.type != "cpu" or not tensor.is_contiguous():
        tensor = tensor.to("cpu", dtype).contiguous()
    return tensor.numpy()


def _alive(points: torch.Tensor, mask: torch.Tensor | None) -> np.ndarray:
    """(B, N) bool numpy mask (all alive if None), checked as `as_point_mask` does."""
    if mask is None:
        return np.ones(points.shape[:2], dtype=np.bool_)
    return _host(as_point_mask(points, mask), torch.bool)


def _result(array: np.ndarray, like: torch.Tensor, dtype: torch.dtype | None = None):
    """A kernel output as a tensor on `like`'s device, in `dtype` (default: its own)."""
    tensor = torch.from_numpy(array)
    dtype = tensor.dtype if dtype is None else dtype
    if like.device.type != "cpu" or tensor.dtype != dtype:
        tensor = tensor.to(like.device, dtype)
    return tensor


@functools.lru_cache(maxsize=64)
def _seed_keys(seed: int, num_envs: int) -> np.ndarray:
    """The keys of `BatchRandom(num_envs, seed=seed)`, computed once per seed (copy to use)."""
    return derive_keys(seed, torch.arange(num_envs)).numpy()


def _draw_state(
    rng: BatchRandom | RandomSubset | None, num_envs: int, seed: int, cold: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(B,) keys and counters of the streams for the kernels, read before the draw.

    The streams of the `cold` (B,) environments then advance by one draw, what torch's
    k-means++ does with `rng.uniform((k_max,))`; without `rng`, a fresh
    `BatchRandom(B, seed=seed)` is used (and dropped), as torch does.
    """
    if not cold.any():
        zeros = np.zeros(num_envs, np.int64)
        return zeros, zeros
    if rng is None:
        return _seed_keys(check_seed(seed), num_envs).copy(), np.zeros(num_envs, np.int64)
    base, ids = (rng.rng, rng.env_ids) if isinstance(rng, RandomSubset) else (rng, None)
    if ids is None:
        keys, counters = _host(base.keys, torch.int64), _host(base.counters, torch.int64).copy()
    else:
        keys, counters = _host(base.keys[ids], torch.int64), _host(base.counters[ids], torch.int64)
    if cold.all():
        if ids is None:
            base.counters += 1
        else:
            base.counters[ids] += 1
    else:
        cold_ids = torch.from_numpy(np.flatnonzero(cold))
        base.counters[cold_ids if ids is None else ids[cold_ids]] += 1
    return keys, counters


def kmeans_numba(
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
) -> KMeansResult:
    """`swarm_marl.stats.kmeans` computed by the numba kernels (same arguments and result)."""
    if points.dim() != 3:
        raise ValueError(f"points must be (B, N, D), got shape {tuple(points.shape)}")
    num_envs, num_points, dim = points.shape
    alive = _alive(points, mask)
    if isinstance(k, int):
        if k < 1:
            raise ValueError(f"k must be >= 1, got {k}")
        ks, k_max = np.full(num_envs, k, np.int64), k
    else:
        ks_tensor, k_max = as_cluster_counts(k, num_envs, torch.device("cpu"))
        ks = ks_tensor.numpy()
    if init is not None and init.shape != (num_envs, k_max, dim):
        raise ValueError(f"init must have shape {(num_envs, k_max, dim)}, got {tuple(init.shape)}")
    dtype = _compute_dtype(points)
    points_np = _host(points, dtype)
    if init is None:
        warm_rows = np.zeros(num_envs, np.bool_)
        init_np = np.empty((num_envs, k_max, dim), points_np.dtype)  # not read
    else:
        warm_rows = np.ones(num_envs, np.bool_) if warm is None else _host(warm, torch.bool)
        init_np = _host(init, dtype)
    keys, counters = _draw_state(rng, num_envs, seed, ~warm_rows)

    labels = np.empty((num_envs, num_points), np.int64)
    centroids = np.empty((num_envs, k_max, dim), points_np.dtype)
    inertia = np.empty(num_envs, points_np.dtype)
    n_iter_env = np.empty(num_envs, np.int64)
    n_iter = kernels.kmeans(
        points_np,
        ks,
        alive,
        init_np,
        warm_rows,
        keys,
        counters,
        tol,
        max_iter,
        labels,
        centroids,
        inertia,
        n_iter_env,
        runs_parallel(num_envs),
    )
    return KMeansResult(
        labels=_result(labels, points),
        centroids=_result(centroids, points, points.dtype),
        inertia=_result(inertia, points, points.dtype),
        n_iter=n_iter if num_envs else min(1, max_iter),  # torch counts a pass over no env
    )


def _packed_parameters(
    init: GaussianMixtureFit | tuple[torch.Tensor, torch.Tensor, torch.Tensor],
) -> np.ndarray:
    """(B, K, 6) float64 `[w, μx, μy, σxx, σxy, σyy]` of a previous fit (`gmm._pack`)."""
    weights, means, cov = (
        (init.weights, init.means, init.covariances)
        if isinstance(init, GaussianMixtureFit)
        else init
    )
    flat = cov.flatten(-2)
    packed = torch.cat([weights[..., None], means, flat[..., :2], flat[..., 3:]], dim=-1)
    return _host(packed, torch.float64)


def fit_gmm_numba(
    points: torch.Tensor,
    mask: torch.Tensor | None = None,
    n_components: int = 3,
    *,
    tol: float = 0.01,
    max_iter: int = 100,
    reg_covar: float = 1e-6,
    init: GaussianMixtureFit | tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None = None,
    init_responsibilities: torch.Tensor | None = None,
    rng: BatchRandom | None = None,
    seed: int = 0,
    warm: torch.Tensor | None = None,
    warm_max_iter: int | None = None,
) -> GaussianMixtureFit:
    """`swarm_marl.stats.fit_gmm` computed by the numba kernels (same arguments and result).

    Two extras mix warm and cold starts in one call: `warm` (B,) bool uses
    `init_responsibilities` / `init` only where True and a seeded cold start elsewhere
    (only those streams are drawn from, as `kmeans`'s `warm`); `warm_max_iter` is the EM
    iteration limit of the warm rows (default `max_iter`).
    """
    if points.dim() != 3 or points.shape[-1] != 2:
        raise ValueError(f"points must be (B, N, 2), got shape {tuple(points.shape)}")
    if n_components < 1:
        raise ValueError(f"n_components must be >= 1, got {n_components}")
    alive = _alive(points, mask)
    num_envs, num_points, _ = points.shape
    shape = (num_envs, num_points, n_components)
    dtype = _compute_dtype(points)
    points_np = _host(points, dtype)
    resp = np.empty(shape, points_np.dtype)
    init_resp = resp  # read only by START_RESPONSIBILITIES rows
    init_params = np.empty((num_envs, n_components, 6))  # read only by START_PARAMETERS rows
    if init_responsibilities is not None:
        if init_responsibilities.shape != shape:
            raise ValueError(
                f"init_responsibilities must have shape {shape}, "
                f"got {tuple(init_responsibilities.shape)}"
            )
        mode = kernels.START_RESPONSIBILITIES
        init_resp = _host(init_responsibilities, dtype)
    elif init is not None:
        mode = kernels.START_PARAMETERS
        init_params = _packed_parameters(init)
    else:
        mode = kernels.START_COLD
    start = np.full(num_envs, mode, np.int64)
    if warm is not None:
        start[~_host(warm, torch.bool)] = kernels.START_COLD
    cold = start == kernels.START_COLD
    keys, counters = _draw_state(rng, num_envs, seed, cold)

    weights = np.empty((num_envs, n_components), points_np.dtype)
    means = np.empty((num_envs, n_components, 2), points_np.dtype)
    cov = np.empty((num_envs, n_components, 2, 2), points_np.dtype)
    mean_ll = np.empty(num_envs, points_np.dtype)
    converged = np.empty(num_envs, np.bool_)
    n_iter_env = np.empty(num_envs, np.int64)
    warm_limit = max_iter if warm_max_iter is None else warm_max_iter
    kernels.fit_gmm(
        points_np,
        alive,
        tol,
        max_iter,
        warm_limit,
        reg_covar,
        start,
        init_resp,
        init_params,
        keys,
        counters,
        weights,
        means,
        cov,
        mean_ll,
        converged,
        resp,
        n_iter_env,
        runs_parallel(num_envs),
    )
    # torch's count: its loop stops on the pass that finds every environment converged
    limits = np.where(cold, max_iter, warm_limit)
    n_iter = int(np.minimum(n_iter_env + 1, limits).max()) if num_envs else min(1, max_iter)
    return GaussianMixtureFit(
        weights=_result(weights, points, points.dtype),
        means=_result(means, points, points.dtype),
        covariances=_result(cov, points, points.dtype),
        mean_log_likelihood=_result(mean_ll, points, points.dtype),
        n_iter=n_iter,
        converged=_result(converged, points),
        responsibilities=_result(resp, points, points.dtype),
    )
