"""Benchmarks behind `swarm-marl bench`: measurements and the tables that show them.

* `benchmark_engine` (`bench.engine`): the engine decision step under per-unit controls;
* `benchmark_stats` (`bench.stats`): GMM fits and k-means against scikit-learn;
* `benchmark_pettingzoo`, `benchmark_torchrl` (`bench.env`): the environment views;
* `benchmark_compile` (`bench.compile_time`): numba kernel compile time;
* `benchmark_scale` (`bench.scale`): engine cost per swarm size (`envs/scale/`);
* `bench_report` (`bench.tables`): all of them as text tables and notes.
"""

from swarm_marl.bench.compile_time import benchmark_compile
from swarm_marl.bench.engine import EngineBenchResult, benchmark_engine, worst_case_overrides
from swarm_marl.bench.env import (
    ACTION_MODES,
    PETTINGZOO_CASES,
    BenchActions,
    EnvBenchRow,
    benchmark_pettingzoo,
    benchmark_torchrl,
    default_torch_threads,
    torch_threads,
)
from swarm_marl.bench.scale import SCALE_FACTORS, ScaleBenchRow, benchmark_scale, scale_family
from swarm_marl.bench.stats import StatsBenchRow, benchmark_stats, random_blob_swarms
from swarm_marl.bench.tables import BENCH_ALL, BENCH_TARGETS, BenchOptions, bench_report

__all__ = [
    "ACTION_MODES",
    "BENCH_ALL",
    "BENCH_TARGETS",
    "PETTINGZOO_CASES",
    "SCALE_FACTORS",
    "BenchActions",
    "BenchOptions",
    "EngineBenchResult",
    "EnvBenchRow",
    "ScaleBenchRow",
    "StatsBenchRow",
    "bench_report",
    "benchmark_compile",
    "benchmark_engine",
    "benchmark_pettingzoo",
    "benchmark_scale",
    "benchmark_stats",
    "benchmark_torchrl",
    "default_torch_threads",
    "random_blob_swarms",
    "scale_family",
    "torch_threads",
    "worst_case_overrides",
]
