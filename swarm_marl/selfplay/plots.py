"""Self-play figures: payoff heatmap, mixtures, ratings and exploitability over generations.

`run_plots` draws them for a self-play run folder from its payoff table and the
`meta/gNNN.json` records so far: `payoff.png`, `nash.png` (each role's meta-strategy over
its whole strategy set, anchors included), `training.png` (the mixture each generation's
best responses trained against, as the pool driver played it) and `ratings.png`;
`exploitability_plot` draws `exploitability.png` from `exploitability.csv`.

Figures are drawn on a private ``Figure`` with the Agg canvas (no pyplot state, safe in
worker processes) and written atomically as PNG.

``history`` arguments are one record per generation, oldest first, each mapping a role
(``"commander"``, ``"adversary"``, ...) to ``{policy name: value}``; a plain sequence of
values is read as ``{"0": v0, "1": v1, ...}``. Policies appear in the order they first
show up; a policy absent from a generation has weight 0 (Nash) or no point (ratings).
"""

from __future__ import annotations

import io
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize, TwoSlopeNorm
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from swarm_marl.core.sides import SIDES
from swarm_marl.files import atomic_write_bytes
from swarm_marl.selfplay.payoff import PayoffTable

RoleValues = Mapping[str, float] | Sequence[float]
History = Sequence[Mapping[str, RoleValues]]

DPI = 120
ANNOTATE_MAX_CELLS = 12  # annotate heatmap values when both sides have at most this many
LEGEND_MAX_ENTRIES = 12  # beyond this a legend hides the plot
MAX_TICK_LABELS = 40  # heatmap names per axis before they are thinned out
MAX_INCHES = 16.0  # heatmap side cap, so a pool of hundreds stays a readable file
RATE_FIELDS = ("elimination_rate", "leak_rate")


def _save(figure: Figure, out_path: str | Path) -> Path:
    FigureCanvasAgg(figure)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=DPI)
    return atomic_write_bytes(out_path, buffer.getvalue())


def _as_mapping(values: RoleValues) -> Mapping[str, float]:
    if isinstance(values, Mapping):
        return values
    return {str(index): float(value) for index, value in enumerate(values)}


def _series(history: History) -> dict[str, tuple[list[str], np.ndarray]]:
    """Per role: policy names (first-seen order) and values ``(generations, policies)``."""
    if not history:
        raise ValueError("history is empty: need at least one generation")
    roles = list(dict.fromkeys(role for record in history for role in record))
    series: dict[str, tuple[list[str], np.ndarray]] = {}
    for role in roles:
        records = [_as_mapping(record.get(role, {})) for record in history]
        names = list(dict.fromkeys(name for record in records for name in record))
        values = np.full((len(history), len(names)), np.nan)
        for generation, record in enumerate(records):
            for column, name in enumerate(names):
                if name in record:
                    values[generation, column] = float(record[name])
        series[role] = (names, values)
    return series


def _tick_positions(count: int) -> list[int]:
    """Every index, or every k-th (always including the last) when there are too many."""
    stride = max(1, -(-count // MAX_TICK_LABELS))
    positions = list(range(0, count, stride))
    if positions[-1] != count - 1:
        positions.append(count - 1)
    return positions


def payoff_heatmap(
    table: PayoffTable,
    commanders: Sequence[str],
    adversaries: Sequence[str],
    out_path: str | Path,
    *,
    commander_anchors: Sequence[str] = (),
    adversary_anchors: Sequence[str] = (),
    field: str = "mean_return",
    title: str | None = None,
) -> Path:
    """Heatmap of ``field`` for commanders (rows) against adversaries (columns).

    ``commanders`` and ``adversaries`` are the learned pools in generation order; scripted
    anchors follow as extra rows / columns after a divider. Missing pairs are grey.
    Values are written in the cells when both sides have at most
    ``ANNOTATE_MAX_CELLS`` entries. Returns are on a diverging scale centred at 0.
    """
    rows = [*commanders, *commander_anchors]
    cols = [*adversaries, *adversary_anchors]
    if not rows or not cols:
        raise ValueError("need at least one commander and one adversary to plot")
    values = table.matrix(rows, cols, field)
    finite = values[np.isfinite(values)]

    if field in RATE_FIELDS:
        norm: Normalize = Normalize(vmin=0.0, vmax=1.0)
        cmap_name = "viridis"
    else:
        bound = float(np.max(np.abs(finite))) if finite.size else 1.0
        bound = bound if bound > 0.0 else 1.0
        norm = TwoSlopeNorm(vcenter=0.0, vmin=-bound, vmax=bound)
        cmap_name = "RdBu"

    cmap = colormaps[cmap_name].with_extremes(bad="0.85")

    size = (
        min(MAX_INCHES, max(5.5, 2.5 + 0.45 * len(cols))),
        min(MAX_INCHES, max(3.5, 1.5 + 0.4 * len(rows))),
    )
    figure = Figure(figsize=size, layout="constrained")
    axes = figure.add_subplot()
    image = axes.imshow(np.ma.masked_invalid(values), cmap=cmap, norm=norm, aspect="auto")
    figure.colorbar(image, ax=axes, label=field.replace("_", " "))

    col_ticks, row_ticks = _tick_positions(len(cols)), _tick_positions(len(rows))
    axes.set_xticks(col_ticks, [cols[i] for i in col_ticks], rotation=60, ha="right", fontsize=7)
    axes.set_yticks(row_ticks, [rows[i] for i in row_ticks], fontsize=7)
    axes.set_xlabel("adversary" + (" | scripted anchors" if adversary_anchors else ""))
    axes.set_ylabel("commander" + (" | scripted anchors" if commander_anchors else ""))
    if adversary_anchors and adversaries:
        axes.axvline(len(adversaries) - 0.5, color="black", linewidth=1.5)
    if commander_anchors and commanders:
        axes.axhline(len(commanders) - 0.5, color="black", linewidth=1.5)

    if max(len(rows), len(cols)) <= ANNOTATE_MAX_CELLS:
        for (row, col), value in np.ndenumerate(values):
            if not np.isfinite(value):
                continue
            shade = norm(value)
            colour = "white" if (shade < 0.2 or shade > 0.8) else "black"
            axes.text(col, row, f"{value:.2g}", ha="center", va="center", fontsize=7, color=colour)
    axes.set_title(title or f"payoff: {field.replace('_', ' ')} (commander side)")
    return _save(figure, out_path)


def nash_plot(
    history: History,
    out_path: str | Path,
    *,
    title: str | None = None,
    label: str = "{role} mixture",
) -> Path:
    """Mixtures per role (or any key), one stacked bar per generation (one panel per key).

    Bars, not areas: a mixture exists only at the generations where it was solved.
    `label` formats each panel's axis label."""
    series = _series(history)
    figure = Figure(figsize=(7.0, 2.6 * len(series)), layout="constrained")
    panels = figure.subplots(len(series), 1, sharex=True, squeeze=False)[:, 0]
    generations = np.arange(len(history))
    for axes, (role, (names, weights)) in zip(panels, series.items(), strict=True):
        weights = np.nan_to_num(weights, nan=0.0)
        bottom = np.zeros(len(generations))
        for name, column in zip(names, weights.T, strict=True):
            axes.bar(generations, column, bottom=bottom, width=0.8, label=name, alpha=0.9)
            bottom += column
        axes.set_ylim(0.0, 1.0)
        axes.set_xlim(generations[0] - 0.5, max(generations[-1], 1) + 0.5)
        axes.set_ylabel(label.format(role=role), fontsize=8)
        if 0 < len(names) <= LEGEND_MAX_ENTRIES:
            axes.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=7, frameon=False)
    panels[-1].set_xlabel("generation")
    panels[-1].xaxis.set_major_locator(MaxNLocator(integer=True))
    panels[0].set_title(title or "meta-strategy per generation (anchors included)")
    return _save(figure, out_path)


def ratings_plot(history: History, out_path: str | Path, *, title: str | None = None) -> Path:
    """Ratings of each policy over generations, one panel per role, shared rating axis."""
    series = _series(history)
    figure = Figure(figsize=(7.0, 2.6 * len(series)), layout="constrained")
    panels = figure.subplots(len(series), 1, sharex=True, sharey=True, squeeze=False)[:, 0]
    generations = np.arange(len(history))
    for axes, (role, (names, ratings)) in zip(panels, series.items(), strict=True):
        for column, name in enumerate(names):
            axes.plot(generations, ratings[:, column], marker=".", linewidth=1.2, label=name)
        axes.axhline(0.0, color="0.6", linewidth=0.8)
        axes.set_ylabel(f"{role} rating")
        if 0 < len(names) <= LEGEND_MAX_ENTRIES:
            axes.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=7, frameon=False)
    panels[-1].set_xlabel("generation")
    panels[-1].xaxis.set_major_locator(MaxNLocator(integer=True))
    panels[0].set_title(title or "Bradley–Terry ratings (Elo scale) per generation")
    return _save(figure, out_path)


def exploitability_plot(
    rows: Sequence[Mapping[str, str]], out_path: str | Path, *, title: str | None = None
) -> Path:
    """Exploitability lower bounds per generation with their 95% intervals: one line per
    role and NashConv (`source == "bound"` rows of `exploitability.csv`), and the fresh
    best responses' gains as markers."""
    figure = Figure(figsize=(7.0, 3.6), layout="constrained")
    axes = figure.add_subplot()
    styles = {"commander": "tab:blue", "adversary": "tab:red", "nash_conv": "black"}
    for role, colour in styles.items():
        bound = [r for r in rows if r["role"] == role and r["source"] == "bound"]
        if not bound:
            continue
        generations = np.array([int(r["generation"]) for r in bound])
        gain = np.array([float(r["gain"]) for r in bound])
        low = np.array([float(r["gain_ci_low"]) for r in bound])
        high = np.array([float(r["gain_ci_high"]) for r in bound])
        name = "NashConv" if role == "nash_conv" else f"{role} bound"
        axes.plot(generations, gain, marker="o", color=colour, label=name, linewidth=1.5)
        axes.fill_between(generations, low, high, color=colour, alpha=0.15, linewidth=0)
        fresh = [r for r in rows if r["role"] == role and r["source"] == "fresh"]
        if fresh:
            axes.errorbar(
                [int(r["generation"]) for r in fresh],
                [float(r["gain"]) for r in fresh],
                yerr=[
                    [float(r["gain"]) - float(r["gain_ci_low"]) for r in fresh],
                    [float(r["gain_ci_high"]) - float(r["gain"]) for r in fresh],
                ],
                fmt="x",
                color=colour,
                capsize=3,
                label=f"{role} fresh best response ({fresh[0]['frames']} frames)",
            )
    axes.axhline(0.0, color="0.6", linewidth=0.8)
    axes.set_xlabel("generation")
    axes.set_ylabel("gain over the meta value (return)")
    axes.xaxis.set_major_locator(MaxNLocator(integer=True))
    axes.legend(fontsize=7, frameon=False)
    axes.set_title(title or "exploitability lower bounds (95% bootstrap intervals)")
    return _save(figure, out_path)


def _payoff_names(mixture: Mapping[str, float], role: str) -> dict[str, float]:
    """Pool-driver members (`g001.pt`, `scripted:x`) back to payoff names."""
    return {
        (name if name.startswith("scripted:") else f"{role}/{name.removesuffix('.pt')}"): w
        for name, w in mixture.items()
    }


def trained_against(folder: str | Path, generations: int) -> list[dict[str, dict[str, float]]]:
    """Per generation, the opponent mixture each best response (or league agent) trained
    against (payoff names), from the pool snapshots' metadata (`pool/<role>/gNNN*.json`)."""
    records: list[dict[str, dict[str, float]]] = []
    for generation in range(generations):
        record = {}
        for role in SIDES:
            opponents = "adversary" if role == "commander" else "commander"
            pool = Path(folder) / "pool" / role
            for info in sorted(pool.glob(f"g{generation:03d}*.json")):
                data = json.loads(info.read_text())
                if data.get("opponent_mixture"):
                    agent = (data.get("league_agent") or "").replace("_", " ")
                    label = f"{role} {agent}" if agent else f"{role} best response"
                    record[label] = _payoff_names(data["opponent_mixture"], opponents)
        records.append(record)
    return records


def run_plots(folder: str | Path, table: PayoffTable, history: Sequence[Mapping]) -> None:
    """A self-play run's figures from its meta records `history` (oldest first): the
    payoff heatmap of the last generation's strategy sets (anchors after a divider),
    meta-strategies, training mixtures and ratings per generation."""
    folder = Path(folder)
    last = history[-1]
    anchors = list(last.get("anchors", []))
    learned = [name for name in last["adversaries"] if name not in anchors]
    payoff_heatmap(
        table, last["commanders"], learned, folder / "payoff.png", adversary_anchors=anchors
    )
    nash_plot([{r: m[f"{r}_mixture"] for r in SIDES} for m in history], folder / "nash.png")
    trained = trained_against(folder, len(history))
    if any(trained):
        nash_plot(
            trained,
            folder / "training.png",
            title="opponents each generation's best responses trained against",
            label="{role}:\nopponents",
        )
    ratings_plot([m["ratings"] for m in history], folder / "ratings.png")
