"""`swarm_marl.train.multiseed`: planning a job and what it does with each seed's folder
(training itself: tests/test_cli_multiseed.py)."""

from __future__ import annotations

from swarm_marl.train.multiseed import plan_seeds, seed_mode


def test_plan_gives_one_config_per_seed(tmp_path):
    job = plan_seeds("quick", "td3_small", ["seed=5"], count=3, run_dir=tmp_path / "job")
    assert job.seeds == [5, 6, 7] and job.base.seed == 5
    assert [config.seed for config in job.configs.values()] == [5, 6, 7]
    assert job.folder(6) == tmp_path / "job" / "seed6"


def test_seed_modes_without_a_checkpoint(tmp_path):
    assert seed_mode(tmp_path / "missing", 128) == "new"
    assert seed_mode(tmp_path, 128) == "new"  # an empty folder holds no run
    (tmp_path / "metrics.csv").write_text("")
    assert seed_mode(tmp_path, 128) == "restart"  # stopped before its first checkpoint
