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


def as_point_mask(points: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    if mask is None:
        return torch.ones(points.shape[:2], dtype=torch.bool, device=points.device)
    if mask.shape != points.shape[:2]:
        raise ValueError(f"mask must have shape {tuple(points.shape[:2])}, got {tuple(mask.shape)}")
    return mask.to(torch.bool)


def as_cluster_counts(
    k: int | torch.Tensor, num_envs: int, device: torch.device
) -> tuple[torch.Tensor, int]:
    """(B,) cluster counts and their maximum; k >= 1 is checked."""
    if isinstance(k, int):
        if k < 1:
            raise ValueError(f"k must be >= 1, got {k}")
        return torch.full((num_envs,), k, dtype=torch.int64, device=device), k
    ks = torch.as_tensor(k, device=device, dtype=torch.int64).expand(num_envs).clone()
    if ks.numel() and ks.min() < 1:
        raise ValueError(f"k must be >= 1, got {ks.tolist()}")
    return ks, int(ks.max()) if ks.numel() else 1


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


def canonical_point_order(points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """(B, N) permutation sorting alive points lexicographically by their features, dead last.

    Random picks made along this order depend on where points are, not on unit indices,
    so seeded initialisations are invariant to permuting the units.
    """
    order = torch.arange(points.shape[1], device=points.device).expand(points.shape[:2])
    for d in reversed(range(points.shape[2])):  # stable sorts: last key first
        key = torch.gather(points[..., d], 1, order)
        order = torch.gather(order, 1, key.argsort(dim=1, stable=True))
    dead_last = torch.gather((~mask).to(torch.int8), 1, order).argsort(dim=1, stable=True)
    return torch.gather(order, 1, dead_last)


def kmeans_plus_plus(
    points: torch.Tensor, mask: torch.Tensor, k_max: int, rng: BatchRandom
) -> torch.Tensor:
    """(B, k_max, D) seeds: first uniform over alive points, then ∝ squared distance.

    Points are visited in `canonical_point_order`, so the seeds do not depend on unit order.
    """
    order = canonical_point_order(points, mask)
    points = torch.gather(points, 1, order[..., None].expand_as(points))
    alive = torch.gather(mask, 1, order).to(points.dtype)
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


def _cluster_scores(
    features_t: torch.Tensor, centroids: torch.Tensor, bias: torch.Tensor
) -> torch.Tensor:
    """(B, K, N) |c_k|² + bias_k - 2 c_k·x_n: the squared distance minus |x_n|².

    features_t: (B, D, N) points, feature-major. Written as a few fused multiply-adds
    over contiguous (B, K, N) rows; a matmul with an inner size of 2 is slower on CPU.
    """
    scores = ((centroids * centroids).sum(-1) + bias)[:, :, None].expand(
        -1, -1, features_t.shape[2]
    )
    for d in range(features_t.shape[1]):
        scores = torch.addcmul(
            scores, centroids[:, :, d : d + 1], features_t[:, d : d + 1, :], value=-2.0
        )
    return scores


def _nearest(scores: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Min and argmin over the (small) cluster axis of (B, K, N) scores: (B, N) each."""
    best = scores[:, 0]
    label = torch.zeros_like(best, dtype=torch.int64)
    for k in range(1, scores.shape[1]):
        better = scores[:, k] < best
        best = torch.where(better, scores[:, k], best)
        label = label.masked_fill(better, k)
    return best, label


def _relocate_empty(
    centroids: torch.Tensor,
    empty: torch.Tensor,
    x: torch.Tensor,
    mask: torch.Tensor,
    closest: torch.Tensor,
) -> None:
    """Move the first empty cluster of each environment to its farthest alive point."""
    rows = torch.nonzero(empty.any(1)).squeeze(1)
    cluster = torch.arange(empty.shape[1], device=empty.device)
    slot = torch.where(empty[rows], cluster, empty.shape[1]).amin(dim=1)
    far = torch.where(mask[rows], closest[rows], -torch.inf).argmax(dim=1)
    centroids[rows, slot] = x[rows, far]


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
    mask = as_point_mask(points, mask)
    ks, k_max = as_cluster_counts(k, num_envs, points.device)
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
    blocked = torch.where(active, 0.0, torch.inf).to(points.dtype)  # (B, K)
    relocatable = active & (count >= ks)[:, None]  # empties expected when too few points
    augmented = torch.cat([x, alive[..., None]], dim=-1)  # (B, N, D+1); dead rows are zero
    features_t = x.transpose(1, 2).contiguous()  # (B, D, N)

    todo: torch.Tensor | slice = slice(None)  # environments still iterating (all at first)
    n_iter = 0
    for n_iter in range(1, max_iter + 1):  # noqa: B007  (n_iter is reported)
        cs = centroids[todo]
        scores = _cluster_scores(features_t[todo], cs, blocked[todo])
        closest, labels = _nearest(scores)
        one_hot = (labels[:, None, :] == cluster[None, :, None]).to(points.dtype)  # (b, K, N)
        moments = torch.bmm(one_hot, augmented[todo])  # (b, K, D+1): sums, sizes
        sizes = moments[..., dim]
        updated = torch.where(
            sizes[..., None] > 0, moments[..., :dim] / sizes.clamp_min(1)[..., None], cs
        )
        empty = (sizes == 0) & relocatable[todo]
        if bool(empty.any()):
            _relocate_empty(updated, empty, x[todo], mask[todo], closest + sq_norms[todo])
        moving = ((updated - cs) ** 2).sum((1, 2)) > tol_abs[todo]
        centroids[todo] = updated
        if not bool(moving.any()):
            break
        if not bool(moving.all()):
            todo = torch.arange(num_envs, device=points.device)[todo][moving]

    closest, labels = _nearest(_cluster_scores(features_t, centroids, blocked))
    closest = (closest + sq_norms).clamp_min_(0.0)
    centroids = torch.where(active[..., None], centroids, centroids[:, :1]) + centre
    return KMeansResult(
        labels=torch.where(mask, labels, 0),
        centroids=centroids,
        inertia=(closest * alive).sum(1),
        n_iter=n_iter,
    )
