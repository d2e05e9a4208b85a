"""`swarm_marl.evaluation.compare_commanders`: every entry meets the same episodes."""

from __future__ import annotations

import pytest
import torch

from swarm_marl.engine import SwarmEngagement
from swarm_marl.evaluation import (
    RUNS_GROUP,
    EvaluationEntry,
    compare_commanders,
    play_episodes,
)
from swarm_marl.sides.baselines import COMMANDERS, PER_UNIT_CONTROLLERS

SMALL = ["commander.spawn.0.count=20", "adversary.spawn.0.count=10", "max_cycles=4"]


@pytest.fixture(scope="module")
def comparison():
    entries = [
        EvaluationEntry("one", RUNS_GROUP, COMMANDERS["random"](seed=1)),
        EvaluationEntry("two", RUNS_GROUP, COMMANDERS["random"](seed=2)),
        EvaluationEntry("heuristic", "heuristic", COMMANDERS["heuristic"](seed=0)),
        EvaluationEntry("idle", "idle", PER_UNIT_CONTROLLERS["idle"], per_unit=True),
    ]
    return compare_commanders(entries, "paper_easy", episodes=3, seed=7, overrides=SMALL)


def test_each_entry_plays_the_episodes_of_a_fresh_engine(comparison):
    engine = SwarmEngagement("paper_easy", num_envs=3, seed=7, overrides=SMALL)
    expected = play_episodes(engine, COMMANDERS["heuristic"](seed=0)).summary()
    assert comparison.results["heuristic"] == pytest.approx(expected, nan_ok=True)
    assert list(comparison.results) == ["one", "two", "heuristic", "idle"]


def test_groups_and_payload(comparison):
    groups = comparison.aggregate["groups"]
    assert list(groups) == [RUNS_GROUP, "heuristic", "idle"]
    assert groups[RUNS_GROUP]["members"] == ["one", "two"] and comparison.several_runs
    assert "probability_of_improvement" in groups[RUNS_GROUP]
    payload = comparison.payload()
    assert (payload["scenario"], payload["episodes"], payload["seed"]) == ("paper_easy", 3, 7)
    assert all(v is None or v == v for r in payload["results"].values() for v in r.values())


def test_returns_add_up_in_float64():
    """Per-step float32 rewards summed in float64: rewards that cancel leave an exact 0
    (a float32 sum left 3e-7, which a meta-solver read as a preference)."""
    engine = SwarmEngagement("paper_easy", num_envs=2, seed=7, overrides=SMALL)
    figures = play_episodes(engine, COMMANDERS["heuristic"](seed=0))
    assert figures.returns.dtype == torch.float64
    assert figures.adversary_returns is not None
    assert figures.adversary_returns.dtype == torch.float64
