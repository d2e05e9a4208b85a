"""The statistics of `experiments/robustness.py` (the self-play robustness table)."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_marl.config import ConfigError
from swarm_marl.sides import HeuristicCommander
from tests.conftest import experiment_script


def _script():
    return experiment_script("robustness")


def test_strongest_attacker_interval_keeps_the_seeds_and_resamples_their_episodes():
    robustness = _script()
    constant = [np.full(8, 40.0), np.full(8, 20.0), np.full(8, 30.0)]
    assert robustness.strongest_ci(constant) == [20.0, 20.0]
    # seed 0 varies: a resample's seed-0 mean is 10, 20 or 30; seed 1 always 25
    scores = [np.array([10.0, 30.0]), np.full(2, 25.0)]
    assert robustness.strongest_ci(scores) == [10.0, 25.0]


def test_mean_over_seeds_of_identical_seeds_is_their_mean():
    robustness = _script()
    assert robustness.mean_over_seeds_ci([np.full(4, 7.0)] * 3) == [7.0, 7.0]
    # seeds resampled: three seeds at 0, 10 and 20 give intervals wider than one seed's
    low, high = robustness.mean_over_seeds_ci([np.full(4, v) for v in (0.0, 10.0, 20.0)])
    assert 0.0 <= low < 10.0 < high <= 20.0


def test_differences_of_constant_commanders_are_exact():
    robustness = _script()
    later = [np.full(4, 40.0), np.full(4, 36.0)]
    first = [np.full(4, 30.0), np.full(4, 22.0)]
    mean, strongest = robustness.difference_cis(later, first)
    assert strongest == [14.0, 14.0]  # 36 - 22
    assert 6.0 <= mean[0] < 12.0 < mean[1] <= 18.0  # seeds resampled on both sides


def test_report_rows_carry_every_figure():
    robustness = _script()
    entry = {
        "vs_best_responses": {"mean": 30.0, "ci95": [28.0, 32.0]},
        "vs_strongest_best_response": {"seed": 1, "return": 25.0, "ci95": [24.0, 26.0]},
        "rows": {
            "scripted:direct": {"return": 45.0, "minus_heuristic": {"mean": -1.0, "ci95": [-2, 0]}},
            "best_response:1": {"return": 25.0, "heuristic_return": 44.0},
        },
        "heuristic_vs_best_responses": {"mean": 44.0, "ci95": [43.0, 45.0]},
    }
    report = {"scenario": "paper_s1", "episodes": 64, "eval_seed": 12345, "frames": 24000}
    report.update(overrides=["reward.exited=1.0"], commanders={"a": entry})
    report["heuristic"] = {"scripted:direct": {"return": 46.0}}
    report["differences"] = {}
    rows = robustness.result_rows(report)
    by_key = {(r["commander"], r["opponent"], r["statistic"]): r for r in rows}
    assert by_key["a", "fresh attackers, mean over seeds", "return"]["value_ci95_low"] == 28.0
    assert by_key["a", "strongest fresh attacker (seed 1)", "return"]["value"] == 25.0
    assert by_key["a", "scripted:direct", "return minus heuristic"]["value"] == -1.0
    assert by_key["heuristic", "scripted:direct", "return"]["value"] == 46.0
    assert by_key["a", "best_response:1", "heuristic's return"]["value"] == 44.0
    cross = by_key["a", "fresh attackers, mean over seeds", "heuristic's return"]
    assert (cross["value"], cross["value_ci95_high"]) == (44.0, 45.0)
    assert {r["overrides"] for r in rows} == {"reward.exited=1.0"}


def test_a_reference_commander_is_taken_by_its_driver_spec():
    robustness = _script()
    agent, spec = robustness.commander_of("scripted:heuristic")
    assert isinstance(agent, HeuristicCommander) and spec == "scripted:heuristic"
    with pytest.raises(ConfigError, match="expected one of scripted:heuristic, scripted:random"):
        robustness.commander_of("scripted:direct")
