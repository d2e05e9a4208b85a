"""Batched GMM and k-means (torch and numba backends) against scikit-learn on random
multi-blob swarms."""

import numpy as np
import pytest
import torch

from swarm_marl.bench import random_blob_swarms
from swarm_marl.stats import (
    fit_gmm,
    fit_gmm_numba,
    fit_gmm_sklearn,
    kmeans,
    kmeans_numba,
    kmeans_sklearn,
)

FITS = pytest.mark.parametrize("fit_gmm", [fit_gmm, fit_gmm_numba], ids=["torch", "numba"])
CLUSTERINGS = pytest.mark.parametrize("kmeans", [kmeans, kmeans_numba], ids=["torch", "numba"])


def random_swarms(count=120, points=100, seed=0):
    return random_blob_swarms(count, points, seed)


@pytest.fixture(scope="module")
def swarms():
    return random_swarms()


@FITS
def test_gmm_log_likelihood_matches_sklearn_in_the_median(swarms, fit_gmm):
    ours = fit_gmm(swarms.float(), seed=1).mean_log_likelihood.double()
    reference = fit_gmm_sklearn(swarms, seed=1).mean_log_likelihood
    # reference check of our own scoring: sklearn's score_samples on our parameters
    gap = (ours - reference).numpy()
    assert np.median(gap) >= -0.01, f"median gap {np.median(gap):.4f} nats"
    assert np.isfinite(gap).all()


@FITS
def test_our_reported_log_likelihood_is_the_sklearn_score_of_our_parameters(swarms, fit_gmm):
    from sklearn.mixture import GaussianMixture

    fit = fit_gmm(swarms[:10].double(), seed=0)
    for env in range(10):
        model = GaussianMixture(3, covariance_type="full")
        model.weights_ = fit.weights[env].numpy()
        model.means_ = fit.means[env].numpy()
        model.covariances_ = fit.covariances[env].numpy()
        model.precisions_cholesky_ = np.linalg.cholesky(np.linalg.inv(model.covariances_))
        expected = model.score(swarms[env].numpy())
        assert fit.mean_log_likelihood[env].item() == pytest.approx(expected, abs=1e-6)


@CLUSTERINGS
def test_kmeans_inertia_matches_sklearn_in_the_median(swarms, kmeans):
    for k in (2, 3, 5):
        ours = kmeans(swarms.float(), k, seed=2).inertia.double()
        reference = kmeans_sklearn(swarms, k, seed=2).inertia
        ratio = (ours / reference).numpy()
        assert np.median(ratio) <= 1.02, f"k={k}: median inertia ratio {np.median(ratio):.4f}"


@CLUSTERINGS
def test_kmeans_inertia_is_what_the_labels_and_centroids_say(swarms, kmeans):
    result = kmeans(swarms.double(), 3, seed=0)
    centres = torch.gather(result.centroids, 1, result.labels[..., None].expand(-1, -1, 2))
    torch.testing.assert_close(result.inertia, ((swarms - centres) ** 2).sum((1, 2)))


@CLUSTERINGS
def test_per_environment_k(swarms, kmeans):
    k = torch.tensor([1, 2, 3, 4, 5] * 24)
    result = kmeans(swarms.float(), k, seed=0)
    assert (result.labels < k[:, None]).all()
    used = [len(torch.unique(result.labels[i])) for i in range(len(k))]
    assert used == k.tolist()
    assert result.centroids.shape == (120, 5, 2)
