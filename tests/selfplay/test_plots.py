"""Self-play figures are written as PNG files, atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarm_marl.selfplay.payoff import PayoffEntry, PayoffTable
from swarm_marl.selfplay.plots import nash_plot, payoff_heatmap, ratings_plot
from swarm_marl.selfplay.solvers import nash

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def assert_png(path: Path) -> None:
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    assert sorted(item.name for item in path.parent.iterdir()) == [path.name]


def filled_table(folder: Path, commanders: list[str], adversaries: list[str]) -> PayoffTable:
    rng = np.random.default_rng(0)
    entries = [
        PayoffEntry.with_normal_interval(
            commander, adversary, 4, float(rng.normal()), 0.3, 0.5, 0.1
        )
        for commander in commanders
        for adversary in adversaries
        if (commander, adversary) != (commanders[0], adversaries[-1])  # one pair missing
    ]
    return PayoffTable(folder / "table").merge(entries)


@pytest.mark.parametrize("size", [3, 20], ids=["annotated", "large"])
def test_payoff_heatmap_writes_png(tmp_path: Path, size: int) -> None:
    commanders = [f"commander_g{index:03d}" for index in range(size)]
    adversaries = [f"adversary_g{index:03d}" for index in range(size)]
    anchors = ["scripted:direct", "scripted:waves"]
    table = filled_table(tmp_path, commanders, adversaries + anchors)
    out = payoff_heatmap(
        table, commanders, adversaries, tmp_path / "plots" / "payoff.png", adversary_anchors=anchors
    )
    assert_png(out)
    rates = payoff_heatmap(
        table, commanders, adversaries, tmp_path / "rates" / "leak.png", field="leak_rate"
    )
    assert_png(rates)


def test_nash_plot_writes_png(tmp_path: Path) -> None:
    history = []
    rng = np.random.default_rng(2)
    for generation in range(1, 5):
        payoff = rng.normal(size=(generation, generation))
        p, q, _ = nash(payoff)
        history.append(
            {
                "commander": {f"c{index}": weight for index, weight in enumerate(p)},
                "adversary": list(q),  # a plain sequence is read by index
            }
        )
    assert_png(nash_plot(history, tmp_path / "nash" / "nash.png"))
    assert_png(nash_plot(history[:1], tmp_path / "single" / "nash.png"))


def test_ratings_plot_writes_png(tmp_path: Path) -> None:
    history = [
        {"commander": {"c0": 0.0}, "adversary": {"a0": 0.0}},
        {"commander": {"c0": -40.0, "c1": 60.0}, "adversary": {"a0": 10.0, "a1": -30.0}},
        {"commander": {"c0": -80.0, "c1": 20.0, "c2": 90.0}, "adversary": {"a1": -5.0}},
    ]
    assert_png(ratings_plot(history, tmp_path / "ratings" / "ratings.png"))


def test_empty_history_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="empty"):
        nash_plot([], tmp_path / "nash.png")


def test_nash_plot_stacks_one_bar_per_generation_and_member(tmp_path: Path, monkeypatch) -> None:
    from matplotlib.axes import Axes

    calls = []
    original = Axes.bar

    def spy(self, x, height, *args, **kwargs):
        calls.append((list(x), list(height), list(kwargs["bottom"])))
        return original(self, x, height, *args, **kwargs)

    monkeypatch.setattr(Axes, "bar", spy)
    history = [
        {"commander": {"c0": 1.0}, "adversary": {"a0": 1.0}},
        {"commander": {"c0": 0.25, "c1": 0.75}, "adversary": {"a0": 1.0}},
    ]
    nash_plot(history, tmp_path / "nash.png")
    commander = [c for c in calls if len(c[1]) == 2][:2]
    assert commander[0] == ([0, 1], [1.0, 0.25], [0.0, 0.0])
    assert commander[1] == ([0, 1], [0.0, 0.75], [1.0, 0.25])  # stacked on c0
