"""`swarm-marl bench scale`: engine cost per swarm size, on tiny settings (no timed asserts)."""

from __future__ import annotations

import json
import math

import pytest
import torch

from swarm_marl.bench import BenchOptions, bench_report, benchmark_scale, scale_family
from swarm_marl.cli import main

pytestmark = pytest.mark.slow  # benchmark rows


def test_scale_family_lists_the_shipped_sizes():
    family = scale_family()
    assert {"paper_s1", "paper_s2", "flank"} <= set(family)
    for base, sizes in family.items():
        assert sizes[1] == base
        assert {10, 100} <= set(sizes), base


def test_scale_rows_for_both_backends_with_per_unit_cost_and_memory():
    rows = benchmark_scale(["paper_s1"], scales=[1, 10], sizes=[1, 2], steps=1, isolate=False)
    assert [(r.scale, r.num_envs, r.backend) for r in rows] == [
        (scale, b, backend) for scale in (1, 10) for b in (1, 2) for backend in ("numba", "torch")
    ]
    for row in rows:
        assert not row.refused and row.steps == 1
        assert row.units == (150 if row.scale == 1 else 1500)
        assert math.isfinite(row.ms_per_step) and row.ms_per_step > 0
        assert row.env_steps_per_second > 0 and row.us_per_unit_step > 0
        assert row.memory_mib >= 0 and row.estimate_mib > 0


def test_scale_reports_sizes_the_memory_guard_refuses(monkeypatch):
    monkeypatch.setenv("SWARM_MARL_MEMORY_LIMIT_GB", "0.01")
    (row,) = benchmark_scale(
        ["paper_s1"], scales=[1], sizes=[1], backends=["numba"], steps=1, isolate=False
    )
    assert row.refused and row.steps == 0


def test_scale_rejects_an_unknown_family():
    with pytest.raises(ValueError, match="no scale family"):
        benchmark_scale(["paper_s9"], steps=1)


def test_bench_scale_command_prints_the_table_of_isolated_rows(capsys, monkeypatch):
    from swarm_marl.bench import scale

    rows = []
    isolated = scale._isolated_scale_case

    def spy(case):
        rows.append(isolated(case))
        return rows[-1]

    monkeypatch.setattr(scale, "_isolated_scale_case", spy)
    argv = ["bench", "scale", "--families", "paper_s2", "--scales", "10", "--scale-sizes", "2"]
    assert main([*argv, "--steps", "1", "--backends", "numba"]) == 0
    out = capsys.readouterr().out
    assert "engine cost per swarm size" in out and "paper_s2" in out and "µs/unit-step" in out
    (row,) = rows  # measured in a process of its own
    assert row.units == 1000 and row.steps == 1 and row.ms_per_step > 0
    assert row.memory_mib > 0  # a fresh process: the engine's own allocations show


def test_torchrl_rows_run_with_the_stated_torch_threads_and_restore_them():
    from swarm_marl.bench import benchmark_torchrl, default_torch_threads

    before = torch.get_num_threads()
    (row,) = benchmark_torchrl(sizes=[2], steps=1, backend="numba")
    assert row.torch_threads == default_torch_threads("numba") == 1
    (row,) = benchmark_torchrl(sizes=[2], steps=1, backend="torch", threads=1)
    assert row.torch_threads == 1 and row.env_steps_per_second > 0
    assert torch.get_num_threads() == before


def test_bench_report_starts_with_the_header_and_rejects_unknown_targets(monkeypatch):
    import swarm_marl.bench.compile_time as compile_time

    monkeypatch.setattr(compile_time, "_FIRST_STEP", "print(0.5)")
    blocks = list(bench_report(["compile"], BenchOptions()))
    assert blocks[0].startswith("torch ") and "0.5 s compiling into an empty cache" in blocks[1]
    with pytest.raises(ValueError, match="unknown target"):
        list(bench_report(["nothing"], BenchOptions()))


def test_bench_train_json_has_quiet_and_contended_per_preset(capsys, monkeypatch):
    # one measurement in this process, relabelled for the four cases (the child process
    # and the competing one are the next test's): the JSON's layout is what is checked here
    import dataclasses

    from swarm_marl.bench import train as bench_train

    measured = []

    def in_process(agent, seconds, device, policy, condition):
        if not measured:
            measured.append(bench_train.measure_learner(agent, seconds, device, collect_batches=1))
        return dataclasses.replace(measured[0], policy=policy, condition=condition)

    monkeypatch.setattr(bench_train, "_measure_in_child", in_process)
    argv = ["bench", "train", "--agents", "td3_small", "--seconds", "0.1", "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    entry = summary["td3_small"]
    for part in (entry, entry["torch_default"]):
        for condition in ("quiet", "contended"):
            figures = part[condition]
            assert (
                figures["condition"] == condition
                and figures["updates"] >= figures["updates_per_batch"]
            )
            assert figures["updates_per_s"] > 0 and figures["env_frames_per_s"] > 0
            assert figures["samples_per_s"] == figures["updates_per_s"] * 256
        assert part["contended_over_quiet"] > 0
    assert (
        entry["quiet"]["policy"] == "passive"
        and entry["torch_default"]["quiet"]["policy"] == "torch"
    )


def test_bench_train_table_and_one_line_errors(capsys):
    argv = ["bench", "train", "--agents", "td3_small", "--seconds", "0.1"]
    # a child process beside a competing one: the whole path of a contended row
    assert main([*argv, "--policies", "passive", "--conditions", "contended"]) == 0
    out = capsys.readouterr().out
    assert "TD3 learner on paper_s1" in out and "passive (" in out and "env frames/s" in out
    assert "contended" in out
    assert main(["bench", "engine", "--json"]) == 2
    assert "only with the train target" in capsys.readouterr().out
    assert main(["bench", "train", "--agents", "td3_nosuch"]) == 2
    assert "td3_nosuch" in capsys.readouterr().out


def test_steps_sets_the_env_rows_and_each_target_keeps_its_default_without_it(monkeypatch):
    from swarm_marl.bench import EnvBenchRow, tables

    seen = []

    def pettingzoo(scenario, actions="random", **kwargs):
        seen.append(("pettingzoo", kwargs.get("steps")))
        return [EnvBenchRow(name, 1, 1, 1.0) for name in ("numba", "paper pipeline")]

    def torchrl(scenario, sizes, steps=0, **kwargs):
        seen.append(("torchrl", steps))
        return [EnvBenchRow("numba", 1, 1, 1.0, 0.0, 1)]

    monkeypatch.setattr(tables, "benchmark_pettingzoo", pettingzoo)
    monkeypatch.setattr(tables, "benchmark_torchrl", torchrl)
    list(tables.env_report(BenchOptions(steps=3, env_sizes=[1], backends=["numba"])))
    list(tables.env_report(BenchOptions(env_sizes=[1], backends=["numba"])))
    assert seen == [("pettingzoo", 3), ("torchrl", 3), ("pettingzoo", None), ("torchrl", 0)]
