"""Batched k-means (Lloyd) with masked points, a per-environment k and seeded k-means++.

Conventions follow scikit-learn where it has one: `tol` is relative to the mean
per-feature variance of the (alive) data and compared with the squared centroid
shift; an empty cluster is moved to the point farthest from its centroid; a final
assignment step makes labels consistent with the returned centroids.

Speed: distances come from one batched multiply-add (|x|² - 2x·c + |c|²) on points
centred per environment, and environments that have converged drop out of later iterations,
so the batch does not wait for its slowest member at full cost.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from swarm_marl.core.geometry import masked_centroid
from swarm_marl.core.rng import GOLDEN, MASK32, BatchRandom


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
    return masked_centroid(points, alive)[:, None]


def point_uniforms(points: torch.Tensor) -> torch.Tensor:
    """(B, N) float32 in [0, 1): a hash of each point's coordinates (its float32 bits).

    A function of where a point is, not of its index, so anything drawn with it is
    invariant to permuting the units; coincident points get the same value.
    """
    bits = points.to(torch.float32).contiguous().view(torch.int32).to(torch.int64)
    acc = bits[..., 0]
    for d in range(1, bits.shape[-1]):
        acc = ((acc * GOLDEN) & MASK32) + bits[..., d]
    # multiplicative (Knuth) hashing: the top 24 of the low 32 bits of the product
    hashed = (acc * 0x85EBCA6B) & MASK32  # products wrap mod 2**64; low 32 bits are exact
    return (hashed >> 8).to(torch.float32) * (1.0 / (1 << 24))


def _pick_by_weight(
    weights: torch.Tensor, point_u: torch.Tensor, offset: torch.Tensor
) -> torch.Tensor:
    """(B,) index drawn with probability ∝ (B, N) non-negative weights.

    Exponential race (Efraimidis-Spirakis): the point with the least `-log(u) / w` wins,
    where u is the point's own hash shifted by the draw's per-environment uniform
    `offset` (B,) modulo 1 - uniform per point, and independent across points. No sort,
    no cumulative sum, and the pick follows positions rather than unit indices.
    """
    u = torch.remainder(point_u + offset[:, None], 1.0).clamp_min_(1e-12)
    race = torch.log(u).neg_().div_(weights)  # weight 0 → inf, never picked unless all are
    return race.argmin(dim=1)


def kmeans_plus_plus(
    points: torch.Tensor,
    mask: torch.Tensor,
    k_max: int,
    rng: BatchRandom,
    point_u: torch.Tensor | None = None,
) -> torch.Tensor:
    """(B, k_max, D) seeds: first uniform over alive points, then ∝ squared distance.

    `point_u` (B, N): `point_uniforms` of the points as given by the caller (before any
    centring, so it depends only on the inputs); computed from `points` if omitted.
    """
    if point_u is None:
        point_u = point_uniforms(points)
    alive = mask.to(points.dtype)
    offsets = rng.uniform((k_max,))
    rows = torch.arange(len(points), device=points.device)

    def squared_distance(centre: torch.Tensor) -> torch.Tensor:  # (B, N) to one centre
        return ((points - centre[:, None]) ** 2).sum(-1) * alive

    centre = points[rows, _pick_by_weight(alive, point_u, offsets[:, 0])]
    centres = [centre]
    closest = squared_distance(centre)
    for j in range(1, k_max):
        # all alive points sit on existing seeds: fall back to a uniform pick among them
        weights = torch.where(closest.sum(1, keepdim=True) > 0, closest, alive)
        centre = points[rows, _pick_by_weight(weights, point_u, offsets[:, j])]
        centres.append(centre)
        if j + 1 < k_max:
            closest = torch.minimum(closest, squared_distance(centre))
    return torch.stack(centres, dim=1)


def _cluster_scores(
    features_t: torch.Tensor, centroids: torch.Tensor, bias: torch.Tensor
) -> torch.Tensor:
    """(B, K, N) |c_k|² + bias_k - 2 c_k·x_n: the squared distance minus |x_n|².

    features_t: (B, D, N) points, feature-major; one fused batched multiply-add.
    """
    offset = ((centroids * centroids).sum(-1) + bias)[..., None]
    return torch.baddbmm(offset, centroids, features_t, alpha=-2.0)


def _nearest(scores: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Min and argmin over the (small) cluster axis of (B, K, N) scores: (B, N) each."""
    best, label = scores.min(dim=1)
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


@dataclass
class _WorkingSet:
    """Per-environment tensors of the environments k-means is still iterating on."""

    features_t: torch.Tensor
    augmented: torch.Tensor
    blocked: torch.Tensor
    relocatable: torch.Tensor
    tol_abs: torch.Tensor
    x: torch.Tensor
    mask: torch.Tensor
    sq_norms: torch.Tensor

    def select(self, keep: torch.Tensor) -> _WorkingSet:
        return _WorkingSet(*(value[keep] for value in vars(self).values()))


def kmeans(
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
    """Cluster (B, N, D) points into k clusters per environment (k an int or a (B,) tensor).

    init: (B, k_max, D) starting centroids (warm start); otherwise seeded k-means++ from
    `rng` (one stream per environment) or, without one, from `seed`. `warm` (B,) bool:
    use `init` only where True, k-means++ elsewhere (only those streams are drawn from).
    An environment with fewer alive points than k leaves the surplus clusters empty.
    `max_iter=0` skips Lloyd: labels are the nearest starting centroid.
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

    if rng is None and (init is None or warm is not None):  # only cold starts draw
        rng = BatchRandom(num_envs, points.device, seed=seed)
    if init is None:
        centroids = kmeans_plus_plus(x, mask, k_max, rng, point_uniforms(points))
    else:
        if init.shape != (num_envs, k_max, dim):
            raise ValueError(
                f"init must have shape {(num_envs, k_max, dim)}, got {tuple(init.shape)}"
            )
        centroids = init.to(points.dtype) - centre
        if warm is not None and not bool(warm.all()):
            cold = torch.nonzero(~warm).squeeze(1)
            centroids[cold] = kmeans_plus_plus(
                x[cold], mask[cold], k_max, rng.subset(cold), point_uniforms(points[cold])
            )
    cluster = torch.arange(k_max, device=points.device)
    active = cluster[None, :] < ks[:, None]  # (B, K)
    blocked = torch.where(active, 0.0, torch.inf).to(points.dtype)  # (B, K)
    relocatable = active & (count >= ks)[:, None]  # empties expected when too few points
    augmented = torch.cat([x, alive[..., None]], dim=-1)  # (B, N, D+1); dead rows are zero
    features_t = x.transpose(1, 2).contiguous()  # (B, D, N)

    # The working set: environments still iterating. It is compacted (gathered) only when
    # fewer than half of its members still move, so copies stay rare; converged members
    # that remain in it are masked and keep their centroids, so every environment's
    # result depends only on its own data.
    work = torch.arange(num_envs, device=points.device)
    sets = _WorkingSet(features_t, augmented, blocked, relocatable, tol_abs, x, mask, sq_norms)
    current = centroids.clone()
    still = torch.ones(num_envs, dtype=torch.bool, device=points.device)
    n_iter = 0
    for n_iter in range(1, max_iter + 1):  # noqa: B007  (n_iter is reported)
        scores = _cluster_scores(sets.features_t, current, sets.blocked)
        closest, labels = _nearest(scores)
        one_hot = (labels[:, None, :] == cluster[None, :, None]).to(points.dtype)  # (b, K, N)
        moments = torch.bmm(one_hot, sets.augmented)  # (b, K, D+1): sums, sizes
        sizes = moments[..., dim]
        updated = torch.where(
            sizes[..., None] > 0, moments[..., :dim] / sizes.clamp_min(1)[..., None], current
        )
        empty = (sizes == 0) & sets.relocatable & still[:, None]
        if bool(empty.any()):
            _relocate_empty(updated, empty, sets.x, sets.mask, closest + sets.sq_norms)
        moving = (((updated - current) ** 2).sum((1, 2)) > sets.tol_abs) & still
        current = torch.where(still[:, None, None], updated, current)
        still = moving
        moving_count = int(moving.sum())
        if moving_count == 0:
            break
        if moving_count * 2 <= len(work):
            centroids[work] = current
            work, current, still = work[moving], current[moving], still[moving]
            sets = sets.select(moving)
    centroids[work] = current

    closest, labels = _nearest(_cluster_scores(features_t, centroids, blocked))
    closest = (closest + sq_norms).clamp_min_(0.0)
    centroids = torch.where(active[..., None], centroids, centroids[:, :1]) + centre
    return KMeansResult(
        labels=torch.where(mask, labels, 0),
        centroids=centroids,
        inertia=(closest * alive).sum(1),
        n_iter=n_iter,
    )
