"""Interval estimates over runs: hand-computed values, scipy references, coverage, seeds."""

import itertools

import numpy as np
import pytest
from scipy import stats

from swarm_marl.evaluation.intervals import (
    aggregate_iqm,
    aggregate_mean,
    aggregate_min,
    iqm,
    iqm_difference,
    mean_ci,
    pooled_ratio,
    probability_of_improvement,
    run_scores,
    stratified_bootstrap_ci,
)

# ---------------------------------------------------------------- IQM


@pytest.mark.parametrize(
    ("values", "expected"),
    [
        ([5.0], 5.0),  # n < 4: nothing cut, the mean
        ([1.0, 2.0, 9.0], 4.0),
        ([1.0, 2.0, 3.0, 100.0], 2.5),  # n = 4: one cut from each end
        ([1.0, 2.0, 3.0, 4.0, 100.0], 3.0),
        ([8, 7, 6, 5, 4, 3, 2, 1], 4.5),  # the middle four: 3, 4, 5, 6
        ([-50.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1e6], 0.75),
    ],
    ids=lambda v: None if isinstance(v, float) else f"n{len(v)}",
)
def test_iqm_of_known_arrays(values, expected):
    assert iqm(values) == pytest.approx(expected)


@pytest.mark.parametrize("n", [*range(1, 13), 31, 100])
def test_iqm_matches_scipy_trim_mean(n):
    values = np.random.default_rng(n).standard_cauchy(n)
    assert iqm(values) == pytest.approx(stats.trim_mean(values, 0.25, axis=None))
    table = np.random.default_rng(n).normal(size=(3, n))
    np.testing.assert_allclose(iqm(table, axis=1), stats.trim_mean(table, 0.25, axis=1))


def test_aggregate_iqm_pools_runs_and_tasks():
    scores = np.arange(12.0).reshape(4, 3)  # (R, T)
    assert aggregate_iqm(scores) == pytest.approx(5.5)  # values 3..8
    batch = np.stack([scores, scores + 1.0])  # (2, R, T)
    np.testing.assert_allclose(aggregate_iqm(batch), [5.5, 6.5])
    assert aggregate_mean(scores) == pytest.approx(5.5)


def test_run_scores_average_episodes():
    scores = np.array([[[1.0, 3.0], [0.0, 0.0]], [[2.0, 2.0], [1.0, 5.0]]])  # (R=2, T=2, E=2)
    np.testing.assert_allclose(run_scores(scores), [[2.0, 0.0], [2.0, 3.0]])


def test_empty_and_malformed_inputs_are_errors():
    with pytest.raises(ValueError, match="no values"):
        iqm([])
    with pytest.raises(ValueError, match="expected \\(runs, tasks, episodes\\)"):
        stratified_bootstrap_ci(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        stratified_bootstrap_ci(np.array([[np.nan]]))
    with pytest.raises(ValueError, match="same tasks"):
        stratified_bootstrap_ci(np.zeros((2, 1)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="confidence"):
        stratified_bootstrap_ci(np.zeros((2, 1)), confidence=1.0)
    with pytest.raises(ValueError, match="same T"):
        probability_of_improvement(np.zeros((2, 1)), np.zeros((2, 3)))


# ---------------------------------------------------------------- probability of improvement


@pytest.mark.parametrize(
    ("x", "y", "expected"),
    [
        ([[3.0], [4.0]], [[1.0], [2.0]], 1.0),  # every run better
        ([[1.0], [2.0]], [[3.0], [4.0]], 0.0),
        ([[1.0], [2.0], [3.0]], [[2.0]], 0.5),  # one loss, one tie, one win
        ([[3.0], [3.0]], [[1.0], [3.0]], 0.75),  # pairs: win, tie, win, tie
        ([[2.0, 0.0]], [[1.0, 5.0]], 0.5),  # task 0 won, task 1 lost: averaged over tasks
        ([[7.0]], [[7.0]], 0.5),
    ],
)
def test_probability_of_improvement_known_cases(x, y, expected):
    assert probability_of_improvement(x, y) == pytest.approx(expected)
    assert probability_of_improvement(y, x) == pytest.approx(1.0 - expected)  # ties half


def test_probability_of_improvement_is_the_mann_whitney_statistic():
    rng = np.random.default_rng(3)
    x = rng.integers(0, 5, size=(6, 3)).astype(float)  # ties on purpose
    y = rng.integers(0, 5, size=(4, 3)).astype(float)
    per_task = [stats.mannwhitneyu(x[:, t], y[:, t]).statistic / (6 * 4) for t in range(3)]
    assert probability_of_improvement(x, y) == pytest.approx(np.mean(per_task))


# ---------------------------------------------------------------- bootstrap


def test_bootstrap_is_seeded():
    scores = np.random.default_rng(0).normal(size=(5, 2, 8))
    first = stratified_bootstrap_ci(scores, seed=7)
    assert stratified_bootstrap_ci(scores, seed=7) == first
    assert stratified_bootstrap_ci(scores, seed=8) != first
    x, y = scores[:3], scores[3:]
    pair = stratified_bootstrap_ci(x, y, statistic=probability_of_improvement, seed=1)
    assert pair == stratified_bootstrap_ci(x, y, statistic=probability_of_improvement, seed=1)


def test_constant_scores_give_a_point_interval():
    assert stratified_bootstrap_ci(np.full((3, 2, 4), 2.5)) == (2.5, 2.5)


def test_resampling_is_stratified_by_task():
    # task 0 always scores 0, task 1 always 1: drawing runs within each task keeps two
    # of each, so the pooled mean never moves; drawing across tasks would move it.
    scores = np.array([[0.0, 1.0], [0.0, 1.0]])  # (R=2, T=2)
    low, high = stratified_bootstrap_ci(scores, statistic=aggregate_mean, reps=500)
    assert low == high == 0.5


def test_exact_bootstrap_distribution_of_four_runs():
    # 4 runs: 256 equally likely index draws, so the bootstrap distribution of the mean is
    # known exactly; its 2.5 % and 97.5 % quantiles (inverse CDF) are 0.5 and 5.5, away
    # from any jump of the CDF, so a large Monte Carlo bootstrap lands on them exactly.
    values = np.array([0.0, 1.0, 5.0, 6.0])
    exact = [values[list(draw)].mean() for draw in itertools.product(range(4), repeat=4)]
    expected = np.quantile(exact, [0.025, 0.975], method="inverted_cdf")
    np.testing.assert_allclose(expected, [0.5, 5.5])
    got = stratified_bootstrap_ci(values[:, None], statistic=aggregate_mean, reps=100_000)
    np.testing.assert_allclose(got, expected)


@pytest.mark.parametrize("statistic", ["mean", "iqm"])
def test_runs_only_bootstrap_matches_scipy(statistic):
    runs = np.random.default_rng(11).gamma(2.0, 3.0, size=40)
    ours, theirs = {
        "mean": (aggregate_mean, np.mean),
        "iqm": (aggregate_iqm, lambda a, axis: stats.trim_mean(a, 0.25, axis=axis)),
    }[statistic]
    low, high = stratified_bootstrap_ci(
        runs[:, None], statistic=ours, reps=20_000, resample_episodes=False
    )
    reference = stats.bootstrap(
        (runs,), theirs, n_resamples=20_000, method="percentile", random_state=0
    ).confidence_interval
    spread = reference.high - reference.low
    assert low == pytest.approx(reference.low, abs=0.05 * spread)
    assert high == pytest.approx(reference.high, abs=0.05 * spread)


def test_one_run_gets_an_interval_from_its_episodes():
    # one run: the two-stage bootstrap is the plain bootstrap of its episodes
    episodes = np.random.default_rng(5).normal(10.0, 2.0, size=64)
    low, high = stratified_bootstrap_ci(episodes[None, None], reps=20_000)  # (1, 1, 64)
    reference = stats.bootstrap(
        (episodes,), np.mean, n_resamples=20_000, method="percentile", random_state=0
    ).confidence_interval
    spread = reference.high - reference.low
    assert low == pytest.approx(reference.low, abs=0.05 * spread)
    assert high == pytest.approx(reference.high, abs=0.05 * spread)
    assert stratified_bootstrap_ci(episodes[None, None], resample_episodes=False) == (
        pytest.approx(episodes.mean()),
        pytest.approx(episodes.mean()),
    )


def test_interval_covers_the_true_mean_about_95_percent_of_the_time():
    rng = np.random.default_rng(2024)
    trials, hits = 300, 0
    for trial in range(trials):
        scores = rng.normal(1.0, 1.0, size=(12, 1, 4))  # true mean 1 (runs x episodes)
        low, high = stratified_bootstrap_ci(scores, statistic=aggregate_mean, reps=1000, seed=trial)
        hits += low <= 1.0 <= high
    # percentile intervals undercover a little at 12 runs; a broken resampler is far off
    assert 0.86 <= hits / trials <= 0.99


def test_probability_of_improvement_interval():
    rng = np.random.default_rng(9)
    better = rng.normal(2.0, 0.5, size=(5, 2, 8))
    worse = rng.normal(0.0, 0.5, size=(3, 2, 8))
    low, high = stratified_bootstrap_ci(
        better, worse, statistic=probability_of_improvement, reps=500
    )
    assert low == high == 1.0  # no resample can make a worse run beat a better one
    same = rng.normal(0.0, 1.0, size=(6, 1, 8))
    low, high = stratified_bootstrap_ci(same, same, statistic=probability_of_improvement)
    assert 0.0 <= low < 0.5 < high <= 1.0


def test_pooled_ratio_is_the_mean_over_cleared_episodes():
    cleared = np.array([[[1.0, 0.0, 1.0]], [[0.0, 0.0, 1.0]]])  # (R=2, T=1, E=3)
    steps = cleared * np.array([[[10.0, 99.0, 20.0]], [[99.0, 99.0, 30.0]]])
    assert pooled_ratio(steps.mean(-1), cleared.mean(-1)) == pytest.approx(20.0)
    assert np.isnan(pooled_ratio(np.zeros((2, 1)), np.zeros((2, 1))))


def test_paired_resampling_shares_the_draws():
    # numerator = 3 x denominator episode by episode: paired draws keep the ratio at 3
    # exactly; independent draws move it.
    rng = np.random.default_rng(3)
    cleared = (rng.random((4, 2, 16)) < 0.5).astype(float)
    steps = 3.0 * cleared
    paired = stratified_bootstrap_ci(steps, cleared, statistic=pooled_ratio, paired=True)
    assert paired == pytest.approx((3.0, 3.0))
    apart = stratified_bootstrap_ci(steps, cleared, statistic=pooled_ratio)
    assert apart[0] < 3.0 < apart[1]
    with pytest.raises(ValueError, match="paired samples must have one shape"):
        stratified_bootstrap_ci(steps, cleared[:2], statistic=pooled_ratio, paired=True)


def test_replicates_with_no_value_are_left_out_and_all_nan_gives_nan():
    never = np.zeros((3, 1, 4))
    low, high = stratified_bootstrap_ci(never, never, statistic=pooled_ratio, paired=True)
    assert np.isnan(low) and np.isnan(high)
    rare = np.zeros((1, 1, 8))
    rare[0, 0, 0] = 1.0  # most resamples miss the one cleared episode
    assert stratified_bootstrap_ci(
        5.0 * rare, rare, statistic=pooled_ratio, paired=True
    ) == pytest.approx((5.0, 5.0))


def test_iqm_difference_interval_separates_shifted_groups():
    rng = np.random.default_rng(4)
    better = rng.normal(3.0, 0.5, size=(5, 2, 8))
    worse = rng.normal(0.0, 0.5, size=(3, 2, 8))
    assert iqm_difference(run_scores(better), run_scores(worse)) == pytest.approx(
        aggregate_iqm(run_scores(better)) - aggregate_iqm(run_scores(worse))
    )
    low, high = stratified_bootstrap_ci(better, worse, statistic=iqm_difference)
    assert 2.0 < low < 3.0 < high < 4.0


# ---------------------------------------------------------------- one sample, worst run


def test_mean_ci_is_the_one_run_one_task_bootstrap():
    episodes = np.random.default_rng(6).normal(-1.0, 2.0, size=48)
    mean, low, high = mean_ci(episodes, reps=5000, seed=3)
    assert mean == pytest.approx(episodes.mean())
    assert (low, high) == stratified_bootstrap_ci(
        episodes[None, None], statistic=aggregate_mean, reps=5000, seed=3
    )
    reference = stats.bootstrap(
        (episodes,), np.mean, n_resamples=20_000, method="percentile", random_state=0
    ).confidence_interval
    spread = reference.high - reference.low
    assert low == pytest.approx(reference.low, abs=0.05 * spread)
    assert high == pytest.approx(reference.high, abs=0.05 * spread)
    assert mean_ci(np.full(16, 4.0)) == (4.0, 4.0, 4.0)
    with pytest.raises(ValueError, match="1-D sample"):
        mean_ci(np.zeros((2, 3)))


def test_aggregate_min_is_the_lowest_run_score():
    assert aggregate_min(np.array([[3.0, 1.0], [2.0, 5.0]])) == 1.0
    batch = np.array([[[4.0, 2.0]], [[0.5, 9.0]]])  # (reps=2, R=1, T=2)
    np.testing.assert_array_equal(aggregate_min(batch), [2.0, 0.5])


def test_worst_seed_interval_resamples_episodes_within_each_seed():
    # seeds as tasks of one run each: seed 0 is 40 or 0 per episode, seed 1 always 30
    scores = np.array([[[40.0, 0.0], [30.0, 30.0]]])  # (R=1, T=2 seeds, E=2)
    low, high = stratified_bootstrap_ci(scores, statistic=aggregate_min, reps=4000)
    assert (low, high) == (0.0, 30.0)  # resampled seed 0 mean: 0, 20 or 40
    constant = np.array([[[5.0] * 4, [7.0] * 4]])
    assert stratified_bootstrap_ci(constant, statistic=aggregate_min) == (5.0, 5.0)
