"""The statistics of `experiments/robustness.py` (the README's self-play robustness table)."""

from __future__ import annotations

import numpy as np

from tests.conftest import experiment_script


def _script():
    return experiment_script("robustness")


def test_worst_case_bootstrap_takes_the_lowest_seed_mean_of_each_resample():
    robustness = _script()
    rng = np.random.default_rng(0)
    constant = [np.full(8, 40.0), np.full(8, 20.0), np.full(8, 30.0)]
    assert np.all(robustness.worst_case_bootstrap(constant, 50, rng) == 20.0)
    # a seed whose episodes vary: every resample is the lower of the two seed means
    scores = [np.array([10.0, 30.0]), np.full(2, 25.0)]
    draws = robustness.worst_case_bootstrap(scores, 2000, rng)
    assert set(np.unique(draws)) <= {10.0, 20.0, 25.0}
    assert abs(np.mean(draws == 10.0) - 0.25) < 0.05  # both episodes 10: 1 in 4
    assert abs(np.mean(draws == 25.0) - 0.25) < 0.05  # both 30: seed 1's 25 is lowest


def test_hierarchical_bootstrap_of_identical_seeds_is_their_mean():
    robustness = _script()
    scores = [np.full(4, 7.0)] * 3
    means = robustness.hierarchical_bootstrap(scores, 100, np.random.default_rng(1))
    assert np.allclose(means, 7.0)
    assert robustness.interval(np.arange(1001.0)) == [25.0, 975.0]
