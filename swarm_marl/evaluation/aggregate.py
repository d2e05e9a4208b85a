"""Aggregation over runs: per-episode scores, interquartile means with stratified
bootstrap intervals, and the comparison of each group with a baseline.

* `summarise(figures, side)` is `EpisodeFigures.summary()` with `return` the side's own.
* `episode_scores(figures, side)` gives the `(E,)` per-episode values of
  `AGGREGATE_METRICS` that the aggregation works on.
* `aggregate_groups(groups)` turns the per-episode figures of several runs per group into
  IQMs with intervals, P(return > baseline) and the IQM difference from the baseline
  (`swarm_marl.evaluation.intervals`); `swarm-marl eval RUN...` and
  `swarm-marl train --seeds N` print and write its output.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

import swarm_marl.evaluation.intervals as intervals
from swarm_marl.evaluation.episodes import EpisodeFigures

AGGREGATE_METRICS = ("elimination_rate", "leak_rate", "clear_rate", "return", "lost")
"""Per-episode figures aggregated over runs by IQM (steps to clear exists only for cleared
episodes: it is pooled over them instead, `STEPS_TO_CLEAR`)."""
STEPS_TO_CLEAR = "steps_to_clear"
CLEARED_STEPS = "cleared_steps"  # steps of a cleared episode, 0 for the others
IMPROVEMENT_METRIC = "return"  # the probability of improvement compares returns
RESAMPLED = (
    "runs with replacement within each scenario (stratified), then episodes with "
    "replacement within each drawn run"
)

Runs = Mapping[str, Mapping[str, EpisodeFigures]]
"""run label -> scenario -> per-episode figures."""


def summarise(figures: EpisodeFigures, side: str = "commander") -> dict[str, float]:
    """`figures.summary()`; `return` is `side`'s own, `commander_return` the commander's."""
    summary = figures.summary()
    summary["commander_return"] = summary["return"]
    if side == "adversary":
        summary["return"] = figures.adversary_returns.mean().item()
    return summary


def json_figures(values: Mapping[str, float]) -> dict[str, float | None]:
    """Summary figures as JSON values: NaN (e.g. steps to clear with nothing cleared) is None."""
    return {key: (None if math.isnan(value) else value) for key, value in values.items()}


def episode_scores(figures: EpisodeFigures, side: str = "commander") -> dict[str, np.ndarray]:
    """`(E,)` per-episode values of `AGGREGATE_METRICS`; `return` is `side`'s own."""
    returns = figures.adversary_returns if side == "adversary" else figures.returns
    values = {
        "elimination_rate": figures.eliminated / figures.num_attackers,
        "leak_rate": figures.leaked / figures.num_attackers,
        "clear_rate": figures.cleared.float(),
        "return": returns,
        "lost": figures.lost,
    }
    values[CLEARED_STEPS] = figures.steps * figures.cleared
    return {key: values[key].double().cpu().numpy() for key in (*AGGREGATE_METRICS, CLEARED_STEPS)}


def _score_arrays(name: str, runs: Runs, side: str) -> tuple[dict[str, np.ndarray], list, int]:
    """`(R, T, E)` arrays per metric of one group; its scenarios and episode count."""
    labels = list(runs)
    if not labels:
        raise ValueError(f"group {name!r}: no runs")
    scenarios = list(runs[labels[0]])
    per_run = []
    for label in labels:
        if list(runs[label]) != scenarios:
            raise ValueError(
                f"group {name!r}: run {label!r} has scenarios {list(runs[label])}, "
                f"expected {scenarios}"
            )
        per_run.append([episode_scores(runs[label][s], side) for s in scenarios])
    episodes = {len(cell["return"]) for row in per_run for cell in row}
    if len(episodes) != 1:
        raise ValueError(f"group {name!r}: runs played different episode counts {episodes}")
    arrays = {
        key: np.array([[cell[key] for cell in row] for row in per_run])
        for key in (*AGGREGATE_METRICS, CLEARED_STEPS)
    }
    return arrays, scenarios, episodes.pop()


def _compare(statistic, ours: np.ndarray, theirs: np.ndarray, baseline: str, options: dict):
    """`statistic(ours, theirs)` on run scores, with its stratified bootstrap interval."""
    point = statistic(intervals.run_scores(ours), intervals.run_scores(theirs))
    low, high = intervals.stratified_bootstrap_ci(ours, theirs, statistic=statistic, **options)
    return {
        "over": baseline,
        "metric": IMPROVEMENT_METRIC,
        "value": float(point),
        "ci": [low, high],
    }


def _steps_to_clear(arrays: dict[str, np.ndarray], options: dict) -> dict[str, Any]:
    """Mean steps of the cleared episodes pooled over runs and scenarios, with a paired
    bootstrap interval (NaN where nothing was cleared)."""
    steps, cleared = arrays[CLEARED_STEPS], arrays["clear_rate"]
    point = float(intervals.pooled_ratio(steps.mean(-1), cleared.mean(-1)))
    low, high = intervals.stratified_bootstrap_ci(
        steps, cleared, statistic=intervals.pooled_ratio, paired=True, **options
    )

    def finite(value: float) -> float | None:  # JSON has no NaN
        return None if math.isnan(value) else value

    return {
        "mean": finite(point),
        "ci": [finite(low), finite(high)],
        "cleared_episodes": int(cleared.sum()),
    }


def aggregate_groups(
    groups: Mapping[str, Runs],
    *,
    side: str = "commander",
    baseline: str | None = "heuristic",
    reps: int = intervals.DEFAULT_REPS,
    confidence: float = intervals.DEFAULT_CONFIDENCE,
    seed: int = intervals.DEFAULT_SEED,
) -> dict[str, Any]:
    """IQM and stratified bootstrap interval per group and metric, plus P(X > baseline)
    and the IQM difference from the baseline.

    `groups`: group name -> run label -> scenario -> figures; every run of every group
    played the same scenarios and the same number of episodes (the same seeds). A run's
    score on a scenario is its mean over episodes; the IQM pools runs and scenarios.
    Intervals resample runs within each scenario, then episodes within each drawn run
    (`swarm_marl.evaluation.intervals`). With `baseline` among the groups, every other
    group gets the probability that one of its runs beats one of the baseline's on
    `return` (averaged over scenarios, ties half) and the difference of return IQMs
    (group minus baseline), each with an independent bootstrap interval of both. Steps
    to clear is the mean over all cleared episodes (paired resampling of steps and
    clears), not an IQM. Returns plain JSON-ready data.
    """
    scored = {name: _score_arrays(name, runs, side) for name, runs in groups.items()}
    layouts = {(tuple(s), e) for _, s, e in scored.values()}
    if len(layouts) != 1:
        raise ValueError(f"groups played different scenarios or episode counts: {layouts}")
    ((scenarios, episodes),) = layouts
    options = {"reps": reps, "confidence": confidence, "seed": seed}
    has_baseline = baseline is not None and baseline in groups
    result: dict[str, Any] = {}
    for name, (arrays, _, _) in scored.items():
        metrics = {}
        for key in AGGREGATE_METRICS:
            scores = arrays[key]
            point = float(intervals.aggregate_iqm(intervals.run_scores(scores)[None])[0])
            low, high = intervals.stratified_bootstrap_ci(scores, **options)
            metrics[key] = {"iqm": point, "ci": [low, high]}
        metrics[STEPS_TO_CLEAR] = _steps_to_clear(arrays, options)
        entry: dict[str, Any] = {
            "runs": len(groups[name]),
            "members": list(groups[name]),
            "metrics": metrics,
        }
        if has_baseline and name != baseline:
            ours = arrays[IMPROVEMENT_METRIC]
            theirs = scored[baseline][0][IMPROVEMENT_METRIC]
            for key, statistic in (
                ("probability_of_improvement", intervals.probability_of_improvement),
                ("difference", intervals.iqm_difference),
            ):
                entry[key] = _compare(statistic, ours, theirs, baseline, options)
        result[name] = entry
    return {
        "method": {
            "statistic": "interquartile mean of run scores (a run's mean over episodes), "
            "pooled over runs and scenarios",
            "interval": "percentile stratified bootstrap",
            "resampled": RESAMPLED,
            **options,
            "scenarios": list(scenarios),
            "episodes": episodes,
        },
        "groups": result,
    }


__all__ = [
    "AGGREGATE_METRICS",
    "Runs",
    "aggregate_groups",
    "episode_scores",
    "json_figures",
    "summarise",
]
