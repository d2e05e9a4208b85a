"""Batched 2-D Gaussian mixture fit (EM, full covariances) with masked points.

Follows scikit-learn's `GaussianMixture(covariance_type="full")`: k-means initialisation
(seeded k-means++ here), `reg_covar` added to the covariance diagonals, convergence when
the mean log-likelihood per point changes by less than `tol`. A 2-D Gaussian
log-density is linear in the features [x², xy, y², x, y, 1], so each EM step is one
batched matmul plus a few ops on (B, K) parameters; points are centred per
environment first to keep float32 cancellation small.

Canonical order: components are sorted by the x of their mean, empty ones last, so the
same swarm gives the same vector whatever the order of its units.

Degenerate swarms (documented encoding, always finite):
* fewer alive points than components: only as many components as points are fitted;
* a component that ends up with no points (or never had any) has weight 0, the alive
  points' centroid as mean and `reg_covar`·I as covariance;
* no alive point at all: every weight is 0, every mean is the origin, every
  covariance `reg_covar`·I, and the log-likelihood is 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from swarm_marl.core.rng import BatchRandom
from swarm_marl.stats.clustering import as_point_mask, kmeans, masked_centre

_LOG_2PI = math.log(2 * math.pi)


@dataclass
class GaussianMixtureFit:
    weights: torch.Tensor  # (B, K), sums to 1 (0 for an empty swarm)
    means: torch.Tensor  # (B, K, 2)
    covariances: torch.Tensor  # (B, K, 2, 2), symmetric positive definite
    mean_log_likelihood: torch.Tensor  # (B,) per alive point, under the returned parameters
    n_iter: int
    converged: torch.Tensor  # (B,) bool
    responsibilities: torch.Tensor | None = None  # (B, N, K) under the returned parameters


def responsibilities(
    fit: GaussianMixtureFit, points: torch.Tensor, mask: torch.Tensor | None = None
) -> torch.Tensor:
    """(B, N, K) posterior of each alive point under `fit` (0 for dead points).

    Components with weight 0 get no responsibility; an empty swarm gives all zeros.
    """
    mask = as_point_mask(points, mask)
    alive = mask.to(points.dtype)
    centre = masked_centre(points, alive)
    features_t = point_features((points - centre) * alive[..., None]).transpose(1, 2)
    params = _pack(fit.weights, fit.means - centre, fit.covariances)
    coefficients = _log_density_coefficients(params, fit.weights > 0)
    resp, _ = _e_step(features_t, alive[:, None, :], coefficients)
    return resp.transpose(1, 2)


def point_features(x: torch.Tensor) -> torch.Tensor:
    """(B, N, 6) features [x², xy, y², x, y, 1] of (B, N, 2) points.

    A Gaussian log-density is linear in them, and so are the M-step's sufficient
    statistics, so both EM steps are one batched matmul each.
    """
    px, py = x[..., 0], x[..., 1]
    return torch.stack([px * px, px * py, py * py, px, py, torch.ones_like(px)], dim=-1)


def _pack(weights: torch.Tensor, means: torch.Tensor, cov: torch.Tensor) -> torch.Tensor:
    """(B, K, 6) parameters `[w, μx, μy, σxx, σxy, σyy]`: one tensor, so EM updates cost
    one op per step instead of one per parameter."""
    flat = cov.flatten(-2)  # (B, K, 4): σxx, σxy, σyx, σyy
    return torch.cat([weights[..., None], means, flat[..., :2], flat[..., 3:]], dim=-1)


def _unpack(params: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Weights (B, K), means (B, K, 2) and covariances (B, K, 2, 2) of packed parameters."""
    sxy = params[..., 4:5]
    cov = torch.cat([params[..., 3:5], sxy, params[..., 5:6]], dim=-1).unflatten(-1, (2, 2))
    return params[..., 0], params[..., 1:3], cov


def _log_density_coefficients(params: torch.Tensor, enabled: torch.Tensor) -> torch.Tensor:
    """(B, K, 6) coefficients: coefficients @ features_t = log(w_k N(x | μ_k, Σ_k))."""
    weights, mx, my, a, b, c = params.unbind(-1)  # (B, K) each
    det = (a * c - b * b).clamp_min_(torch.finfo(params.dtype).tiny)
    inv_det = det.reciprocal()
    pxx, q, pyy = c * inv_det, b * inv_det, a * inv_det  # precision [[pxx, -q], [-q, pyy]]
    px_mu, py_mu = pxx * mx - q * my, pyy * my - q * mx
    log_w = torch.where(
        enabled, weights.clamp_min(torch.finfo(params.dtype).tiny).log_(), -torch.inf
    )
    quadratic = (mx * px_mu).add_(my * py_mu).add_(det.log_())
    constant = log_w.sub_(quadratic.mul_(0.5)).sub_(_LOG_2PI)
    return torch.stack([pxx * -0.5, q, pyy * -0.5, px_mu, py_mu, constant], dim=-1)


def _exp_floor(dtype: torch.dtype) -> float:
    """Smallest argument whose exp is still a normal number of `dtype` (not subnormal)."""
    return math.log(torch.finfo(dtype).tiny) + 0.5


def _e_step(
    features_t: torch.Tensor, alive: torch.Tensor, coefficients: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Responsibilities (B, K, N) and mean log-likelihood per alive point (B,).

    features_t (B, 6, N); `alive` (B, 1, N): 1.0 alive, 0.0 dead. Components are the
    middle axis: reductions over it run along contiguous points (5x faster at B = 1024
    than over a last axis of 3). A hand-rolled log-sum-exp that reuses its exponentials
    for the responsibilities (torch.logsumexp plus a second exp costs twice as much).
    """
    log_prob = torch.bmm(coefficients, features_t)  # (B, K, N)
    # floors keep points with no enabled component (an empty swarm) finite: resp 0
    peak = log_prob.amax(dim=1, keepdim=True).clamp_min_(torch.finfo(log_prob.dtype).min)
    # exp of arguments whose result underflows takes a slow path (30-60x slower on x86):
    # clamp them to the smallest normal result, then zero what is within twice of it, so
    # they give exactly 0 (disabled components too) and nothing above ~4e-38 changes.
    floor = _exp_floor(log_prob.dtype)
    scaled = (log_prob - peak).clamp_min_(floor).exp_()
    scaled = torch.nn.functional.threshold_(scaled, 2.0 * math.exp(floor), 0.0)
    total = scaled.sum(dim=1, keepdim=True).clamp_min_(torch.finfo(log_prob.dtype).tiny)
    resp = scaled.div_(total).mul_(alive)
    norm = peak.add_(total.log_()).mul_(alive)  # finite (floored), so dead rows give 0
    return resp, norm.sum((1, 2)) / alive.sum((1, 2)).clamp_min(1)


def _m_step(
    features: torch.Tensor, resp: torch.Tensor, reg_covar: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Packed parameters (B, K, 6) (see `_pack`) and masses (B, K) from (B, K, N) resp."""
    moments = torch.bmm(resp, features)  # (B, K, 6): Σr·[x², xy, y², x, y, 1]
    mass = moments[..., 5]
    tiny = torch.finfo(features.dtype).tiny
    mean_moments = moments / mass.clamp_min(tiny)[..., None]
    xx, xy, yy, mx, my, _ = mean_moments.unbind(-1)
    sxx = (xx - mx * mx).clamp_min_(0.0).add_(reg_covar)
    syy = (yy - my * my).clamp_min_(0.0).add_(reg_covar)
    limit = (sxx * syy).sqrt_().mul_(1 - 1e-6)  # keep Σ positive definite under rounding
    sxy = torch.clamp(xy - mx * my, -limit, limit)
    weights = mass / mass.sum(1, keepdim=True).clamp_min(tiny)
    return torch.stack([weights, mx, my, sxx, sxy, syy], dim=-1), mass


def fit_gmm(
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
) -> GaussianMixtureFit:
    """Fit a K-component full-covariance mixture to each environment's alive 2-D points.

    points (B, N, 2); mask (B, N) bool (alive). Starting point, first that is given:
    * `init_responsibilities` (B, N, K): soft assignments of these same points from an
      earlier fit (the previous decision step's `responsibilities`: units keep their
      identity, so each component starts where its units are now);
    * `init`: previous (weights, means, covariances);
    * k-means++ (seeded from `rng`, one stream per environment, or `seed`) then Lloyd.
    Environments that have converged drop out of later iterations.
    """
    if points.dim() != 3 or points.shape[-1] != 2:
        raise ValueError(f"points must be (B, N, 2), got shape {tuple(points.shape)}")
    if n_components < 1:
        raise ValueError(f"n_components must be >= 1, got {n_components}")
    mask = as_point_mask(points, mask)
    dtype, device = points.dtype, points.device
    alive = mask.to(dtype)
    count = alive.sum(1)  # (B,)
    usable = count.long().clamp(max=n_components)  # components that can hold a point
    enabled = torch.arange(n_components, device=device)[None, :] < usable[:, None]  # (B, K)
    centre = masked_centre(points, alive)
    x = (points - centre) * alive[..., None]
    features = point_features(x)

    if init_responsibilities is not None:
        if init_responsibilities.shape != (*points.shape[:2], n_components):
            raise ValueError(
                f"init_responsibilities must have shape {(*points.shape[:2], n_components)}, "
                f"got {tuple(init_responsibilities.shape)}"
            )
        resp = init_responsibilities.to(dtype) * alive[..., None]
        params, mass = _m_step(features, resp.transpose(1, 2), reg_covar)
    elif init is None:
        # Like scikit-learn, start from k-means; one Lloyd pass after k-means++ is enough
        # for EM to take over (it gave the same median fit quality in our comparison).
        k = usable.clamp_min(1)
        clusters = kmeans(points, k, mask, max_iter=1, tol=tol, rng=rng, seed=seed)
        one_hot = torch.nn.functional.one_hot(clusters.labels, n_components).to(dtype)
        params, mass = _m_step(features, (one_hot * alive[..., None]).transpose(1, 2), reg_covar)
    else:
        weights, means, cov = (
            (init.weights, init.means, init.covariances)
            if isinstance(init, GaussianMixtureFit)
            else init
        )
        params = _pack(weights.to(dtype), means.to(dtype) - centre, cov.to(dtype))
        mass = params[..., 0] * count[:, None]
    enabled = enabled & (mass > 0)

    # Working set of environments still iterating, compacted only when at most half of
    # it is still active (few copies); members that have converged keep their parameters.
    converged = count == 0  # nothing to fit
    work = torch.nonzero(~converged).squeeze(1)
    state = (params[work], enabled[work])
    features_t = features.transpose(1, 2).contiguous()  # (B, 6, N)
    alive_row = alive[:, None, :]  # (B, 1, N)
    data = (features_t[work], alive_row[work])
    previous = torch.full((len(work),), -torch.inf, dtype=dtype, device=device)
    active = torch.ones(len(work), dtype=torch.bool, device=device)
    n_iter = 0
    for n_iter in range(1, max_iter + 1):  # noqa: B007  (n_iter is reported)
        if work.numel() == 0:
            break
        resp, mean_ll = _e_step(*data, _log_density_coefficients(*state))
        new_params, mass = _m_step(data[0].transpose(1, 2), resp, reg_covar)
        state = (
            torch.where(active[:, None, None], new_params, state[0]),
            state[1] & ((mass > 1e-6) | ~active[:, None]),
        )
        finished = (mean_ll - previous).abs() < tol
        previous = torch.where(active, mean_ll, previous)
        active = active & ~finished
        remaining = int(active.sum())
        if remaining * 2 <= len(work):
            params[work], enabled[work] = state
            converged[work[~active]] = True
            work, previous = work[active], previous[active]
            state = tuple(p[active] for p in state)
            data = tuple(d[active] for d in data)
            active = active[active]
    params[work], enabled[work] = state
    converged[work[~active]] = True

    coefficients = _log_density_coefficients(params, enabled)
    resp, mean_ll = _e_step(features_t, alive_row, coefficients)
    resp = resp.transpose(1, 2)  # (B, N, K)
    weights, means, cov = _unpack(params)
    mean_ll = torch.where(count > 0, mean_ll, 0.0)
    return canonical_fit(
        points,
        alive,
        count,
        weights,
        means + centre,
        cov,
        enabled,
        reg_covar,
        mean_ll,
        n_iter,
        converged,
        resp,
    )


def canonical_fit(
    points: torch.Tensor,
    alive: torch.Tensor,
    count: torch.Tensor,
    weights: torch.Tensor,
    means: torch.Tensor,
    cov: torch.Tensor,
    enabled: torch.Tensor,
    reg_covar: float,
    mean_ll: torch.Tensor,
    n_iter: int,
    converged: torch.Tensor,
    resp: torch.Tensor | None = None,
) -> GaussianMixtureFit:
    """Fill empty components with the documented encoding and sort by mean x.

    `resp` (B, N, K), if given, is reordered with the components.
    """
    centroid = (points * alive[..., None]).sum(1) / count.clamp_min(1)[:, None]  # (B, 2)
    eye = torch.eye(2, dtype=points.dtype, device=points.device) * reg_covar
    weights = torch.where(enabled, weights, 0.0)
    weights = weights / weights.sum(1, keepdim=True).clamp_min(torch.finfo(points.dtype).tiny)
    means = torch.where(enabled[..., None], means, centroid[:, None])
    cov = torch.where(enabled[..., None, None], cov, eye)
    key = torch.where(enabled, means[..., 0], torch.inf)
    order = key.argsort(dim=1, stable=True)
    gather = order[..., None]
    return GaussianMixtureFit(
        weights=torch.gather(weights, 1, order),
        means=torch.gather(means, 1, gather.expand(-1, -1, 2)),
        covariances=torch.gather(cov, 1, gather[..., None].expand(-1, -1, 2, 2)),
        mean_log_likelihood=mean_ll,
        n_iter=n_iter,
        converged=converged,
        responsibilities=None if resp is None else torch.gather(resp, 2, _resp_order(order, resp)),
    )


def _resp_order(order: torch.Tensor, resp: torch.Tensor) -> torch.Tensor:
    """(B, K) component order → (B, N, K) gather index over `resp`'s last axis."""
    return order[:, None, :].expand(-1, resp.shape[1], -1)
