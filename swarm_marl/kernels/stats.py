"""Numba kernels of the swarm statistics: seeded k-means (Lloyd) and the 2-D GMM (EM).

Twins of `swarm_marl.stats.clustering.kmeans` / `kmeans_plus_plus` / `point_uniforms`
and `swarm_marl.stats.gmm.fit_gmm` / `canonical_fit`, with the same semantics but
one environment at a time: each `*_env` function handles one environment's (N, D)
units, and `kmeans` / `fit_gmm` run it over a batch with a serial or a parallel
(`prange` over environments) driver. Numpy arrays in, preallocated `*_out` arrays
filled; all arrays C-contiguous. Points may be float32 or float64 (each dtype
compiles once; float32 is the engine's).

Precision: k-means++ works in the points' dtype (float32 distances, race and
logarithm), so its picks are torch's on generic data (only last-bit ties can differ:
libm's `logf` against torch's SLEEF). Lloyd and EM compute in float64; they differ
from torch's float32 by rounding only.

Randomness: k-means++ draws `uniform_at(key, counter, j)` for pick j, which is what
`BatchRandom.uniform((k_max,))` gives. The kernels are pure: the caller advances the
counter of every cold-started environment by 1 afterwards.

One module for both algorithms, over 500 lines: they share the rounding constants and
the helpers (k-means++ seeds EM's cold start) that hold them to torch's results bit for
bit, and splitting them would make those private names cross modules.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from swarm_marl.kernels.parallel import batch_driver
from swarm_marl.kernels.rng import uniform_at

START_COLD = 0
"""`fit_gmm` start: seeded k-means++, one Lloyd pass, then EM."""
START_RESPONSIBILITIES = 1
"""`fit_gmm` start: an M-step from `init_resp` (the previous step's responsibilities)."""
START_PARAMETERS = 2
"""`fit_gmm` start: EM from `init_params` (packed previous parameters)."""

_MASK = np.uint64(0xFFFFFFFF)
_GOLDEN = np.uint64(0x9E3779B9)
_POINT_MULT = np.uint64(0x85EBCA6B)
_S8 = np.uint64(8)
_INV_2_24 = np.float32(1.0 / (1 << 24))
_ONE32 = np.float32(1.0)
_U_FLOOR = np.float32(1e-12)  # torch's clamp_min(1e-12) on the race's float32 uniform
_INF32 = np.float32(np.inf)
_LOG_2PI = math.log(2.0 * math.pi)
_TINY64 = float(np.finfo(np.float64).tiny)
_TINY32 = float(np.finfo(np.float32).tiny)
# A point with no enabled component gets log-likelihood float32 lowest (torch's floor).
_LOWEST32 = float(np.finfo(np.float32).min)
# torch's E-step zeroes exp(log p - peak) at or below 2 exp(log(tiny32) + 0.5): no
# subnormal responsibilities, and exactly 0 for what float32 cannot hold anyway.
_EXP_CUT = math.log(2.0) + math.log(_TINY32) + 0.5
_SCALES_FLUSH = 1e200  # a product of E-step scales (<= K each) is logged beyond this
_ENABLED_MASS = 1e-6  # during EM a component with less responsibility mass is dropped
_PD_MARGIN = 1.0 - 1e-6  # |σxy| < margin·sqrt(σxx σyy): Σ positive definite under rounding

_OPTIONS = {"cache": True, "error_model": "numpy", "fastmath": False}


# --- k-means ------------------------------------------------------------------------


@njit(**_OPTIONS)
def point_uniforms(points: np.ndarray, out: np.ndarray) -> None:
    """`clustering.point_uniforms` of one environment's (N, D) points into (N,) float32 `out`.

    Hashes the float32 bits of each point's coordinates (int32 arithmetic of the torch
    version done on the low 32 bits, which is all it keeps).
    """
    num_points, dim = points.shape
    as_f32 = np.empty((num_points, dim), np.float32)
    for n in range(num_points):
        for d in range(dim):
            as_f32[n, d] = points[n, d]
    bits = as_f32.view(np.uint32)
    for n in range(num_points):
        acc = np.uint64(bits[n, 0])
        for d in range(1, dim):
            acc = (((acc * _GOLDEN) & _MASK) + np.uint64(bits[n, d])) & _MASK
        hashed = (acc * _POINT_MULT) & _MASK
        out[n] = np.float32(hashed >> _S8) * _INV_2_24


@njit(**_OPTIONS)
def _pick_by_weight(weights: np.ndarray, point_u: np.ndarray, offset: np.float32) -> int:
    """`clustering._pick_by_weight` for one environment: the least `-log(u) / w` wins.

    Weight-0 points never win unless all weights are 0 (then index 0, as argmin of inf).
    """
    best = _INF32
    best_index = 0
    for n in range(weights.shape[0]):
        weight = weights[n]
        if weight > 0:
            u = point_u[n] + offset
            if u >= _ONE32:
                u = u - _ONE32
            if u < _U_FLOOR:
                u = _U_FLOOR
            race = np.float32(-np.log(u) / weight)  # float32, as torch's in-place div_
            if race < best:
                best = race
                best_index = n
    return best_index


@njit(**_OPTIONS)
def _masked_sq_distances(x: np.ndarray, alive: np.ndarray, row: int, out: np.ndarray) -> None:
    """(N,) squared distances of `x`'s points to its point `row`, in x's dtype; 0 where dead."""
    num_points, dim = x.shape
    for n in range(num_points):
        if alive[n]:
            delta = x[n, 0] - x[row, 0]
            total = delta * delta
            for d in range(1, dim):
                delta = x[n, d] - x[row, d]
                total = total + delta * delta
            out[n] = total
        else:
            out[n] = 0


@njit(**_OPTIONS)
def kmeans_plus_plus(
    x: np.ndarray,
    alive: np.ndarray,
    point_u: np.ndarray,
    k: int,
    key: np.int64,
    counter: np.int64,
    seeds_out: np.ndarray,
) -> None:
    """`clustering.kmeans_plus_plus` for one environment: k seeds into (>= k, D) `seeds_out`.

    x (N, D) centred points (0 where dead); point_u (N,) `point_uniforms` of the
    uncentred points. First pick uniform over the alive points, then ∝ squared
    distance to the nearest seed (uniform over the alive ones if all are at 0).
    """
    num_points, dim = x.shape
    uniform_weights = np.empty(num_points, x.dtype)
    for n in range(num_points):
        uniform_weights[n] = 1 if alive[n] else 0
    closest = np.empty(num_points, x.dtype)
    distance = np.empty(num_points, x.dtype)
    pick = _pick_by_weight(uniform_weights, point_u, uniform_at(key, counter, 0))
    for d in range(dim):
        seeds_out[0, d] = x[pick, d]
    _masked_sq_distances(x, alive, pick, closest)
    for j in range(1, k):
        spread = False
        for n in range(num_points):
            if closest[n] > 0:
                spread = True
                break
        weights = closest if spread else uniform_weights
        pick = _pick_by_weight(weights, point_u, uniform_at(key, counter, j))
        for d in range(dim):
            seeds_out[j, d] = x[pick, d]
        if j + 1 < k:
            _masked_sq_distances(x, alive, pick, distance)
            for n in range(num_points):
                if distance[n] < closest[n]:
                    closest[n] = distance[n]


@njit(**_OPTIONS)
def _assign(
    x: np.ndarray,
    alive: np.ndarray,
    centroids: np.ndarray,
    k: int,
    labels: np.ndarray,
    closest: np.ndarray,
) -> float:
    """Nearest of the first k float64 centroids (ties to the lower index) for each alive
    point: labels (N,), squared distances (N,) (0 for dead points); returns their sum."""
    num_points, dim = x.shape
    # centroid by centroid over all points (loops that vectorise), each point keeping
    # the first strictly nearer one: the same labels and sums as point by point
    for n in range(num_points):
        closest[n] = np.inf
        labels[n] = 0
    for j in range(k):
        if dim == 2:
            cx, cy = centroids[j, 0], centroids[j, 1]
            for n in range(num_points):
                dx, dy = np.float64(x[n, 0]) - cx, np.float64(x[n, 1]) - cy
                total = dx * dx + dy * dy
                nearer = total < closest[n]
                closest[n] = total if nearer else closest[n]
                labels[n] = j if nearer else labels[n]
        else:
            for n in range(num_points):
                total = 0.0
                for d in range(dim):
                    delta = np.float64(x[n, d]) - centroids[j, d]
                    total += delta * delta
                if total < closest[n]:
                    closest[n] = total
                    labels[n] = j
    inertia = 0.0
    for n in range(num_points):
        if alive[n]:
            inertia += closest[n]
        else:
            labels[n] = 0
            closest[n] = 0.0
    return inertia


@njit(**_OPTIONS)
def _lloyd(
    x: np.ndarray,
    alive: np.ndarray,
    count: int,
    k: int,
    centroids: np.ndarray,
    tol_abs: float,
    max_iter: int,
    labels: np.ndarray,
    closest: np.ndarray,
) -> int:
    """Lloyd iterations on float64 `centroids` (in place) until the squared shift is at
    most `tol_abs`; returns the iterations run. The first empty cluster (when k <= alive
    count) moves to the alive point farthest from its centroid."""
    num_points, dim = x.shape
    sums = np.empty((k, dim))
    sizes = np.empty(k)
    relocatable = count >= k
    n_iter = 0
    for iteration in range(max_iter):
        n_iter = iteration + 1
        _assign(x, alive, centroids, k, labels, closest)
        sums[:] = 0.0
        sizes[:] = 0.0
        for n in range(num_points):
            if alive[n]:
                label = labels[n]
                sizes[label] += 1.0
                for d in range(dim):
                    sums[label, d] += x[n, d]
        shift = 0.0
        empty = -1
        for j in range(k):
            if sizes[j] > 0:
                for d in range(dim):
                    updated = sums[j, d] / sizes[j]
                    shift += (updated - centroids[j, d]) ** 2
                    centroids[j, d] = updated
            elif empty < 0:
                empty = j
        if relocatable and empty >= 0:
            far = 0
            farthest = -np.inf
            for n in range(num_points):
                if alive[n] and closest[n] > farthest:
                    farthest = closest[n]
                    far = n
            for d in range(dim):
                updated = np.float64(x[far, d])
                shift += (updated - centroids[empty, d]) ** 2
                centroids[empty, d] = updated
        if not shift > tol_abs:
            break
    return n_iter


@njit(**_OPTIONS)
def _centre_points(points: np.ndarray, alive: np.ndarray, centre: np.ndarray, x: np.ndarray) -> int:
    """Alive count; `centre` (D,) the alive mean (origin if none, in its own dtype) and
    x (N, D) the points minus it (0 where dead), in x's dtype."""
    num_points, dim = points.shape
    count = 0
    for n in range(num_points):
        if alive[n]:
            count += 1
    for d in range(dim):
        total = 0.0
        for n in range(num_points):
            if alive[n]:
                total += points[n, d]
        centre[d] = total / max(count, 1)
    for n in range(num_points):
        for d in range(dim):
            if alive[n]:
                x[n, d] = points[n, d] - centre[d]
            else:
                x[n, d] = 0
    return count


@njit(**_OPTIONS)
def _tolerance(x: np.ndarray, count: int, tol: float) -> float:
    """`tol` × the mean per-feature variance of the centred points (dead rows are 0)."""
    num_points, dim = x.shape
    total = 0.0
    for n in range(num_points):
        for d in range(dim):
            total += np.float64(x[n, d]) ** 2
    return tol * (total / max(count, 1)) / dim


@njit(**_OPTIONS)
def kmeans_env(
    points: np.ndarray,
    k: int,
    alive: np.ndarray,
    init: np.ndarray,
    warm: bool,
    key: np.int64,
    counter: np.int64,
    tol: float,
    max_iter: int,
    labels_out: np.ndarray,
    centroids_out: np.ndarray,
) -> tuple[int, float]:
    """`clustering.kmeans` for one environment; returns (Lloyd iterations, inertia).

    points (N, D); init (K_max, D) starting centroids, read only if `warm`, else
    seeded k-means++; labels_out (N,) int64; centroids_out (K_max, D), slots >= k
    repeat cluster 0. 1 <= k <= K_max.
    """
    num_points, dim = points.shape
    k_max = centroids_out.shape[0]
    centre = np.empty(dim, points.dtype)
    x = np.empty_like(points)
    count = _centre_points(points, alive, centre, x)
    centroids = np.empty((k_max, dim))
    if warm:
        for j in range(k):
            for d in range(dim):
                centroids[j, d] = init[j, d] - centre[d]  # in the points' dtype, as torch
    elif count == 0:  # torch seeds on the (zeroed) point 0; none may exist here
        centroids[:] = 0.0
    else:
        point_u = np.empty(num_points, np.float32)
        point_uniforms(points, point_u)
        kmeans_plus_plus(x, alive, point_u, k, key, counter, centroids)
    closest = np.empty(num_points)
    tol_abs = _tolerance(x, count, tol)
    n_iter = _lloyd(x, alive, count, k, centroids, tol_abs, max_iter, labels_out, closest)
    inertia = _assign(x, alive, centroids, k, labels_out, closest)
    for j in range(k_max):
        source = j if j < k else 0
        for d in range(dim):
            centroids_out[j, d] = centroids[source, d] + centre[d]
    return n_iter, inertia


@batch_driver(**_OPTIONS)
def _kmeans_batch(
    points,
    k,
    alive,
    init,
    warm,
    keys,
    counters,
    tol,
    max_iter,
    labels_out,
    centroids_out,
    inertia_out,
    n_iter_out,
):
    """`kmeans_env` over the environments (in parallel: spread over numba's threads)."""
    for b in prange(points.shape[0]):
        n_iter, inertia = kmeans_env(
            points[b],
            k[b],
            alive[b],
            init[b],
            warm[b],
            keys[b],
            counters[b],
            tol,
            max_iter,
            labels_out[b],
            centroids_out[b],
        )
        n_iter_out[b] = n_iter
        inertia_out[b] = inertia


def kmeans(
    points: np.ndarray,
    k: np.ndarray,
    alive: np.ndarray,
    init: np.ndarray,
    warm: np.ndarray,
    keys: np.ndarray,
    counters: np.ndarray,
    tol: float,
    max_iter: int,
    labels_out: np.ndarray,
    centroids_out: np.ndarray,
    inertia_out: np.ndarray,
    n_iter_out: np.ndarray,
    parallel: bool,
) -> int:
    """Batched k-means; returns the Lloyd iterations of the slowest environment (0 if B = 0).

    points (B, N, D) float; k (B,) int64 in 1..K_max; alive (B, N) bool; init
    (B, K_max, D) float, read where warm (B,) bool is True (k-means++ elsewhere, from
    keys / counters (B,) int64, not advanced); labels_out (B, N) int64; centroids_out
    (B, K_max, D) float; inertia_out (B,) float; n_iter_out (B,) int64 per environment.
    """
    _kmeans_batch(
        points,
        k,
        alive,
        init,
        warm,
        keys,
        counters,
        float(tol),
        int(max_iter),
        labels_out,
        centroids_out,
        inertia_out,
        n_iter_out,
        parallel=parallel,
    )
    return int(n_iter_out.max()) if len(n_iter_out) else 0


# --- Gaussian mixture ---------------------------------------------------------------


@njit(**_OPTIONS)
def _m_step(
    xs: np.ndarray,
    ys: np.ndarray,
    resp: np.ndarray,
    reg_covar: float,
    params: np.ndarray,
    mass: np.ndarray,
) -> None:
    """`gmm._m_step` in float64: packed params (K, 6) `[w, μx, μy, σxx, σxy, σyy]`
    and masses (K,) from (K, N) responsibilities (0 for dead points) of the centred
    points (xs, ys)."""
    num_components, num_points = resp.shape
    total = 0.0
    for j in range(num_components):
        row = resp[j]
        m = sx = sy = sxx = sxy = syy = 0.0  # Σr·[1, x, y, x², xy, y²]
        for n in range(num_points):
            r = row[n]
            if r != 0.0:
                px, py = xs[n], ys[n]
                rx, ry = r * px, r * py
                m += r
                sx += rx
                sy += ry
                sxx += rx * px
                sxy += rx * py
                syy += ry * py
        mass[j] = m
        params[j, 1], params[j, 2], params[j, 3] = sx, sy, sxx
        params[j, 4], params[j, 5] = sxy, syy
        total += m
    for j in range(num_components):
        m = mass[j]
        inv = 1.0 / max(m, _TINY64)
        mx, my = params[j, 1] * inv, params[j, 2] * inv
        sxx = max(params[j, 3] * inv - mx * mx, 0.0) + reg_covar
        syy = max(params[j, 5] * inv - my * my, 0.0) + reg_covar
        limit = math.sqrt(sxx * syy) * _PD_MARGIN
        sxy = min(max(params[j, 4] * inv - mx * my, -limit), limit)
        params[j, 0] = m / max(total, _TINY64)
        params[j, 1] = mx
        params[j, 2] = my
        params[j, 3] = sxx
        params[j, 4] = sxy
        params[j, 5] = syy


# exp(s) for s <= 0 in `_e_step`: s = k ln2 + r with k an integer and |r| <= ln2 / 2,
# exp(r) from its Taylor series to degree 13 (relative error below 1e-17 on that
# range), 2^k built from its exponent bits. Plain arithmetic, so the loop vectorises
# (libm's exp would be one call per number).
_LOG2E = 1.4426950408889634
_LN2_HI = 6.93147180369123816490e-01  # ln 2 split so that k · _LN2_HI is exact
_LN2_LO = 1.90821492927058770002e-10
_ROUNDER = 6755399441055744.0  # 1.5 · 2^52: (t + it) - it rounds t to an integer
_ROUNDER_BITS = np.int64(0x4338000000000000)  # its bits: those of t + it, minus k
_EXP_FLOOR = -700.0  # shifts below the cut are zeroed; this keeps 2^k a normal number


@njit(cache=True, inline="always")
def _exp_reduced(r: float) -> float:
    """exp(r) for |r| <= ln2 / 2 (Horner form of the degree-13 Taylor polynomial)."""
    p = 1.0 / 6227020800.0
    p = p * r + 1.0 / 479001600.0
    p = p * r + 1.0 / 39916800.0
    p = p * r + 1.0 / 3628800.0
    p = p * r + 1.0 / 362880.0
    p = p * r + 1.0 / 40320.0
    p = p * r + 1.0 / 5040.0
    p = p * r + 1.0 / 720.0
    p = p * r + 1.0 / 120.0
    p = p * r + 1.0 / 24.0
    p = p * r + 1.0 / 6.0
    p = p * r + 0.5
    p = p * r + 1.0
    return p * r + 1.0


@njit(**_OPTIONS)
def _e_step(
    xs: np.ndarray,
    ys: np.ndarray,
    alive: np.ndarray,
    count: int,
    params: np.ndarray,
    enabled: np.ndarray,
    resp: np.ndarray,
    scratch: np.ndarray,
    bits: np.ndarray,
) -> float:
    """`gmm._e_step` in float64: (K, N) responsibilities (0 for dead points and
    disabled components); returns the mean log-likelihood per alive point.

    Component by component over all points, so each loop runs over contiguous arrays
    and vectorises. scratch (2, N) float64 and bits (N,) int64 are work arrays.
    """
    num_components, num_points = resp.shape
    peak, scale = scratch[0], scratch[1]
    for n in range(num_points):
        peak[n] = -np.inf
        scale[n] = 0.0
    for j in range(num_components):
        if not enabled[j]:
            continue
        row = resp[j]
        a, b, c = params[j, 3], params[j, 4], params[j, 5]
        det = max(a * c - b * b, _TINY64)
        pxx, pxy, pyy = c / det, b / det, a / det
        log_norm = math.log(max(params[j, 0], _TINY64)) - 0.5 * math.log(det) - _LOG_2PI
        mx, my = params[j, 1], params[j, 2]
        for n in range(num_points):
            dx, dy = xs[n] - mx, ys[n] - my
            log_prob = log_norm - 0.5 * (pxx * dx * dx - 2.0 * pxy * dx * dy + pyy * dy * dy)
            row[n] = log_prob
            peak[n] = max(peak[n], log_prob)
    two_k = bits.view(np.float64)
    for j in range(num_components):
        row = resp[j]
        if not enabled[j]:
            row[:] = 0.0
            continue
        for n in range(num_points):  # exp(log p - peak), zero at or below the cut
            shifted = max(row[n] - peak[n], _EXP_FLOOR)
            rounded = shifted * _LOG2E + _ROUNDER
            k = rounded - _ROUNDER
            r = (shifted - k * _LN2_HI) - k * _LN2_LO
            row[n] = _exp_reduced(r) if shifted > _EXP_CUT else 0.0
            two_k[n] = rounded  # its low bits are k (|k| < 2^51)
        for n in range(num_points):  # the float64 2^k, in integer operations (vectorised)
            bits[n] = (bits[n] - _ROUNDER_BITS + 1023) << 52
        for n in range(num_points):
            value = row[n] * two_k[n]
            row[n] = value
            scale[n] += value
    total_ll = 0.0
    scales = 1.0  # product of the points' scales (each in [1, K]), logged in batches
    for n in range(num_points):
        if alive[n]:
            if peak[n] == -np.inf:  # no enabled component: torch's floors give these values
                total_ll += _LOWEST32
                continue
            total_ll += peak[n]
            scales *= scale[n]
            if scales > _SCALES_FLUSH:
                total_ll += math.log(scales)
                scales = 1.0
    inverse = scratch[0]  # the peaks are no longer needed
    for n in range(num_points):  # a multiply per component instead of a divide
        inverse[n] = 1.0 / scale[n] if alive[n] and scale[n] > 0.0 else 0.0
    for j in range(num_components):
        row = resp[j]
        for n in range(num_points):
            row[n] *= inverse[n]
    return (total_ll + math.log(scales)) / max(count, 1)


@njit(**_OPTIONS)
def fit_gmm_env(
    points: np.ndarray,
    alive: np.ndarray,
    tol: float,
    max_iter: int,
    reg_covar: float,
    start: int,
    init_resp: np.ndarray,
    init_params: np.ndarray,
    key: np.int64,
    counter: np.int64,
    weights_out: np.ndarray,
    means_out: np.ndarray,
    cov_out: np.ndarray,
    resp_out: np.ndarray,
) -> tuple[int, float, bool]:
    """`mixture.fit_gmm` for one environment; returns (EM iterations, mean log-likelihood,
    converged).

    points (N, 2); `start` one of START_*; init_resp (N, K) read only for
    START_RESPONSIBILITIES, init_params (K, 6) `[w, μx, μy, σxx, σxy, σyy]` (uncentred
    means) only for START_PARAMETERS. Outputs in canonical order (`canonical_fit`):
    weights_out (K,), means_out (K, 2), cov_out (K, 2, 2), resp_out (N, K).
    """
    num_points = points.shape[0]
    num_components = weights_out.shape[0]
    centre_t = np.empty(2, points.dtype)  # the centre in the points' dtype (for k-means++)
    x_t = np.empty_like(points)
    count = _centre_points(points, alive, centre_t, x_t)
    if count == 0:  # documented encoding of an empty swarm
        for j in range(num_components):
            weights_out[j] = 0.0
            means_out[j, 0], means_out[j, 1] = 0.0, 0.0
            cov_out[j, 0, 0], cov_out[j, 0, 1] = reg_covar, 0.0
            cov_out[j, 1, 0], cov_out[j, 1, 1] = 0.0, reg_covar
        resp_out[:, :] = 0.0
        return 0, 0.0, True

    cx = cy = 0.0
    for n in range(num_points):
        if alive[n]:
            cx += points[n, 0]
            cy += points[n, 1]
    cx, cy = cx / count, cy / count
    xs = np.zeros(num_points)  # float64, centred on the float64 centre
    ys = np.zeros(num_points)
    for n in range(num_points):
        if alive[n]:
            xs[n], ys[n] = points[n, 0] - cx, points[n, 1] - cy
    usable = min(count, num_components)
    resp = np.zeros((num_components, num_points))  # component-major: the E-step vectorises
    params = np.empty((num_components, 6))
    mass = np.empty(num_components)
    if start == START_PARAMETERS:
        for j in range(num_components):
            for i in range(6):
                params[j, i] = init_params[j, i]
            params[j, 1] -= cx
            params[j, 2] -= cy
            mass[j] = params[j, 0] * count
    else:
        if start == START_RESPONSIBILITIES:
            for n in range(num_points):
                if alive[n]:
                    for j in range(num_components):
                        resp[j, n] = init_resp[n, j]
        else:  # k-means++ then one Lloyd pass, as `fit_gmm` calls `kmeans(max_iter=1)`
            point_u = np.empty(num_points, np.float32)
            point_uniforms(points, point_u)
            centroids = np.empty((usable, 2))
            kmeans_plus_plus(x_t, alive, point_u, usable, key, counter, centroids)
            labels = np.empty(num_points, np.int64)
            closest = np.empty(num_points)
            tol_abs = _tolerance(x_t, count, tol)
            _lloyd(x_t, alive, count, usable, centroids, tol_abs, 1, labels, closest)
            _assign(x_t, alive, centroids, usable, labels, closest)
            for n in range(num_points):
                if alive[n]:
                    resp[labels[n], n] = 1.0
        _m_step(xs, ys, resp, reg_covar, params, mass)
    enabled = np.empty(num_components, np.bool_)
    for j in range(num_components):
        enabled[j] = j < usable and mass[j] > 0

    scratch = np.empty((2, num_points))
    bits = np.empty(num_points, np.int64)
    previous = -np.inf
    converged = False
    n_iter = 0
    for iteration in range(max_iter):
        n_iter = iteration + 1
        mean_ll = _e_step(xs, ys, alive, count, params, enabled, resp, scratch, bits)
        _m_step(xs, ys, resp, reg_covar, params, mass)
        for j in range(num_components):
            enabled[j] = enabled[j] and mass[j] > _ENABLED_MASS
        if abs(mean_ll - previous) < tol:
            converged = True
            break
        previous = mean_ll
    mean_ll = _e_step(xs, ys, alive, count, params, enabled, resp, scratch, bits)

    # canonical order: enabled components by mean x (stable), empty ones last
    order_key = np.empty(num_components)
    weight_total = 0.0
    for j in range(num_components):
        order_key[j] = params[j, 1] + cx if enabled[j] else np.inf
        if enabled[j]:
            weight_total += params[j, 0]
    order = np.arange(num_components)
    for i in range(1, num_components):  # insertion sort: stable, K is small
        item = order[i]
        m = i
        while m > 0 and order_key[order[m - 1]] > order_key[item]:
            order[m] = order[m - 1]
            m -= 1
        order[m] = item
    for i in range(num_components):
        j = order[i]
        if enabled[j]:
            weights_out[i] = params[j, 0] / max(weight_total, _TINY64)
            means_out[i, 0], means_out[i, 1] = params[j, 1] + cx, params[j, 2] + cy
            cov_out[i, 0, 0], cov_out[i, 0, 1] = params[j, 3], params[j, 4]
            cov_out[i, 1, 0], cov_out[i, 1, 1] = params[j, 4], params[j, 5]
        else:
            weights_out[i] = 0.0
            means_out[i, 0], means_out[i, 1] = cx, cy
            cov_out[i, 0, 0], cov_out[i, 0, 1] = reg_covar, 0.0
            cov_out[i, 1, 0], cov_out[i, 1, 1] = 0.0, reg_covar
        row = resp[j]
        for n in range(num_points):
            r = row[n]
            resp_out[n, i] = r if r >= _TINY32 else 0.0  # no float32 subnormals
    return n_iter, mean_ll, converged


@batch_driver(**_OPTIONS)
def _fit_gmm_batch(
    points,
    alive,
    tol,
    max_iter_cold,
    max_iter_warm,
    reg_covar,
    start,
    init_resp,
    init_params,
    keys,
    counters,
    weights_out,
    means_out,
    cov_out,
    mean_ll_out,
    converged_out,
    resp_out,
    n_iter_out,
):
    """`fit_gmm_env` over the environments (in parallel: spread over numba's threads)."""
    for b in prange(points.shape[0]):
        max_iter = max_iter_cold if start[b] == START_COLD else max_iter_warm
        n_iter, mean_ll, converged = fit_gmm_env(
            points[b],
            alive[b],
            tol,
            max_iter,
            reg_covar,
            start[b],
            init_resp[b],
            init_params[b],
            keys[b],
            counters[b],
            weights_out[b],
            means_out[b],
            cov_out[b],
            resp_out[b],
        )
        n_iter_out[b] = n_iter
        mean_ll_out[b] = mean_ll
        converged_out[b] = converged


def fit_gmm(
    points: np.ndarray,
    alive: np.ndarray,
    tol: float,
    max_iter_cold: int,
    max_iter_warm: int,
    reg_covar: float,
    start: np.ndarray,
    init_resp: np.ndarray,
    init_params: np.ndarray,
    keys: np.ndarray,
    counters: np.ndarray,
    weights_out: np.ndarray,
    means_out: np.ndarray,
    cov_out: np.ndarray,
    mean_ll_out: np.ndarray,
    converged_out: np.ndarray,
    resp_out: np.ndarray,
    n_iter_out: np.ndarray,
    parallel: bool,
) -> int:
    """Batched K-component GMM fit; returns the EM iterations of the slowest environment.

    points (B, N, 2) float; alive (B, N) bool; start (B,) int64 of START_* (cold rows
    draw from keys / counters (B,) int64, not advanced, and run up to `max_iter_cold`
    EM iterations, the others `max_iter_warm`); init_resp (B, N, K) float and
    init_params (B, K, 6) float are read only by their start (any array of that shape
    otherwise). K = weights_out.shape[1]. Outputs: weights_out (B, K), means_out
    (B, K, 2), cov_out (B, K, 2, 2), mean_ll_out (B,) float; converged_out (B,) bool;
    resp_out (B, N, K) float; n_iter_out (B,) int64 EM iterations per environment.
    """
    _fit_gmm_batch(
        points,
        alive,
        float(tol),
        int(max_iter_cold),
        int(max_iter_warm),
        float(reg_covar),
        start,
        init_resp,
        init_params,
        keys,
        counters,
        weights_out,
        means_out,
        cov_out,
        mean_ll_out,
        converged_out,
        resp_out,
        n_iter_out,
        parallel=parallel,
    )
    return int(n_iter_out.max()) if len(n_iter_out) else 0
