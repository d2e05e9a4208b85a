"""Evaluation: deterministic episodes on every scenario of a stage, and intervals over runs.

* `evaluate` (during training) and `evaluate_baselines` give summary figures per scenario;
  `evaluate_episodes` / `baseline_episodes` keep the per-episode figures they come from.
* `aggregate_groups` turns per-episode figures of several runs into interquartile means
  with stratified bootstrap intervals and the probability of improvement over a baseline
  (`swarm_marl.intervals`); `swarm-marl eval RUN...` and `swarm-marl train --seeds N`
  print and write its output.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from swarm_marl import intervals
from swarm_marl.config.schema import safe_name
from swarm_marl.engine import SwarmEngagement
from swarm_marl.evaluation import EpisodeFigures, play_episodes
from swarm_marl.train.builders import side_specs
from swarm_marl.train.config import StageConfig
from swarm_marl.train.policy import PolicyAgent

EVAL_SEED = 12_345  # every evaluation plays the same episodes, so curves are comparable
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


def evaluate_episodes(
    agent: PolicyAgent | Callable,
    stage: StageConfig,
    episodes: int,
    seed: int = EVAL_SEED,
    frames_out: dict[str, list] | None = None,
    opponent: str | None = None,
) -> dict[str, EpisodeFigures]:
    """Deterministic episodes of `agent` on every scenario of `stage`: scenario -> figures.

    `agent` plays its side against `opponent` (a driver spec; None: each scenario's
    scripted attackers).
    """
    results: dict[str, EpisodeFigures] = {}
    side = getattr(agent, "side", "commander")
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        for name in stage.scenarios:
            engine = SwarmEngagement(
                name,
                num_envs=episodes,
                seed=seed,
                overrides=stage.overrides.get(name, []),
                **side_specs(side, opponent),
            )
            frames = [] if frames_out is not None else None
            results[name] = play_episodes(engine, frames=frames, **{side: agent})
            if frames_out is not None:
                frames_out[name] = frames
    return results


def summarise(figures: EpisodeFigures, side: str = "commander") -> dict[str, float]:
    """`figures.summary()`; `return` is `side`'s own, `commander_return` the commander's."""
    summary = figures.summary()
    summary["commander_return"] = summary["return"]
    if side == "adversary":
        summary["return"] = figures.adversary_returns.mean().item()
    return summary


def evaluate(
    agent: PolicyAgent | Callable,
    stage: StageConfig,
    episodes: int,
    seed: int = EVAL_SEED,
    frames_out: dict[str, list] | None = None,
    opponent: str | None = None,
) -> dict[str, float]:
    """Deterministic episodes on every scenario of `stage`; per-scenario and mean figures.

    `agent` plays its side against `opponent` (a driver spec; None: each scenario's
    scripted attackers). `return` is the agent's own return; `commander_return` is
    always the commander's.
    """
    side = getattr(agent, "side", "commander")
    metrics: dict[str, float] = {}
    per_scenario = []
    for name, figures in evaluate_episodes(
        agent, stage, episodes, seed, frames_out, opponent
    ).items():
        summary = summarise(figures, side)
        per_scenario.append(summary)
        metrics.update({f"eval/{name}/{key}": value for key, value in summary.items()})
    for key in per_scenario[0]:
        values = [s[key] for s in per_scenario if not math.isnan(s[key])]
        metrics[f"eval/{key}"] = sum(values) / len(values) if values else math.nan
    return metrics


def baseline_episodes(
    stage: StageConfig, episodes: int, seed: int = EVAL_SEED, opponent: str | None = None
) -> dict[str, dict[str, EpisodeFigures]]:
    """Per-episode figures of the heuristic and random commanders: name -> scenario -> figures."""
    from swarm_marl.baselines import COMMANDERS

    return {
        name: evaluate_episodes(make(seed=seed), stage, episodes, seed, opponent=opponent)
        for name, make in COMMANDERS.items()
    }


def evaluate_baselines(
    stage: StageConfig, episodes: int, seed: int = EVAL_SEED, opponent: str | None = None
) -> dict[str, dict[str, float]]:
    """The heuristic and random commanders on the same episodes as `evaluate`."""
    from swarm_marl.baselines import COMMANDERS

    return {
        name: evaluate(make(seed=seed), stage, episodes, seed, opponent=opponent)
        for name, make in COMMANDERS.items()
    }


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


Runs = Mapping[str, Mapping[str, EpisodeFigures]]
"""run label -> scenario -> per-episode figures."""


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
    (`swarm_marl.intervals`). With `baseline` among the groups, every other group gets
    the probability that one of its runs beats one of the baseline's on `return`
    (averaged over scenarios, ties half) and the difference of return IQMs (group minus
    baseline), each with an independent bootstrap interval of both. Steps to clear is the
    mean over all cleared episodes (paired resampling of steps and clears), not an IQM.
    Returns plain JSON-ready data.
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


def write_gifs(run_dir: Path, gifs: dict[str, list] | None, frames: int) -> None:
    """One episode GIF per scenario under `run_dir/episodes/`."""
    if not gifs:
        return
    from swarm_marl.envs.render import write_video

    for name, shots in gifs.items():
        write_video(shots, run_dir / "episodes" / f"{frames:08d}_{safe_name(Path(name).stem)}.gif")


__all__ = [
    "AGGREGATE_METRICS",
    "EVAL_SEED",
    "aggregate_groups",
    "baseline_episodes",
    "episode_scores",
    "evaluate",
    "evaluate_baselines",
    "evaluate_episodes",
    "summarise",
    "write_gifs",
]
