"""The statistics of `experiments/heuristic_gaps.py` (the README's heuristic comparison)."""

from __future__ import annotations

import numpy as np

from tests.conftest import experiment_script


def _script():
    return experiment_script("heuristic_gaps")


def test_iqm_averages_the_middle_half():
    gaps = _script()
    assert gaps.iqm(np.array([100.0, 1.0, 3.0, 2.0])) == 2.5
    assert gaps.iqm(np.array([5.0])) == 5.0
    rows = np.array([[0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 1000.0]])
    assert gaps.iqm(rows).tolist() == [35.0]  # 20, 30, 40, 50


def test_summary_of_constant_commanders():
    gaps = _script()
    table = np.stack([np.full(16, -1.0), np.full(16, -3.0), np.full(16, -2.0), np.full(16, 5.0)])
    summary = gaps.summarise(table, draws=2000)
    assert [c["mean"] for c in summary["per_commander"]] == [-1.0, -3.0, -2.0, 5.0]
    assert summary["per_commander"][0]["ci95"] == [-1.0, -1.0]
    assert summary["mean"] == -0.25 and summary["iqm"] == -1.5
    low, high = summary["mean_ci95"]
    assert -3.0 <= low < -0.25 < high <= 5.0  # commanders resampled, so the interval is wide
    assert -3.0 <= summary["iqm_ci95"][0] <= -1.5 <= summary["iqm_ci95"][1] <= 5.0


def test_paired_interval_shrinks_with_more_episodes():
    gaps = _script()
    rng = np.random.default_rng(0)
    few = gaps.summarise(rng.normal(-1.0, 2.0, (1, 32)), draws=4000)["per_commander"][0]
    many = gaps.summarise(rng.normal(-1.0, 2.0, (1, 512)), draws=4000)["per_commander"][0]
    width = lambda c: c["ci95"][1] - c["ci95"][0]  # noqa: E731
    assert width(many) < 0.5 * width(few)
    assert many["ci95"][0] < -1.0 < many["ci95"][1]
