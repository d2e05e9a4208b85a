"""Several commanders on the same episodes: what `swarm-marl eval RUN...` plays.

Each entry (a trained run or a baseline commander) plays one batch of episodes on a fresh
engine built from the same scenario, seed and overrides, so all of them meet the same
episodes; the figures are summarised per entry and aggregated per group
(`swarm_marl.evaluation.aggregate`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from swarm_marl.engine import SwarmEngagement
from swarm_marl.evaluation.aggregate import aggregate_groups, json_figures
from swarm_marl.evaluation.episodes import Agent, play_episodes

RUNS_GROUP = "runs"  # the aggregate's name for the trained runs of a comparison


@dataclass
class EvaluationEntry:
    """One thing a comparison plays: a trained run or a baseline commander."""

    label: str  # its key in the results (and row in the table)
    group: str  # RUNS_GROUP for trained runs, the baseline's name otherwise
    commander: Agent
    per_unit: bool = False  # a per-unit reference controller (`play_episodes(per_unit=True)`)


@dataclass
class Comparison:
    """Summary figures per entry and their aggregate per group, on one scenario."""

    scenario: str
    episodes: int
    seed: int
    results: dict[str, dict[str, float]]  # entry label -> summary figures
    aggregate: dict[str, Any]  # `aggregate_groups` of the entries' groups

    @property
    def several_runs(self) -> bool:
        """More than one trained run: intervals over runs mean something."""
        return len(self.aggregate["groups"].get(RUNS_GROUP, {}).get("members", [])) > 1

    def payload(self) -> dict[str, Any]:
        """JSON-ready: `results` per entry (NaN as None) and the `aggregate`."""
        return {
            "scenario": self.scenario,
            "episodes": self.episodes,
            "seed": self.seed,
            "results": {name: json_figures(summary) for name, summary in self.results.items()},
            "aggregate": self.aggregate,
        }


def compare_commanders(
    entries: Sequence[EvaluationEntry],
    scenario: str,
    *,
    episodes: int,
    seed: int,
    overrides: Iterable[str] = (),
    adversary: str | None = None,
) -> Comparison:
    """Play `episodes` episodes of every entry against `adversary` (a driver spec; None:
    the scenario's scripted attackers), each on a fresh engine with the same seed."""
    overrides = list(overrides)
    figures = {}
    for entry in entries:  # each on a fresh engine with the same seed: the same episodes
        engine = SwarmEngagement(
            scenario, num_envs=episodes, seed=seed, overrides=overrides, adversary=adversary
        )
        figures[entry.label] = play_episodes(engine, entry.commander, per_unit=entry.per_unit)
    groups: dict[str, dict] = {}
    for entry in entries:
        groups.setdefault(entry.group, {})[entry.label] = {scenario: figures[entry.label]}
    return Comparison(
        scenario=scenario,
        episodes=episodes,
        seed=seed,
        results={label: episode_figures.summary() for label, episode_figures in figures.items()},
        aggregate=aggregate_groups(groups),
    )


__all__ = ["RUNS_GROUP", "Comparison", "EvaluationEntry", "compare_commanders"]
