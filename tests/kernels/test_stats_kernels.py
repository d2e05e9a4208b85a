"""numba statistics kernels against the torch backend: same streams, same semantics.

In float64 the two backends compute the same thing, so they agree to rounding (1e-9).
In float32 the numba kernels still run Lloyd and EM in float64, so they give the
float64 fit of the float32 points; torch's float32 EM differs from that by its own
rounding (its E-step expands the quadratic form, which loses ~1e-3 nats on tight blobs).
"""

import numpy as np
import pytest
import torch

from swarm_marl.bench import random_blob_swarms
from swarm_marl.core.rng import BatchRandom
from swarm_marl.kernels import stats as kernels
from swarm_marl.stats import fit_gmm, fit_gmm_numba, kmeans, kmeans_numba
from swarm_marl.stats.clustering import kmeans_plus_plus, masked_centre, point_uniforms


def random_points(num_envs=48, num_points=60, dim=2, seed=0, dtype=torch.float32):
    """(B, N, D) points of varied spread and offset, and a (B, N) mask with few-unit envs."""
    gen = torch.Generator().manual_seed(seed)
    scale = torch.rand(num_envs, 1, dim, generator=gen) * 2 + 0.05
    offset = torch.randn(num_envs, 1, dim, generator=gen) * 3
    points = torch.randn(num_envs, num_points, dim, generator=gen) * scale + offset
    mask = torch.rand(num_envs, num_points, generator=gen) > 0.3
    mask[0] = False  # no unit
    mask[1], mask[1, 0] = False, True  # one unit
    mask[2], mask[2, :2] = False, True  # two units
    return points.to(dtype), mask


def blob_swarms(num_envs=40, seed=0, dtype=torch.float32):
    points = random_blob_swarms(num_envs, 100, seed).to(dtype)
    mask = torch.rand(num_envs, 100, generator=torch.Generator().manual_seed(seed)) > 0.1
    mask[0] = False
    mask[1], mask[1, 0] = False, True
    mask[2], mask[2, :2] = False, True
    return points, mask


def assert_same_fit(a, b, atol):
    for name in ("weights", "means", "covariances", "mean_log_likelihood", "responsibilities"):
        torch.testing.assert_close(getattr(a, name), getattr(b, name), atol=atol, rtol=0)
    assert torch.equal(a.converged, b.converged)
    assert a.n_iter == b.n_iter


def assert_identical_fit(a, b):
    for name in ("weights", "means", "covariances", "mean_log_likelihood", "responsibilities"):
        assert torch.equal(getattr(a, name), getattr(b, name)), name
    assert torch.equal(a.converged, b.converged)


# --- k-means ------------------------------------------------------------------------


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64], ids=["f32", "f64"])
@pytest.mark.parametrize("dim", [1, 2, 4])
def test_point_uniforms_are_the_torch_hashes(dim, dtype):
    points, _ = random_points(8, 50, dim, seed=dim, dtype=dtype)
    expected = point_uniforms(points).numpy()
    out = np.empty(50, np.float32)
    for b in range(8):
        kernels.point_uniforms(points[b].numpy(), out)
        np.testing.assert_array_equal(out, expected[b])


@pytest.mark.parametrize("dim", [2, 4])
def test_kmeans_plus_plus_picks_the_torch_seeds(dim):
    points, mask = random_points(64, 60, dim, seed=10 + dim)
    alive = mask.float()
    x = (points - masked_centre(points, alive)) * alive[..., None]
    k = torch.randint(1, 6, (64,), generator=torch.Generator().manual_seed(1))
    rng = BatchRandom(64, seed=4)
    keys, counters = rng.keys.clone(), rng.counters.clone()
    expected = kmeans_plus_plus(x, mask, 5, rng, point_uniforms(points))
    point_u = point_uniforms(points).numpy()
    seeds = np.empty((5, dim))
    for b in range(64):
        kb = int(k[b])
        kernels.kmeans_plus_plus(
            x[b].numpy(), mask[b].numpy(), point_u[b], kb, keys[b].item(), counters[b].item(), seeds
        )
        np.testing.assert_array_equal(seeds[:kb], expected[b, :kb].double().numpy())


KMEANS_CASES = {
    "cold": {},
    "warm": {"init": True},
    "mixed": {"init": True, "warm": True},
    "no-lloyd": {"max_iter": 0},
    "one-pass": {"max_iter": 1},
}


@pytest.mark.parametrize("case", list(KMEANS_CASES), ids=list(KMEANS_CASES))
@pytest.mark.parametrize("per_env_k", [False, True], ids=["k=3", "k-per-env"])
@pytest.mark.parametrize("dim", [2, 4])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64], ids=["f32", "f64"])
def test_kmeans_matches_torch(case, per_env_k, dim, dtype):
    points, mask = random_points(48, 60, dim, seed=dim, dtype=dtype)
    gen = torch.Generator().manual_seed(2)
    k = torch.randint(1, 6, (48,), generator=gen) if per_env_k else 3
    k_max = 5 if per_env_k else 3
    options = dict(KMEANS_CASES[case])
    if options.pop("init", False):
        options["init"] = torch.randn(48, k_max, dim, generator=gen).to(dtype)
    if options.pop("warm", False):
        options["warm"] = torch.rand(48, generator=gen) > 0.5
    ids = torch.arange(10, 58)  # a subset of a larger batch: only its streams move
    ours_rng, torch_rng = BatchRandom(64, seed=7), BatchRandom(64, seed=7)
    ours = kmeans_numba(points, k, mask, rng=ours_rng.subset(ids), **options)
    expected = kmeans(points, k, mask, rng=torch_rng.subset(ids), **options)
    # float32: Lloyd in float64 here, float32 matmuls in torch; the labels agree exactly
    tol = 1e-5 if dtype == torch.float32 else 1e-12
    assert torch.equal(ours.labels, expected.labels)
    torch.testing.assert_close(ours.centroids, expected.centroids, atol=tol, rtol=tol)
    torch.testing.assert_close(ours.inertia, expected.inertia, atol=tol, rtol=tol)
    assert ours.n_iter == expected.n_iter
    assert torch.equal(ours_rng.counters, torch_rng.counters)
    assert ours.labels.dtype == torch.int64 and ours.centroids.dtype == dtype


def test_kmeans_seed_without_rng_is_torch_seed():
    points, mask = random_points(12, 40)
    ours, expected = kmeans_numba(points, 4, mask, seed=5), kmeans(points, 4, mask, seed=5)
    assert torch.equal(ours.labels, expected.labels)
    torch.testing.assert_close(ours.centroids, expected.centroids, atol=1e-5, rtol=1e-5)


# --- Gaussian mixture ---------------------------------------------------------------


def gmm_starts(points, mask):
    """Keyword sets for each start: cold, from responsibilities, from parameters."""
    previous = fit_gmm(points, mask, seed=3)
    return {
        "cold": {},
        "responsibilities": {"init_responsibilities": previous.responsibilities, "max_iter": 3},
        "parameters": {"init": previous},
        "parameter-tuple": {
            "init": (previous.weights, previous.means, previous.covariances),
            "max_iter": 2,
        },
    }


START_NAMES = ["cold", "responsibilities", "parameters", "parameter-tuple"]


def moved(points, seed=9):
    gen = torch.Generator().manual_seed(seed)
    return points + 0.03 * torch.randn(points.shape, generator=gen).to(points.dtype)


def as_float32(fit):
    """A fit with its floating-point tensors in float32."""

    def convert(value):
        floating = isinstance(value, torch.Tensor) and value.is_floating_point()
        return value.float() if floating else value

    return type(fit)(**{name: convert(value) for name, value in vars(fit).items()})


GMM_CASES = [("cold", 1), ("cold", 3), ("cold", 4)] + [(s, 3) for s in START_NAMES[1:]]


@pytest.mark.parametrize(
    ("start", "n_components"), GMM_CASES, ids=[f"{s}-K{k}" for s, k in GMM_CASES]
)
def test_gmm_in_float64_is_the_torch_fit(start, n_components):
    """Same semantics: in float64 only rounding separates the two backends."""
    points, mask = blob_swarms(dtype=torch.float64)
    options = gmm_starts(points, mask)[start]
    target = moved(points) if options else points
    ours_rng, torch_rng = BatchRandom(40, seed=1), BatchRandom(40, seed=1)
    ours = fit_gmm_numba(target, mask, n_components, rng=ours_rng, **options)
    expected = fit_gmm(target, mask, n_components, rng=torch_rng, **options)
    assert_same_fit(ours, expected, atol=1e-9)
    assert torch.equal(ours_rng.counters, torch_rng.counters)


@pytest.mark.parametrize("start", START_NAMES)
def test_gmm_in_float32_is_the_float64_fit(start):
    """Lloyd and EM run in float64: float32 points give torch's float64 fit of them, to
    float32 rounding of the outputs (coordinates of order 1: 1e-5 leaves a wide margin)."""
    points, mask = blob_swarms()
    options = gmm_starts(points.double(), mask)[start]
    target = moved(points) if options else points
    ours = fit_gmm_numba(target, mask, seed=2, **options)
    expected = fit_gmm(target.double(), mask, seed=2, **options)
    assert ours.means.dtype == torch.float32
    assert_same_fit(ours, as_float32(expected), atol=1e-5)


def test_gmm_in_float32_differs_from_torch_float32_only_by_its_rounding():
    """numba float32 is the float64 fit (test above), so its distance to torch's float32
    fit is at most torch's own float32 error plus the output rounding."""
    points, mask = blob_swarms(120, seed=3)
    ours = fit_gmm_numba(points, mask, seed=4)
    torch32, torch64 = fit_gmm(points, mask, seed=4), fit_gmm(points.double(), mask, seed=4)
    for name in ("weights", "means", "covariances", "mean_log_likelihood"):
        gap = (getattr(ours, name).double() - getattr(torch32, name).double()).abs()
        own_error = (getattr(torch32, name).double() - getattr(torch64, name)).abs()
        assert (gap <= own_error + 1e-5).all(), name
    # and in absolute terms, torch's float32 error is small on these swarms
    torch.testing.assert_close(ours.means, torch32.means, atol=5e-3, rtol=0)
    torch.testing.assert_close(
        ours.mean_log_likelihood, torch32.mean_log_likelihood, atol=2e-2, rtol=0
    )


def test_gmm_rng_counters_advance_as_in_torch():
    points, mask = blob_swarms(12)
    for options in ({}, {"init_responsibilities": fit_gmm(points, mask).responsibilities}):
        ours_rng, torch_rng = BatchRandom(20, seed=5), BatchRandom(20, seed=5)
        ids = torch.arange(4, 16)
        fit_gmm_numba(points, mask, rng=ours_rng.subset(ids), **options)
        fit_gmm(points, mask, rng=torch_rng.subset(ids), **options)
        assert torch.equal(ours_rng.counters, torch_rng.counters)
        assert ours_rng.counters.sum() == (0 if options else 12)


def test_gmm_mixed_warm_and_cold_is_the_two_separate_fits():
    """`warm` + `warm_max_iter` in one call = the observer's warm fit and cold fit apart."""
    points, mask = blob_swarms(16)
    previous = fit_gmm_numba(points, mask, seed=0)
    target = moved(points)
    warm = torch.tensor([True, False] * 6 + [True] * 4)
    rng = BatchRandom(16, seed=8)
    mixed = fit_gmm_numba(
        target,
        mask,
        init_responsibilities=previous.responsibilities,
        warm=warm,
        warm_max_iter=2,
        rng=rng,
    )
    warm_ids, cold_ids = torch.nonzero(warm).squeeze(1), torch.nonzero(~warm).squeeze(1)
    apart_rng = BatchRandom(16, seed=8)
    hot = fit_gmm_numba(
        target[warm_ids],
        mask[warm_ids],
        init_responsibilities=previous.responsibilities[warm_ids],
        max_iter=2,
    )
    cold = fit_gmm_numba(target[cold_ids], mask[cold_ids], rng=apart_rng.subset(cold_ids))
    for ids, part in ((warm_ids, hot), (cold_ids, cold)):
        for name in ("weights", "means", "covariances", "mean_log_likelihood", "converged"):
            assert torch.equal(getattr(mixed, name)[ids], getattr(part, name)), name
    assert torch.equal(rng.counters, apart_rng.counters)
    assert torch.equal(rng.counters, (~warm).long())


def test_degenerate_swarms_follow_the_documented_encoding():
    points, mask = random_points(6, 10, seed=4)
    mask[3] = True
    points[3] = torch.tensor([0.5, -0.5])  # all coincident
    mask[4] = False
    mask[4, :2] = True  # two units, fewer than the components
    mask[5, 4:] = False
    reg = 1e-4
    for dtype in (torch.float32, torch.float64):
        fit = fit_gmm_numba(points.to(dtype), mask, reg_covar=reg, seed=0)
        for value in vars(fit).values():
            if isinstance(value, torch.Tensor):
                assert torch.isfinite(value.double()).all()
        eye = torch.eye(2, dtype=dtype) * reg
        # no unit: weights 0, means at the origin, reg·I, log-likelihood 0, resp 0
        assert (fit.weights[0] == 0).all() and (fit.means[0] == 0).all()
        assert torch.equal(fit.covariances[0], eye.expand(3, 2, 2))
        assert fit.mean_log_likelihood[0] == 0 and fit.converged[0]
        assert (fit.responsibilities[0] == 0).all()
        # one unit: one component on it with reg·I; the empty ones at the swarm centroid
        assert fit.weights[1].tolist() == [1.0, 0.0, 0.0]
        unit = points[1, 0].to(dtype)
        torch.testing.assert_close(fit.means[1], unit.expand(3, 2))
        torch.testing.assert_close(fit.covariances[1], eye.expand(3, 2, 2))
        # coincident units: a single component
        assert fit.weights[3].tolist() == [1.0, 0.0, 0.0]
        # two units: two components, the third empty (weight 0, reg·I, at the centroid)
        assert (fit.weights[4] > 0).sum() == 2 and fit.weights[4, 2] == 0
        torch.testing.assert_close(fit.covariances[4, 2], eye)
        torch.testing.assert_close(fit.means[4, 2], points[4, :2].to(dtype).mean(0))
        # alive units' responsibilities sum to 1, dead ones' to 0
        torch.testing.assert_close(fit.responsibilities.sum(-1), mask.to(dtype))
        clusters = kmeans_numba(points.to(dtype), 3, mask, seed=0)
        assert torch.isfinite(clusters.centroids).all() and torch.isfinite(clusters.inertia).all()
        assert (clusters.labels[~mask] == 0).all() and clusters.inertia[3] == 0
        assert (clusters.centroids[0] == 0).all()


def test_environments_are_independent_of_the_rest_of_the_batch():
    """Env b's fit depends only on its data and its stream: alone (serial driver), in a
    reordered sub-batch or in the full batch (parallel driver), bit for bit."""
    points, mask = blob_swarms(40)
    full_gmm = fit_gmm_numba(points, mask, rng=BatchRandom(40, seed=6))
    full_km = kmeans_numba(points, torch.arange(40) % 4 + 1, mask, rng=BatchRandom(40, seed=6))
    for ids in (torch.tensor([5]), torch.tensor([20, 3, 11, 37, 1, 0, 23, 9, 14])):
        gmm = fit_gmm_numba(points[ids], mask[ids], rng=BatchRandom(40, seed=6).subset(ids))
        km = kmeans_numba(
            points[ids], ids % 4 + 1, mask[ids], rng=BatchRandom(40, seed=6).subset(ids)
        )
        for name in ("weights", "means", "covariances", "mean_log_likelihood", "converged"):
            assert torch.equal(getattr(gmm, name), getattr(full_gmm, name)[ids]), name
        assert torch.equal(gmm.responsibilities, full_gmm.responsibilities[ids])
        assert torch.equal(km.labels, full_km.labels[ids])
        width = km.centroids.shape[1]  # k_max of the sub-batch; the slots past k repeat 0
        assert torch.equal(km.centroids, full_km.centroids[ids, :width])


def kernel_inputs(num_envs=20, num_components=3):
    points, mask = blob_swarms(num_envs)
    previous = fit_gmm(points, mask, num_components, seed=1)
    start = np.arange(num_envs) % 3  # cold, from responsibilities, from parameters
    flat = previous.covariances.flatten(-2)
    params = torch.cat(
        [previous.weights[..., None], previous.means, flat[..., :2], flat[..., 3:]], -1
    )
    rng = BatchRandom(num_envs, seed=2)
    return dict(
        points=moved(points).numpy(),
        alive=mask.numpy(),
        tol=0.01,
        max_iter_cold=100,
        max_iter_warm=3,
        reg_covar=1e-6,
        start=start,
        init_resp=previous.responsibilities.numpy(),
        init_params=params.double().numpy(),
        keys=rng.keys.numpy(),
        counters=rng.counters.numpy(),
    )


def gmm_outputs(num_envs, num_points=100, num_components=3):
    return dict(
        weights_out=np.empty((num_envs, num_components), np.float32),
        means_out=np.empty((num_envs, num_components, 2), np.float32),
        cov_out=np.empty((num_envs, num_components, 2, 2), np.float32),
        mean_ll_out=np.empty(num_envs, np.float32),
        converged_out=np.empty(num_envs, np.bool_),
        resp_out=np.empty((num_envs, num_points, num_components), np.float32),
        n_iter_out=np.empty(num_envs, np.int64),
    )


def test_serial_and_parallel_drivers_give_identical_results():
    inputs = kernel_inputs()
    serial, parallel = gmm_outputs(20), gmm_outputs(20)
    n_serial = kernels.fit_gmm(**inputs, **serial, parallel=False)
    n_parallel = kernels.fit_gmm(**inputs, **parallel, parallel=True)
    assert n_serial == n_parallel == serial["n_iter_out"].max()
    for name, value in serial.items():
        np.testing.assert_array_equal(value, parallel[name], err_msg=name)

    points, alive = inputs["points"], inputs["alive"]
    k = np.arange(20, dtype=np.int64) % 5 + 1
    init = np.random.default_rng(0).normal(size=(20, 5, 2)).astype(np.float32)
    runs = []
    for flag in (False, True):
        labels, centroids = np.empty((20, 100), np.int64), np.empty((20, 5, 2), np.float32)
        inertia, n_iter = np.empty(20, np.float32), np.empty(20, np.int64)
        warm = np.arange(20) % 2 == 0
        keys, counters = inputs["keys"], inputs["counters"]
        kernels.kmeans(
            points,
            k,
            alive,
            init,
            warm,
            keys,
            counters,
            0.01,
            100,
            labels,
            centroids,
            inertia,
            n_iter,
            parallel=flag,
        )
        runs.append((labels, centroids, inertia, n_iter))
    for serial_value, parallel_value in zip(*runs, strict=True):
        np.testing.assert_array_equal(serial_value, parallel_value)
