"""The measurements of `swarm_marl.bench` under one module name, for code written against
it; new code imports them from `swarm_marl.bench` (they live in `bench.engine`,
`bench.stats`, `bench.env`, `bench.compile_time` and `bench.scale`)."""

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

__all__ = [
    "ACTION_MODES",
    "PETTINGZOO_CASES",
    "SCALE_FACTORS",
    "BenchActions",
    "EngineBenchResult",
    "EnvBenchRow",
    "ScaleBenchRow",
    "StatsBenchRow",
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
