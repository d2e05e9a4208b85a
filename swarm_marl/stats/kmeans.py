"""Batched k-means (Lloyd) with masked points, a per-environment k and seeded k-means++.

Conventions follow scikit-learn where it has one: `tol` is relative to the mean
per-feature variance of the (alive) data and compared with the squared centroid
shift; an empty cluster is moved to the point farthest from its centroid; a final
assignment step makes labels consistent with the returned centroids.

Speed: distances come from one batched matmul (|x|² - 2x·c + |c|²) on points centred
per environment, and environments that have converged drop out of later iterations,
so the batch does not wait for its slowest member at full cost.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from swarm_marl.core.rng import BatchRandom


@dataclass
class KMeansResult:
    labels: torch.Tensor  # (B, N) int64 in 0..k_b-1 (0 for masked points)
    centroids: torch.Tensor  # (B, k_max, D); unused cluster slots repeat cluster 0
    inertia: torch.Tensor  # (B,) sum of squared distances of alive points to their centroid
    n_iter: int  # Lloyd iterations of the slowest environment


def _as_mask(points: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    if mask is None:
        return torch.ones(points.shape[:2], dtype=torch.bool, device=points.device)
    if mask.shape != points.shape[:2]:
        raise ValueError(f"mask must have shape {tuple(points.shape[:2])}, got {tuple(mask.shape)}")
    return mask.to(torch.bool)


def _as_k(k: int | torch.Tensor, num_envs: int, device: torch.device) -> torch.Tensor:
    ks = torch.as_tensor(k, device=device, dtype=torch.int64).expand(num_envs).clone()
    if ks.numel() and ks.min() < 1:
        raise ValueError(f"k must be >= 1, got {ks.tolist()}")
    return ks


def masked_centre(points: torch.Tensor, alive: torch.Tensor) -> torch.Tensor:
    """(B, 1, D) mean of the alive points (origin where none is alive)."""
    count = alive.sum(1, keepdim=True).clamp_min(1)
    return ((points * alive[..., None]).sum(1) / count)[:, None]


def _pick_by_weight(weights: torch.Tensor, uniform: torch.Tensor) -> torch.Tensor:
    """(B,) index drawn with probability ∝ (B, N) non-negative weights (uniform: (B,))."""
    cumulative = weights.cumsum(dim=1)
    target = uniform * cumulative[:, -1]
    index = torch.searchsorted(cumulative, target[:, None]).squeeze(1)
    return index.clamp_(max=weights.shape[1] - 1)


def kmeans_plus_plus(
    points: torch.Tensor, mask: torch.Tensor, k_max: int, rng: BatchRandom
) -> torch.Tensor:
    """(B, k_max, D) seeds: first uniform over alive points, then ∝ squared distance."""
    alive = mask.to(points.dtype)
    uniform = rng.uniform((k_max,))
    rows = torch.arange(len(points), device=points.device)
    centre = points[rows, _pick_by_weight(alive, uniform[:, 0])]
    centres = [centre]
    closest = ((points - centre[:, None]) ** 2).sum(-1) * alive
    for j in range(1, k_max):
        # all alive points sit on existing seeds: fall back to a uniform pick among them
        weights = torch.where(closest.sum(1, keepdim=True) > 0, closest, alive)
        centre = points[rows, _pick_by_weight(weights, uniform[:, j])]
        centres.append(centre)
        if j + 1 < k_max:
            closest = torch.minimum(closest, ((points - centre[:, None]) ** 2).sum(-1) * alive)
    return torch.stack(centres, dim=1)


def _sq_distances(points: torch.Tensor, sq_norms: torch.Tensor, centroids: torch.Tensor):
    """(B, N, K) squared distances via one batched matmul."""
    cross = torch.baddbmm(
        (centroids * centroids).sum(-1)[:, None, :], points, centroids.transpose(1, 2), alpha=-2.0
    )
    return cross.add_(sq_norms[..., None]).clamp_min_(0.0)


def kmeans(
    points: torch.Tensor,
    k: int | torch.Tensor,
    mask: torch.Tensor | None = None,
    *,
    init: torch.Tensor | None = None,
    tol: float = 0.01,
    max_iter: int = 100,
    rng: BatchRandom | None = None,
    seed: int = 0,
) -> KMeansResult:
    """Cluster (B, N, D) points into k clusters per environment (k an int or a (B,) tensor).

    init: (B, k_max, D) starting centroids (warm start); otherwise seeded k-means++ from
    `rng` (one stream per environment) or, without one, from `seed`. An environment with
    fewer alive points than k leaves the surplus clusters empty.
    """
    if points.dim() != 3:
        raise ValueError(f"points must be (B, N, D), got shape {tuple(points.shape)}")
    num_envs, _, dim = points.shape
    mask = _as_mask(points, mask)
    ks = _as_k(k, num_envs, points.device)
    k_max = int(ks.max()) if num_envs else 1
    alive = mask.to(points.dtype)
    count = alive.sum(1)
    centre = masked_centre(points, alive)
    x = (points - centre) * alive[..., None]  # centred; masked points at the centre
    sq_norms = (x * x).sum(-1)
    tol_abs = tol * (sq_norms.sum(1) / count.clamp_min(1)) / dim  # tol × mean feature variance

    if init is None:
        if rng is None:
            rng = BatchRandom(num_envs, points.device, seed=seed)
        centroids = kmeans_plus_plus(x, mask, k_max, rng)
    else:
        if init.shape != (num_envs, k_max, dim):
            raise ValueError(
                f"init must have shape {(num_envs, k_max, dim)}, got {tuple(init.shape)}"
            )
        centroids = init.to(points.dtype) - centre
    cluster = torch.arange(k_max, device=points.device)
    active = cluster[None, :] < ks[:, None]  # (B, K)
    blocked = torch.where(active, 0.0, torch.inf).to(points.dtype)[:, None, :]
    can_relocate = (count >= ks)[:, None]

    todo: torch.Tensor | slice = slice(None)  # environments still iterating (all at first)
    n_iter = 0
    for n_iter in range(1, max_iter + 1):  # noqa: B007  (n_iter is reported)
        xs, cs, alive_s, mask_s = x[todo], centroids[todo], alive[todo], mask[todo]
        distances = _sq_distances(xs, sq_norms[todo], cs) + blocked[todo]
        closest, labels = distances.min(dim=-1)
        one_hot = torch.nn.functional.one_hot(labels, k_max).to(points.dtype) * alive_s[..., None]
        sizes = one_hot.sum(1)  # (b, K)
        sums = one_hot.transpose(1, 2) @ xs  # (b, K, D)
        updated = torch.where(sizes[..., None] > 0, sums / sizes.clamp_min(1)[..., None], cs)
        empty = active[todo] & (sizes == 0) & can_relocate[todo]
        if bool(empty.any()):
            rows = torch.nonzero(empty.any(1)).squeeze(1)
            slot = torch.where(empty[rows], cluster, k_max).amin(dim=1)
            far = torch.where(mask_s[rows], closest[rows], -1.0).argmax(dim=1)
            updated[rows, slot] = xs[rows, far]
        moving = ((updated - cs) ** 2).sum((1, 2)) > tol_abs[todo]
        centroids[todo] = updated
        if not bool(moving.any()):
            break
        if not bool(moving.all()):
            ids = torch.arange(num_envs, device=points.device)[todo]
            todo = ids[moving]

    distances = _sq_distances(x, sq_norms, centroids) + blocked
    closest, labels = distances.min(dim=-1)
    centroids = torch.where(active[..., None], centroids, centroids[:, :1]) + centre
    return KMeansResult(
        labels=torch.where(mask, labels, 0),
        centroids=centroids,
        inertia=(closest * alive).sum(1),
        n_iter=n_iter,
    )
