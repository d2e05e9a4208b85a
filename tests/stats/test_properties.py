"""Masking, permutation invariance, degenerate swarms, determinism, warm starts, errors."""

import pytest
import torch

from swarm_marl.core.rng import BatchRandom
from swarm_marl.stats import (
    fit_gmm,
    fit_gmm_numba,
    fit_gmm_sklearn,
    get_backend,
    kmeans,
    kmeans_numba,
    kmeans_sklearn,
)
from tests.stats.test_against_sklearn import random_swarms

SWARMS = random_swarms(count=16, seed=5).float()
# the batched backends: the tests below that call `fit_gmm` / `kmeans` run on each
BATCHED = pytest.mark.parametrize(
    ("fit_gmm", "kmeans"),
    [(get_backend(name).fit_gmm, get_backend(name).kmeans) for name in ("torch", "numba")],
    ids=["torch", "numba"],
)


def with_dead(points, dead=20):
    mask = torch.ones(points.shape[:2], dtype=torch.bool)
    mask[:, -dead:] = False
    return mask


def test_masked_units_have_no_influence():
    mask = with_dead(SWARMS)
    moved = SWARMS.clone()
    moved[:, -20:] = torch.randn(16, 20, 2) * 1e4 + 5e4  # dead units far away
    for fit in (fit_gmm, fit_gmm_numba, fit_gmm_sklearn):
        a, b = fit(SWARMS, mask, seed=3), fit(moved, mask, seed=3)
        torch.testing.assert_close(a.means, b.means, atol=1e-4, rtol=0)
        torch.testing.assert_close(a.covariances, b.covariances, atol=1e-4, rtol=0)
        torch.testing.assert_close(a.mean_log_likelihood, b.mean_log_likelihood, atol=1e-4, rtol=0)
    for cluster in (kmeans, kmeans_numba, kmeans_sklearn):
        a, b = cluster(SWARMS, 3, mask, seed=3), cluster(moved, 3, mask, seed=3)
        torch.testing.assert_close(a.centroids, b.centroids, atol=1e-4, rtol=0)
        assert torch.equal(a.labels[mask], b.labels[mask])


@BATCHED
def test_results_do_not_depend_on_unit_order(fit_gmm, kmeans):
    perm = torch.randperm(SWARMS.shape[1], generator=torch.Generator().manual_seed(0))
    a, b = fit_gmm(SWARMS, seed=4), fit_gmm(SWARMS[:, perm], seed=4)
    torch.testing.assert_close(a.means, b.means, atol=1e-5, rtol=0)
    torch.testing.assert_close(a.weights, b.weights, atol=1e-5, rtol=0)
    c, d = kmeans(SWARMS, 4, seed=4), kmeans(SWARMS[:, perm], 4, seed=4)
    torch.testing.assert_close(c.centroids, d.centroids, atol=1e-5, rtol=0)
    assert torch.equal(c.labels[:, perm], d.labels)


@BATCHED
def test_components_come_in_canonical_order(fit_gmm, kmeans):
    fit = fit_gmm(SWARMS, seed=0)
    enabled = fit.weights > 0
    x = torch.where(enabled, fit.means[..., 0], torch.inf)
    assert (x.diff(dim=1) >= 0).all()


def degenerate_batch():
    """Env 0: none alive; 1: one unit; 2: two coincident; 3: all coincident; 4: two apart."""
    points = torch.randn(5, 10, 2)
    mask = torch.zeros(5, 10, dtype=torch.bool)
    mask[1, 3] = True
    points[2, :2] = torch.tensor([0.3, -0.2])
    mask[2, :2] = True
    points[3] = torch.tensor([0.1, 0.1])
    mask[3] = True
    points[4, :2] = torch.tensor([[0.0, 0.0], [1.0, 1.0]])
    mask[4, :2] = True
    return points, mask


@pytest.mark.parametrize(
    "fit", [fit_gmm, fit_gmm_numba, fit_gmm_sklearn], ids=["torch", "numba", "sklearn"]
)
def test_degenerate_swarms_have_the_documented_finite_encoding(fit):
    points, mask = degenerate_batch()
    reg = 1e-4
    result = fit(points, mask, reg_covar=reg, seed=0)
    for tensor in (result.weights, result.means, result.covariances, result.mean_log_likelihood):
        assert torch.isfinite(tensor).all()
    assert result.weights[0].sum() == 0 and (result.means[0] == 0).all()
    torch.testing.assert_close(result.covariances[0], torch.eye(2).expand(3, 2, 2) * reg)
    torch.testing.assert_close(result.weights.sum(1)[1:], torch.ones(4))
    # one unit: one component on it, with the floor covariance
    assert result.weights[1].tolist() == [1.0, 0.0, 0.0]
    torch.testing.assert_close(result.means[1, 0], points[1, 3])
    torch.testing.assert_close(result.covariances[1, 0], torch.eye(2) * reg, atol=1e-7, rtol=0)
    # empty components sit at the swarm centroid
    torch.testing.assert_close(result.means[1, 1:], points[1, 3].expand(2, 2))
    # all covariances positive definite
    det = torch.linalg.det(result.covariances.double())
    assert (det > 0).all()


@pytest.mark.parametrize(
    "cluster", [kmeans, kmeans_numba, kmeans_sklearn], ids=["torch", "numba", "sklearn"]
)
def test_degenerate_swarms_cluster_finitely(cluster):
    points, mask = degenerate_batch()
    result = cluster(points, 3, mask, seed=0)
    assert torch.isfinite(result.centroids).all() and torch.isfinite(result.inertia).all()
    assert (result.labels[~mask] == 0).all()
    assert result.inertia[3] == pytest.approx(0.0, abs=1e-6)


@BATCHED
def test_same_seed_same_fit_other_seed_can_differ(fit_gmm, kmeans):
    a, b = fit_gmm(SWARMS, seed=9), fit_gmm(SWARMS, seed=9)
    assert torch.equal(a.means, b.means)
    c, d = kmeans(SWARMS, 5, seed=1), kmeans(SWARMS, 5, seed=1)
    assert torch.equal(c.centroids, d.centroids)
    others = [kmeans(SWARMS, 5, seed=s).centroids for s in range(2, 6)]
    assert any(not torch.equal(c.centroids, o) for o in others)


@BATCHED
def test_batch_entries_are_independent(fit_gmm, kmeans):
    alone = fit_gmm(SWARMS[3:4], seed=0)
    together = fit_gmm(SWARMS, seed=0)
    # env 3 inside a batch uses stream 3; alone it is stream 0 - compare the fitted quality
    assert together.mean_log_likelihood[3] == pytest.approx(
        alone.mean_log_likelihood[0].item(), abs=0.05
    )


@BATCHED
def test_warm_start_converges_fast_to_the_same_fit(fit_gmm, kmeans):
    cold = fit_gmm(SWARMS, seed=0)
    warm = fit_gmm(SWARMS, init=cold)
    assert warm.n_iter <= 3
    torch.testing.assert_close(
        warm.mean_log_likelihood, cold.mean_log_likelihood, atol=0.02, rtol=0
    )


@BATCHED
def test_warm_start_from_responsibilities_follows_moving_blobs(fit_gmm, kmeans):
    """Units move with their blob: carried responsibilities track them, stale parameters lag."""
    cold = fit_gmm(SWARMS, seed=0)
    blob = cold.responsibilities.argmax(-1)
    velocity = torch.randn(16, 3, 2, generator=torch.Generator().manual_seed(1))
    velocity = velocity * SWARMS.std(1, keepdim=True) * 0.5
    moved = SWARMS + torch.gather(velocity, 1, blob[..., None].expand(-1, -1, 2))
    carried = fit_gmm(moved, init_responsibilities=cold.responsibilities)
    stale = fit_gmm(moved, init=cold)
    fresh = fit_gmm(moved, seed=0)
    assert carried.n_iter <= fresh.n_iter
    assert carried.mean_log_likelihood.mean() > stale.mean_log_likelihood.mean() + 0.05
    assert carried.mean_log_likelihood.mean() > fresh.mean_log_likelihood.mean() - 0.02
    with pytest.raises(ValueError, match="init_responsibilities must have shape"):
        fit_gmm(moved, init_responsibilities=cold.responsibilities[:, :, :2])


@BATCHED
def test_kmeans_warm_start(fit_gmm, kmeans):
    cold = kmeans(SWARMS, 3, seed=0)
    warm = kmeans(SWARMS, 3, init=cold.centroids)
    assert warm.n_iter <= 3
    # the cold run stopped at the tolerance; continuing can only lower the inertia a little
    assert (warm.inertia <= cold.inertia + 1e-5).all()
    torch.testing.assert_close(warm.inertia, cold.inertia, rtol=0.02, atol=1e-4)


@pytest.mark.parametrize(
    "backend", [kmeans, kmeans_numba, kmeans_sklearn], ids=["torch", "numba", "sklearn"]
)
def test_kmeans_mixes_warm_and_cold_starts(backend):
    swarms = SWARMS[:6]
    previous = kmeans(swarms, 3, seed=0).centroids
    warm = torch.tensor([True, False, True, False, False, True])
    rng = BatchRandom(6, seed=7)
    mixed = backend(swarms, 3, init=previous, warm=warm, rng=rng)
    hot = backend(swarms[warm], 3, init=previous[warm])
    torch.testing.assert_close(mixed.centroids[warm], hot.centroids)
    assert torch.equal(mixed.labels[warm], hot.labels)
    # the cold rows are a fresh seeded k-means++ start from their own streams
    cold = torch.nonzero(~warm).squeeze(1)
    fresh = backend(swarms[cold], 3, rng=BatchRandom(6, seed=7).subset(cold))
    torch.testing.assert_close(mixed.centroids[cold], fresh.centroids)


@BATCHED
@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda fit_gmm, kmeans: fit_gmm(torch.zeros(2, 5, 3)), r"points must be \(B, N, 2\)"),
        (
            lambda fit_gmm, kmeans: fit_gmm(
                torch.zeros(2, 5, 2), torch.ones(2, 4, dtype=torch.bool)
            ),
            "mask must",
        ),
        (
            lambda fit_gmm, kmeans: fit_gmm(torch.zeros(2, 5, 2), n_components=0),
            "n_components must be >= 1",
        ),
        (lambda fit_gmm, kmeans: kmeans(torch.zeros(2, 5, 2), 0), "k must be >= 1"),
        (lambda fit_gmm, kmeans: kmeans(torch.zeros(5, 2), 2), r"points must be \(B, N, D\)"),
        (
            lambda fit_gmm, kmeans: kmeans(torch.zeros(2, 5, 2), 2, init=torch.zeros(2, 3, 2)),
            "init must have",
        ),
    ],
)
def test_bad_input_is_rejected_clearly(call, message, fit_gmm, kmeans):
    with pytest.raises(ValueError, match=message):
        call(fit_gmm, kmeans)


@BATCHED
def test_responsibilities_have_no_subnormals_and_empty_components_get_exact_zeros(fit_gmm, kmeans):
    """Underflowing exp must give exact zeros, not subnormals (30-60x slower arithmetic)."""
    from swarm_marl.stats.gmm import GaussianMixtureFit, responsibilities

    # two components 1 apart with std 0.05: log-odds run linearly over [-200, 200] along
    # the points, so many points fall where exp(log-odds) would be subnormal
    points = torch.stack([torch.linspace(0, 1, 1000), torch.zeros(1000)], -1)[None]
    fit = GaussianMixtureFit(
        weights=torch.tensor([[0.5, 0.5, 0.0]]),
        means=torch.tensor([[[0.0, 0.0], [1.0, 0.0], [0.5, 0.0]]]),
        covariances=torch.eye(2).expand(1, 3, 2, 2) * 0.05**2,
        mean_log_likelihood=torch.zeros(1),
        n_iter=0,
        converged=torch.ones(1, dtype=torch.bool),
    )
    resp = responsibilities(fit, points)
    tiny = torch.finfo(resp.dtype).tiny
    assert not ((resp != 0) & (resp < tiny)).any()
    assert (resp[0, :, 0] == 0).sum() > 100 and (resp[0, :, 2] == 0).all()
    torch.testing.assert_close(resp.sum(-1), torch.ones(1, 1000))
    fitted = fit_gmm(points, seed=0)  # the fitted mixture's responsibilities too
    r = fitted.responsibilities
    assert not ((r != 0) & (r < tiny)).any()


def test_sklearn_reference_gives_the_same_result_single_threaded_or_not():
    swarms = SWARMS[:4].double()
    one, default = (fit_gmm_sklearn(swarms, seed=0, single_thread=flag) for flag in (True, False))
    torch.testing.assert_close(one.means, default.means)
    km_one, km_default = (
        kmeans_sklearn(swarms, 3, seed=0, single_thread=flag) for flag in (True, False)
    )
    assert torch.equal(km_one.labels, km_default.labels)
