"""`swarm_marl.evaluation.tables`: evaluation figures as text tables."""

from __future__ import annotations

import math

from swarm_marl.evaluation.tables import (
    aggregate_tables,
    figure_text,
    figures_table,
    interval_text,
    scenario_figures,
    text_table,
)

SUMMARY = {
    "elimination_rate": 0.5,
    "leak_rate": 0.25,
    "clear_rate": 0.0,
    "steps_to_clear": math.nan,
    "return": 4.256,
    "lost": 1.0,
}


def _aggregate(with_baseline: bool) -> dict:
    estimate = {"iqm": 0.5, "ci": [0.25, 0.75]}
    metrics = {key: estimate for key in ("elimination_rate", "leak_rate", "clear_rate", "return")}
    metrics["steps_to_clear"] = {"mean": None, "ci": [None, None], "cleared_episodes": 0}
    groups = {"runs": {"runs": 2, "metrics": metrics}, "heuristic": {"runs": 1, "metrics": metrics}}
    if with_baseline:
        compared = {"over": "heuristic", "metric": "return", "value": 1.0, "ci": [0.5, 1.5]}
        groups["runs"]["difference"] = compared
        groups["runs"]["probability_of_improvement"] = {**compared, "value": 0.75}
    method = {"confidence": 0.95, "episodes": 3, "scenarios": ["paper_s1", "paper_s2"]}
    return {"method": method, "groups": groups}


def test_figures_as_cells():
    assert figure_text("leak_rate", 0.25) == "25%"
    assert figure_text("return", 4.256) == "4.26"
    assert figure_text("steps_to_clear", math.nan) == "-"
    table = figures_table("title", {"heuristic": SUMMARY})
    assert [c.header for c in table.columns][:2] == ["commander", "elimination rate"]
    assert [c.justify for c in table.columns[:2]] == ["left", "right"]
    assert table.rows == [["heuristic", "50%", "25%", "0%", "-", "4.26", "1.00"]]


def test_intervals_as_cells():
    assert interval_text({"iqm": 0.5, "ci": [0.25, 0.75]}, percent=True) == "50% [25-75]"
    assert interval_text({"value": 1.0, "ci": [0.5, 1.5]}, percent=False) == "1.00 [0.50, 1.50]"
    assert interval_text({"mean": None, "ci": [None, None]}, percent=False) == "-"


def test_aggregate_tables_with_and_without_a_baseline():
    (alone,) = aggregate_tables(_aggregate(with_baseline=False))
    assert alone.title.startswith("IQM [95% interval] over runs, 3 episodes each on paper_s1")
    assert alone.rows[0][:3] == ["runs", "2", "50% [25-75]"]
    assert all(column.no_wrap for column in alone.columns[2:])
    _, comparison = aggregate_tables(_aggregate(with_baseline=True))
    assert comparison.title == "against heuristic (95% intervals)"
    assert [c.header for c in comparison.columns] == [
        "commander",
        "return - heuristic",
        "P(return > heuristic)",
    ]
    assert comparison.rows == [["runs", "1.00 [0.50, 1.50]", "0.75 [0.50, 1.50]"]]
    assert aggregate_tables({}) == []


def test_scenario_figures_from_evaluation_metrics():
    metrics = {"eval/a/return": 1.0, "eval/b/return": 2.0, "eval/return": 1.5}
    rows = scenario_figures({"TD3": metrics, "heuristic": metrics}, ["a", "b"])
    assert list(rows) == ["a: TD3", "a: heuristic", "b: TD3", "b: heuristic"]
    assert rows["b: TD3"] == {"return": 2.0}


def test_text_table_alignment():
    table = text_table("t", ["name", "x"], left=["name"], no_wrap=True)
    assert [(c.justify, c.no_wrap) for c in table.columns] == [("left", False), ("right", True)]
