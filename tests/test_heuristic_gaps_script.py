"""The statistics of `experiments/heuristic_gaps.py` (the heuristic comparison)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import experiment_script


def _script():
    return experiment_script("heuristic_gaps")


def test_summary_of_constant_commanders():
    gaps = _script()
    table = np.stack([np.full(16, -1.0), np.full(16, -3.0), np.full(16, -2.0), np.full(16, 5.0)])
    summary = gaps.summarise(table, draws=2000)
    assert [c["mean"] for c in summary["per_commander"]] == [-1.0, -3.0, -2.0, 5.0]
    assert summary["per_commander"][0]["ci95"] == [-1.0, -1.0]
    assert summary["mean"] == -0.25 and summary["iqm"] == -1.5  # IQM of -3, -2, -1, 5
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


def test_rows_per_attack_and_commander_then_pooled():
    gaps = _script()
    table = np.stack([np.full(8, -1.0), np.full(8, 1.0)])
    report = {"commanders": ["a.pt", "b.pt"], "overrides": [], "episodes": 4}
    report["eval_seeds"] = [12345, 777]
    report["attacks"] = {"direct": {"heuristic": 46.5, **gaps.summarise(table, draws=500)}}
    rows = gaps.result_rows(report)
    assert [(r["commander"], r["statistic"]) for r in rows] == [
        ("a.pt", "mean gap"),
        ("b.pt", "mean gap"),
        ("all commanders", "mean of the mean gaps"),
        ("all commanders", "IQM of the mean gaps"),
    ]
    assert rows[0]["gap"] == -1.0 and rows[0]["episodes"] == 8
    assert {r["eval_seeds"] for r in rows} == {"12345 777"}


def test_variants_get_no_pooled_rows_and_observed_specs_parse():
    gaps = _script()
    table = np.stack([np.full(8, -1.0), np.full(8, 1.0)])
    report = {"commanders": ["a", "b"], "overrides": [], "episodes": 4, "pooled": False}
    report["eval_seeds"] = [1]
    report["attacks"] = {"direct": {"heuristic": 46.5, **gaps.summarise(table, draws=500)}}
    assert [r["commander"] for r in gaps.result_rows(report)] == ["a", "b"]
    assert gaps.commander_from("heuristic:observed").exact == ()
    both = gaps.commander_from("heuristic:observed:exact=heading+speed")
    assert both.exact == ("heading", "speed")
    with pytest.raises(SystemExit, match="exact: unknown field"):
        gaps.commander_from("heuristic:observed:exact=headings")
    with pytest.raises(SystemExit, match=r"expected heuristic:observed\[:exact="):
        gaps.commander_from("heuristic:observed:heading")
