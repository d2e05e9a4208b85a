"""`experiments/selfplay_trust.py collect`: result tables and the figure from run folders."""

from __future__ import annotations

import csv
import json

import pytest
import yaml

from tests.conftest import experiment_script

EXPLOITABILITY = """\
generation,role,source,best_response,frames,value,meta_value,gain,gain_ci_low,gain_ci_high
0,commander,table,commander/g000,,1.0,1.0,0.0,-0.1,0.1
0,commander,bound,,,,1.0,0.0,0.0,0.1
0,adversary,bound,,,,1.0,2.0,1.5,2.5
0,nash_conv,bound,,,,1.0,2.0,1.5,2.6
1,commander,fresh,exploit/g001-commander,100,1.5,1.0,0.5,0.2,0.8
1,commander,bound,,100,,1.0,0.5,0.2,0.8
1,adversary,bound,,100,,1.0,1.0,0.5,1.5
1,nash_conv,bound,,100,,1.0,1.5,0.9,2.1
"""


def fake_run(folder, generations=2, seed_gain=0.0):
    (folder / "meta").mkdir(parents=True)
    (folder / "config.yaml").write_text(yaml.safe_dump({"generations": generations}))
    text = EXPLOITABILITY.replace("1.5,0.9,2.1", f"{1.5 + seed_gain},0.9,3.0")
    (folder / "exploitability.csv").write_text(text)
    report = {"generation": generations - 1, "commander": {"fresh": {}}}
    (folder / "exploitability.json").write_text(json.dumps(report))
    for g in range(generations):
        meta = {
            "generation": g,
            "value": 1.0,
            "value_without_anchors": None if g == 0 else 2.0,
            "anchors": ["scripted:direct"],
            "adversary_mixture": {"scripted:direct": 0.25, "adversary/g001": 0.75},
        }
        (folder / "meta" / f"g{g:03d}.json").write_text(json.dumps(meta))
        pool = folder / "pool" / "commander"
        pool.mkdir(parents=True, exist_ok=True)
        info = {"generation": g, "budget_frames": 1000}
        (pool / f"g{g:03d}.json").write_text(json.dumps(info))


def test_collect_writes_the_tables_and_the_figure(tmp_path, monkeypatch):
    script = experiment_script("selfplay_trust")
    runs = tmp_path / "runs" / "full"
    for seed, gain in ((0, 0.0), (1, 1.0)):
        fake_run(runs / f"psro-s{seed}", seed_gain=gain)
    fake_run(runs / "league-s0")
    out = tmp_path / "results"
    monkeypatch.setattr(script, "OUT", out)
    assert script.main(["collect", "--runs", str(runs.parent)]) == 0
    with open(out / "final.csv", newline="") as handle:
        final = {(r["method"], r["figure"]): r for r in csv.DictReader(handle)}
    psro = final[("psro", "nash_conv lower bound")]
    assert psro["seeds"] == "2" and float(psro["mean_over_seeds"]) == pytest.approx(2.0)
    assert float(psro["mean_over_seeds_ci95_low"]) == pytest.approx(1.5)
    assert float(psro["mean_over_seeds_ci95_high"]) == 2.5
    assert psro["per_seed"] == "1.5 2.5"
    assert final[("league", "nash_conv lower bound")]["seeds"] == "1"
    assert float(final[("psro", "meta value")]["mean_over_seeds"]) == 1.0
    assert float(final[("psro", "meta value without anchors")]["mean_over_seeds"]) == 2.0
    assert list(final)[:3] == [
        ("league", "nash_conv lower bound"),
        ("league", "commander fresh gain"),
        ("league", "commander lower bound"),
    ]
    with open(out / "meta_values.csv", newline="") as handle:
        values = list(csv.DictReader(handle))
    assert len(values) == 6 and float(values[1]["anchor_share"]) == 0.25
    with open(out / "nash_conv.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert {r["training_frames_so_far"] for r in rows} == {"1000", "2000"}
    assert (out / "nash_conv.png").stat().st_size > 1000
