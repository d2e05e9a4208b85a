"""`swarm_marl.evaluation.aggregate`: per-episode scores and IQMs with intervals over runs,
on hand-built episode figures (closed forms, no engine)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from swarm_marl.evaluation import EpisodeFigures, aggregate_groups, episode_scores, summarise
from swarm_marl.evaluation.aggregate import json_figures

ATTACKERS = 10


def figures(returns, eliminated=None, steps=None, adversary_returns=None) -> EpisodeFigures:
    """Episode figures of len(returns) episodes; `eliminated` defaults to none cleared."""
    count = len(returns)
    eliminated = [5.0] * count if eliminated is None else eliminated
    return EpisodeFigures(
        steps=torch.tensor(steps or [20.0] * count),
        returns=torch.tensor(returns, dtype=torch.float32),
        eliminated=torch.tensor(eliminated),
        leaked=torch.tensor([ATTACKERS - e for e in eliminated]),
        lost=torch.zeros(count),
        num_attackers=ATTACKERS,
        adversary_returns=torch.tensor(adversary_returns or [-r for r in returns]),
    )


def test_summarise_reports_the_side_s_own_return():
    played = figures([1.0, 3.0])
    assert summarise(played)["return"] == pytest.approx(2.0)
    adversary = summarise(played, "adversary")
    assert adversary["return"] == pytest.approx(-2.0)
    assert adversary["commander_return"] == pytest.approx(2.0)


def test_json_figures_turn_nan_into_none():
    assert json_figures({"a": 1.0, "b": math.nan}) == {"a": 1.0, "b": None}


def test_episode_scores_per_episode():
    scores = episode_scores(figures([1.0, 2.0], eliminated=[10.0, 5.0], steps=[7.0, 9.0]))
    assert scores["elimination_rate"].tolist() == [1.0, 0.5]
    assert scores["clear_rate"].tolist() == [1.0, 0.0]
    assert scores["cleared_steps"].tolist() == [7.0, 0.0]  # steps of cleared episodes only
    assert scores["return"].dtype == np.float64


def test_two_runs_iqm_is_their_mean_and_a_dominated_baseline_loses_surely():
    groups = {
        "runs": {"a": {"s": figures([4.0, 6.0])}, "b": {"s": figures([8.0, 10.0])}},
        "heuristic": {"heuristic": {"s": figures([0.0, 1.0])}},
    }
    aggregate = aggregate_groups(groups, reps=200)
    runs = aggregate["groups"]["runs"]
    assert runs["runs"] == 2 and runs["members"] == ["a", "b"]
    assert runs["metrics"]["return"]["iqm"] == pytest.approx(7.0)  # n < 4: nothing trimmed
    low, high = runs["metrics"]["return"]["ci"]
    assert low <= 7.0 <= high
    improvement = runs["probability_of_improvement"]
    assert improvement["value"] == 1.0 and improvement["ci"] == [1.0, 1.0]
    assert runs["difference"]["value"] == pytest.approx(7.0 - 0.5)
    assert "difference" not in aggregate["groups"]["heuristic"]
    assert aggregate["method"]["scenarios"] == ["s"] and aggregate["method"]["episodes"] == 2


def test_steps_to_clear_pools_cleared_episodes_and_is_none_without_any():
    cleared = figures([1.0, 1.0], eliminated=[10.0, 10.0], steps=[4.0, 8.0])
    never = figures([1.0, 1.0])
    aggregate = aggregate_groups({"x": {"x": {"s": cleared}}, "y": {"y": {"s": never}}}, reps=50)
    assert aggregate["groups"]["x"]["metrics"]["steps_to_clear"]["mean"] == pytest.approx(6.0)
    steps = aggregate["groups"]["y"]["metrics"]["steps_to_clear"]
    assert steps == {"mean": None, "ci": [None, None], "cleared_episodes": 0}


def test_groups_must_play_the_same_episodes():
    with pytest.raises(ValueError, match="different scenarios or episode counts"):
        aggregate_groups(
            {"a": {"a": {"s": figures([1.0])}}, "b": {"b": {"s": figures([1.0, 2.0])}}}
        )
    with pytest.raises(ValueError, match="has scenarios"):
        aggregate_groups({"a": {"one": {"s": figures([1.0])}, "two": {"t": figures([1.0])}}})
    with pytest.raises(ValueError, match="no runs"):
        aggregate_groups({"a": {}})
