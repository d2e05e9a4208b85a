"""Interval estimates over several training runs, after rliable (Agarwal et al. 2021,
"Deep Reinforcement Learning at the Edge of the Statistical Precipice", NeurIPS).

Scores are arrays shaped `(R, T, E)`: R runs, T tasks (scenarios), E episodes per run
and task, the same episodes (seeds) for every run; `(R, T)` arrays are run scores with
no episode level (E = 1). A run's score on a task is the mean over its episodes.

* `iqm(values)`: interquartile mean of all the values, n of them: drop `floor(n / 4)` from
  each end of the sorted values and average the rest (exactly
  `scipy.stats.trim_mean(values, 0.25, axis=None)`; for n < 4 nothing is dropped).
* `aggregate_iqm(run_scores)`: the IQM of the `(R, T)` run scores pooled over runs and
  tasks (rliable's aggregate IQM).
* `probability_of_improvement(x, y)`: P(X > Y) of rliable: per task, the fraction of
  pairs (run i of x, run j of y) with `x_i > y_j`, a tie counting one half (the
  Mann-Whitney U statistic over `R_x R_y`), averaged over tasks.
* `iqm_difference(x, y)`: aggregate IQM of x minus that of y (e.g. TD3 − heuristic).
* `pooled_ratio(num, den)`: pooled sum of num over pooled sum of den (with paired
  resampling: mean steps to clear over the cleared episodes of all runs and tasks).
* `aggregate_min(run_scores)`: the lowest run score over runs and tasks (with each
  training seed as a task of one run: the worst seed, its episodes resampled).
* `mean_ci(values)`: the mean of one sample (e.g. one commander's episode returns, or
  their paired differences) and its percentile bootstrap interval, episodes resampled
  (`stratified_bootstrap_ci` of one run on one task).
* `stratified_bootstrap_ci(*samples, statistic=...)`: percentile bootstrap interval.
  Each replicate resamples every sample independently and every task independently
  (stratified: runs are drawn only among the runs of that task): R run indices with
  replacement out of R; with `resample_episodes` (default) each drawn run's E episodes
  on that task are then drawn with replacement out of its E (a two-stage bootstrap, so
  one run alone still gets an interval from its episodes). Run scores are recomputed
  from the drawn episodes and the statistic from the drawn run scores. The interval is
  the `(1 - c) / 2` and `(1 + c) / 2` quantiles of the `reps` replicates (numpy's linear
  interpolation). Draws come from `numpy.random.default_rng(seed)`: the same input and
  seed give the same interval.

rliable's defaults are kept: 2,000 replicates, 95 %, percentile intervals.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

DEFAULT_REPS = 2_000  # bootstrap replicates (rliable's `get_interval_estimates` default)
DEFAULT_CONFIDENCE = 0.95
DEFAULT_SEED = 0
DRAWS_PER_CHUNK = 4_000_000  # episode indices drawn at once (bounds memory, not results)

Statistic = Callable[..., np.ndarray]
"""Run-score batches `(..., R_k, T)`, one per sample, -> `(...)`."""


def iqm(values: ArrayLike, axis: int | None = None) -> float | np.ndarray:
    """Interquartile mean: `floor(n / 4)` values cut from each end, the rest averaged.

    `axis=None` pools every value (a float); an int reduces that axis (an array).
    """
    array = np.asarray(values, dtype=np.float64)
    if axis is None:
        array, axis = array.reshape(-1), 0
    n = array.shape[axis]
    if n == 0:
        raise ValueError("iqm: no values")
    cut = n // 4
    trimmed = np.sort(array, axis=axis).take(np.arange(cut, n - cut), axis=axis)
    result = trimmed.mean(axis=axis)
    return float(result) if result.ndim == 0 else result


def aggregate_iqm(run_scores: np.ndarray) -> np.ndarray:
    """IQM of `(..., R, T)` run scores pooled over runs and tasks -> `(...)`."""
    run_scores = np.asarray(run_scores, dtype=np.float64)
    return np.asarray(iqm(run_scores.reshape(*run_scores.shape[:-2], -1), axis=-1))


def aggregate_mean(run_scores: np.ndarray) -> np.ndarray:
    """Mean of `(..., R, T)` run scores over runs and tasks -> `(...)`."""
    return np.asarray(run_scores, dtype=np.float64).mean(axis=(-2, -1))


def aggregate_min(run_scores: np.ndarray) -> np.ndarray:
    """Lowest of `(..., R, T)` run scores over runs and tasks -> `(...)`."""
    return np.asarray(run_scores, dtype=np.float64).min(axis=(-2, -1))


def probability_of_improvement(x: ArrayLike, y: ArrayLike) -> float | np.ndarray:
    """P(X > Y), ties counted half, per task then averaged over tasks.

    `x` `(..., R_x, T)` and `y` `(..., R_y, T)` are run scores; leading dimensions are
    batch dimensions (a float without them).
    """
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if x.ndim < 2 or y.ndim < 2 or x.shape[-1] != y.shape[-1]:
        raise ValueError(
            f"probability_of_improvement: expected (R, T) run scores with the same T, "
            f"got {x.shape} and {y.shape}"
        )
    xi, yj = x[..., :, None, :], y[..., None, :, :]  # (..., R_x, R_y, T)
    wins = (xi > yj).astype(np.float64) + 0.5 * (xi == yj)
    result = wins.mean(axis=(-3, -2)).mean(axis=-1)
    return float(result) if result.ndim == 0 else result


def _as_scores(sample: ArrayLike, index: int) -> np.ndarray:
    """A sample as a finite `(R, T, E)` float64 array."""
    array = np.asarray(sample, dtype=np.float64)
    if array.ndim == 2:
        array = array[..., None]
    if array.ndim != 3 or 0 in array.shape:
        raise ValueError(
            f"sample {index}: expected (runs, tasks, episodes) or (runs, tasks) scores, "
            f"got shape {array.shape}"
        )
    if not np.isfinite(array).all():
        raise ValueError(f"sample {index}: scores must be finite")
    return array


def run_scores(scores: ArrayLike) -> np.ndarray:
    """`(R, T)` run scores: the mean over the episodes of `(R, T, E)` scores."""
    return _as_scores(scores, 0).mean(axis=-1)


def _resampled_run_scores(
    scores: np.ndarray, reps: int, rng: np.random.Generator, resample_episodes: bool
) -> list[np.ndarray]:
    """`(reps, R, T)` run scores of stratified (and two-stage) bootstrap replicates of
    `(K, R, T, E)` scores: the K arrays share every draw (paired samples)."""
    _, num_runs, num_tasks, num_episodes = scores.shape
    task = np.arange(num_tasks)
    runs = rng.integers(0, num_runs, size=(reps, num_runs, num_tasks))
    if not resample_episodes or num_episodes == 1:
        return list(scores.mean(axis=-1)[:, runs, task])
    episodes = rng.integers(0, num_episodes, size=(reps, num_runs, num_tasks, num_episodes))
    return list(scores[:, runs[..., None], task[:, None], episodes].mean(axis=-1))


def stratified_bootstrap_ci(
    *samples: ArrayLike,
    statistic: Statistic = aggregate_iqm,
    reps: int = DEFAULT_REPS,
    confidence: float = DEFAULT_CONFIDENCE,
    seed: int = DEFAULT_SEED,
    resample_episodes: bool = True,
    paired: bool = False,
) -> tuple[float, float]:
    """Percentile bootstrap interval of `statistic(*run_scores)` (see the module docstring).

    Each sample is `(R_k, T, E_k)` episode scores or `(R_k, T)` run scores; all share T.
    `statistic` takes one `(reps, R_k, T)` batch per sample and returns `(reps,)`.
    `paired`: the samples have one shape and are resampled with the same draws (e.g. the
    numerator and denominator of a ratio); otherwise each is drawn independently.
    Replicates where the statistic is NaN are left out of the quantiles.
    """
    if not samples:
        raise ValueError("stratified_bootstrap_ci: give at least one sample")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence: expected a number in (0, 1), got {confidence}")
    if reps < 1:
        raise ValueError(f"reps: expected a positive integer, got {reps}")
    arrays = [_as_scores(sample, index) for index, sample in enumerate(samples)]
    if len({array.shape[1] for array in arrays}) != 1:
        raise ValueError(
            f"samples must have the same tasks, got shapes {[a.shape for a in arrays]}"
        )
    if paired and len({array.shape for array in arrays}) != 1:
        raise ValueError(f"paired samples must have one shape, got {[a.shape for a in arrays]}")
    groups = [np.stack(arrays)] if paired else [array[None] for array in arrays]
    rng = np.random.default_rng(seed)
    draws = max(group.size for group in groups)
    chunk = max(1, DRAWS_PER_CHUNK // draws) if resample_episodes else reps
    replicates = []
    for start in range(0, reps, chunk):
        size = min(chunk, reps - start)
        batches = [
            batch
            for g in groups
            for batch in _resampled_run_scores(g, size, rng, resample_episodes)
        ]
        replicates.append(np.asarray(statistic(*batches), dtype=np.float64).reshape(size))
    values = np.concatenate(replicates)
    values = values[~np.isnan(values)]
    if values.size == 0:
        return math.nan, math.nan
    tail = (1.0 - confidence) / 2.0
    low, high = np.quantile(values, [tail, 1.0 - tail])
    return float(low), float(high)


def mean_ci(
    values: ArrayLike,
    *,
    reps: int = DEFAULT_REPS,
    confidence: float = DEFAULT_CONFIDENCE,
    seed: int = DEFAULT_SEED,
) -> tuple[float, float, float]:
    """`(mean, low, high)` of a 1-D sample of episode scores: its mean and the percentile
    bootstrap interval of the mean, the episodes resampled with replacement (the same
    draws as `stratified_bootstrap_ci` of the sample as one run on one task)."""
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 1:
        raise ValueError(f"mean_ci: expected a 1-D sample, got shape {array.shape}")
    low, high = stratified_bootstrap_ci(
        array[None, None, :],
        statistic=aggregate_mean,
        reps=reps,
        confidence=confidence,
        seed=seed,
    )
    return float(array.mean()), low, high


def pooled_ratio(numerator: np.ndarray, denominator: np.ndarray) -> np.ndarray:
    """Sum of `(..., R, T)` numerator run scores over sum of denominator ones -> `(...)`
    (NaN where the denominator sums to 0): e.g. the mean steps of cleared episodes from
    `steps·cleared` and `cleared`, pooled over runs and tasks."""
    top = np.asarray(numerator, dtype=np.float64).sum(axis=(-2, -1))
    bottom = np.asarray(denominator, dtype=np.float64).sum(axis=(-2, -1))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(bottom > 0, top / np.where(bottom > 0, bottom, 1.0), np.nan)


def iqm_difference(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Aggregate IQM of `x` run scores minus that of `y` (each `(..., R_k, T)`)."""
    return aggregate_iqm(x) - aggregate_iqm(y)


__all__ = [
    "DEFAULT_CONFIDENCE",
    "DEFAULT_REPS",
    "DEFAULT_SEED",
    "aggregate_iqm",
    "aggregate_mean",
    "aggregate_min",
    "iqm",
    "iqm_difference",
    "mean_ci",
    "pooled_ratio",
    "probability_of_improvement",
    "run_scores",
    "stratified_bootstrap_ci",
]
