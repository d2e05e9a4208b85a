"""Evaluation: play episodes, aggregate their figures, IQM and bootstrap intervals, and
the tables that show them."""

from swarm_marl.evaluation.aggregate import (
    AGGREGATE_METRICS,
    aggregate_groups,
    episode_scores,
    json_figures,
    summarise,
)
from swarm_marl.evaluation.compare import (
    RUNS_GROUP,
    Comparison,
    EvaluationEntry,
    compare_commanders,
)
from swarm_marl.evaluation.episodes import EpisodeFigures, play_episodes

__all__ = [
    "AGGREGATE_METRICS",
    "RUNS_GROUP",
    "Comparison",
    "EpisodeFigures",
    "EvaluationEntry",
    "aggregate_groups",
    "compare_commanders",
    "episode_scores",
    "json_figures",
    "play_episodes",
    "summarise",
]
