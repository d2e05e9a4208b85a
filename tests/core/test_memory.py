"""Memory estimate and limit: too-large engines are refused before allocating."""

import pytest

from swarm_marl import SwarmEngagement
from swarm_marl.config import ConfigError, load_scenario
from swarm_marl.core.memory import (
    MEMORY_LIMIT_ENV,
    check_memory,
    estimate_step_bytes,
    memory_limit_bytes,
)

GB = 1e9


def test_estimate_grows_with_envs_units_pairs_and_substeps():
    base = estimate_step_bytes(64, 100, 50, 10)
    assert estimate_step_bytes(128, 100, 50, 10) > base
    assert estimate_step_bytes(64, 200, 50, 10) > base
    assert estimate_step_bytes(64, 100, 50, 20) > base
    # the pair term dominates for big swarms: doubling both sides roughly quadruples it
    ratio = estimate_step_bytes(1, 8000, 8000, 10) / estimate_step_bytes(1, 4000, 4000, 10)
    assert 3.5 < ratio < 4.0


def test_documented_sizes_fit_in_8_gb(monkeypatch):
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "8")
    benchmark = load_scenario("paper_s1")  # 100 vs 50
    check_memory(benchmark, 4096, "cpu")
    assert estimate_step_bytes(4096, 100, 50, 10) < 3 * GB
    big = load_scenario(
        "paper_s1", ["commander.spawn.0.count=10000", "adversary.spawn.0.count=5000"]
    )
    check_memory(big, 1, "cpu")
    assert estimate_step_bytes(1, 10_000, 5_000, 10) < 6 * GB


def _three_groups_of(count: int) -> dict:
    group = {"count": count, "mean": [0.0, 0.0, 0.0, 100.0, 0.0]}
    return {
        "commander.spawn": [group] * 3,
        "adversary.spawn": [group] * 3,
    }


def test_too_many_units_are_refused_before_allocating(monkeypatch):
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "64")
    with pytest.raises(ConfigError) as info:
        SwarmEngagement("paper_s1", num_envs=1, overrides=_three_groups_of(10_000), backend="torch")
    text = str(info.value)
    assert "num_envs=1 with 30000 controlled vs 30000 adversary units" in text
    assert "needs about 104.5 GB, over the limit of 64.0 GB" in text
    assert MEMORY_LIMIT_ENV in text


def test_the_numba_backend_is_not_charged_for_a_dense_pair_pass(monkeypatch):
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "1")
    assert estimate_step_bytes(1, 30_000, 30_000, 10, dense_pairs=False) < 0.1 * GB
    engine = SwarmEngagement("paper_s1", num_envs=1, overrides=_three_groups_of(10_000))
    assert engine.backend == "numba"  # 30,000 vs 30,000: refused with torch, fine here
    with pytest.raises(ConfigError, match=r"over the limit of 1\.0 GB"):
        SwarmEngagement("paper_s1", num_envs=100_000)  # units alone still count


def test_too_many_envs_are_refused(monkeypatch):
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "1")
    with pytest.raises(ConfigError, match=r"num_envs=100000 with 100 controlled vs 50 adversary"):
        SwarmEngagement("paper_s1", num_envs=100_000)
    SwarmEngagement("paper_s1", num_envs=2)  # small engines stay well under


def test_limit_from_the_environment_variable(monkeypatch):
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "2.5")
    assert memory_limit_bytes("cpu") == int(2.5 * GB)
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "off")
    assert memory_limit_bytes("cpu") is None
    check_memory(load_scenario("paper_s1"), 10**9, "cpu")  # no limit: nothing refused
    for bad in ("-1", "0", "lots", "nan", "inf"):
        monkeypatch.setenv(MEMORY_LIMIT_ENV, bad)
        with pytest.raises(ConfigError, match=rf"{MEMORY_LIMIT_ENV}=.*positive number"):
            memory_limit_bytes("cpu")


def test_default_limit_is_a_fraction_of_the_machine(monkeypatch):
    monkeypatch.delenv(MEMORY_LIMIT_ENV, raising=False)
    limit = memory_limit_bytes("cpu")
    assert limit is None or limit > 0.5 * GB
