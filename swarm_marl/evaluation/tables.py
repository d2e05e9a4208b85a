"""Evaluation figures as text tables: titles, column headers and cell text, ready for a
renderer (the CLI draws them with rich). Cells are plain text; a renderer escapes them."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

FIGURE_COLUMNS = ("elimination_rate", "leak_rate", "clear_rate", "steps_to_clear", "return", "lost")
"""The summary figures of a figures table, in column order."""
AGGREGATE_COLUMNS = ("elimination_rate", "leak_rate", "clear_rate", "steps_to_clear", "return")
"""The aggregate table's metrics (the JSON output has `lost` too)."""


@dataclass
class Column:
    header: str
    justify: Literal["left", "right"] = "right"
    no_wrap: bool = False


@dataclass
class TextTable:
    """A titled table of text cells: one list of strings per row, one per column."""

    title: str
    columns: list[Column]
    rows: list[list[str]] = field(default_factory=list)

    def add_row(self, *cells: str) -> None:
        self.rows.append(list(cells))


def text_table(
    title: str, headers: Iterable[str], left: Iterable[str] = (), no_wrap: bool = False
) -> TextTable:
    """An empty table; columns named in `left` are left-aligned, the others right."""
    left = set(left)
    columns = [
        Column(h, "left" if h in left else "right", no_wrap and h not in left) for h in headers
    ]
    return TextTable(title, columns)


def _header(metric: str) -> str:
    return metric.replace("_", " ")


def figure_text(metric: str, value: float) -> str:
    """A summary figure as a cell: rates in percent, the others with two decimals."""
    if math.isnan(value):
        return "-"
    return f"{value:.0%}" if metric.endswith("rate") else f"{value:.2f}"


def figures_table(title: str, rows: Mapping[str, Mapping[str, float]]) -> TextTable:
    """Summary figures (`EpisodeFigures.summary()`) per row name, e.g. per commander."""
    table = text_table(title, ["commander", *map(_header, FIGURE_COLUMNS)], left=["commander"])
    for name, summary in rows.items():
        table.add_row(name, *(figure_text(column, summary[column]) for column in FIGURE_COLUMNS))
    return table


def scenario_figures(
    evaluations: Mapping[str, Mapping[str, float]], scenarios: Iterable[str]
) -> dict[str, dict[str, float]]:
    """`"<scenario>: <who>"` -> figures, from evaluation metrics (`eval/<scenario>/<key>`)
    of several commanders (who -> metrics), scenario by scenario."""
    return {
        f"{name}: {who}": {
            key.split("/")[-1]: value
            for key, value in figures.items()
            if key.startswith(f"eval/{name}/")
        }
        for name in scenarios
        for who, figures in evaluations.items()
    }


def interval_text(estimate: Mapping[str, Any], percent: bool) -> str:
    """`value [low, high]` of an aggregate estimate (its IQM, value or mean)."""
    value = next(estimate[key] for key in ("iqm", "value", "mean") if key in estimate)
    (low, high) = estimate["ci"]
    if value is None or math.isnan(value):
        return "-"
    if percent:
        return f"{100 * value:.0f}% [{100 * low:.0f}-{100 * high:.0f}]"
    return f"{value:.2f} [{low:.2f}, {high:.2f}]"


def aggregate_title(aggregate: Mapping[str, Any]) -> str:
    method = aggregate["method"]
    return (
        f"IQM [{method['confidence']:.0%} interval] over runs, {method['episodes']} episodes "
        f"each on {', '.join(method['scenarios'])} (stratified bootstrap)"
    )


def aggregate_table(aggregate: Mapping[str, Any]) -> TextTable:
    """IQM [interval] per group and metric (steps to clear: the mean of cleared episodes)."""
    headers = ["commander", "runs", *map(_header, AGGREGATE_COLUMNS)]
    table = text_table(aggregate_title(aggregate), headers, left=["commander"])
    for column in table.columns[2:]:
        column.no_wrap = True
    for name, group in aggregate["groups"].items():
        cells = [
            interval_text(group["metrics"][column], column.endswith("rate"))
            for column in AGGREGATE_COLUMNS
        ]
        table.add_row(name, str(group["runs"]), *cells)
    return table


def comparison_table(aggregate: Mapping[str, Any]) -> TextTable | None:
    """Each group against the baseline: the return IQM's difference and P(return >
    baseline), with intervals; None without a baseline."""
    groups = {name: g for name, g in aggregate["groups"].items() if "difference" in g}
    if not groups:
        return None
    first = next(iter(groups.values()))["difference"]
    metric, over = first["metric"], first["over"]
    title = f"against {over} ({aggregate['method']['confidence']:.0%} intervals)"
    headers = ["commander", f"{metric} - {over}", f"P({metric} > {over})"]
    table = text_table(title, headers, left=["commander"], no_wrap=True)
    for name, group in groups.items():
        table.add_row(
            name,
            interval_text(group["difference"], False),
            interval_text(group["probability_of_improvement"], False),
        )
    return table


def aggregate_tables(aggregate: Mapping[str, Any]) -> list[TextTable]:
    """The aggregate table, then the comparison with the baseline where there is one
    (nothing for an aggregate without groups)."""
    if not aggregate.get("groups"):
        return []
    comparison = comparison_table(aggregate)
    return [aggregate_table(aggregate), *([comparison] if comparison is not None else [])]


__all__ = [
    "Column",
    "TextTable",
    "aggregate_table",
    "aggregate_tables",
    "comparison_table",
    "figures_table",
    "interval_text",
    "scenario_figures",
    "text_table",
]
