"""What `swarm-marl bench` shows: each target's measurements as text tables and notes.

`bench_report(targets, options)` yields, in order, the header line and then for each
target its tables (`TextTable`) and notes (str) as soon as they are measured; the CLI
draws the tables with rich and prints the notes.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass

import torch

from swarm_marl.bench.compile_time import benchmark_compile
from swarm_marl.bench.engine import benchmark_engine
from swarm_marl.bench.env import benchmark_pettingzoo, benchmark_torchrl
from swarm_marl.bench.scale import SCALE_FACTORS, benchmark_scale
from swarm_marl.bench.stats import benchmark_stats
from swarm_marl.bench.train import CONDITIONS, POLICIES, LearnerBenchRow, benchmark_train
from swarm_marl.evaluation.tables import TextTable, text_table
from swarm_marl.threads import POLICY as THREAD_POLICY

Block = TextTable | str
"""One thing a report shows: a table, or a line of text."""

PHASES = {  # engine timer phase -> column header
    "simulation": "sim",
    "dynamics": "dynamics",
    "contact search": "contacts",
    "contact resolution": "resolve",
    "leak search": "leaks",
    "bookkeeping": "books",
}


@dataclass
class BenchOptions:
    """The settings of every target (the `swarm-marl bench` flags)."""

    scenario: str = "paper_s1"
    sizes: Sequence[int] = (1, 64, 1024)  # engine rows: B
    steps: int | None = None  # measured steps per size (None: each target's default)
    worst_case: bool = False  # engine rows: also swarms that overlap for the whole run
    overrides: Sequence[str] = ()  # engine rows: scenario overrides
    stats_sizes: Sequence[int] = (1, 1024)
    env_sizes: Sequence[int] = (1, 64, 256, 1024, 4096)
    actions: str = "random"  # env rows: `BenchActions` mode
    torch_threads: int | None = None  # TorchRL rows (None: `default_torch_threads`)
    families: Sequence[str] = ()  # scale rows: base scenarios (empty: all)
    scales: Sequence[int] = SCALE_FACTORS
    scale_sizes: Sequence[int] = (1, 64)
    backends: Sequence[str] = ("numba", "torch")
    agents: Sequence[str] = ("td3_prior", "td3")  # train rows: agent presets
    seconds: float = 10.0  # train rows: timed updates per case
    device: str = "cpu"  # train rows and TorchRL env rows (not cpu: the torch backend only)
    policies: Sequence[str] = POLICIES  # train rows: thread policies
    conditions: Sequence[str] = CONDITIONS  # train rows


def header() -> str:
    return (
        f"torch {torch.__version__}, {torch.get_num_threads()} CPU threads "
        f"(thread policy: {THREAD_POLICY}); "
        "engine rows time engine.step_controls only (controllers apart)"
    )


def engine_report(options: BenchOptions) -> Iterator[Block]:
    table = text_table(
        "engine decision step: per-unit controls, 10 substeps",
        ("case", "B", "env-steps/s", "ms/step", "ctrl ms", *PHASES.values()),
        left=["case"],
    )
    for backend in options.backends:
        for worst in [False, True] if options.worst_case else [False]:
            results = benchmark_engine(
                options.scenario,
                options.sizes,
                options.steps,
                worst_case=worst,
                overrides=options.overrides,
                backend=backend,
            )
            for result in results:
                total = sum(result.phases.values()) or 1.0
                shares = [f"{100 * result.phases.get(n, 0.0) / total:.0f}%" for n in PHASES]
                table.add_row(
                    result.case,
                    str(result.num_envs),
                    f"{result.env_steps_per_second:,.0f}",
                    f"{result.ms_per_step:.2f}",
                    f"{1e3 * result.controller_seconds / result.steps:.2f}",
                    *shares,
                )
    yield table
    yield (
        "phase shares: the numba backend runs the whole simulation in one kernel call (sim); "
        "the torch backend's phases are dynamics to books."
    )


def stats_report(options: BenchOptions) -> Iterator[Block]:
    columns = ("statistic", "B", "numba ms", "torch ms", "sklearn ms", "numba/sklearn")
    columns += ("torch/sklearn", "sklearn ms, default threads", "fits/s numba")
    table = text_table(
        "swarm statistics on random 1-3 blob swarms of 100 units (best of runs)",
        columns,
        left=["statistic"],
    )
    for row in benchmark_stats(options.stats_sizes):
        note = (
            ""
            if row.sklearn_measured == row.num_envs
            else f" (x{row.num_envs // row.sklearn_measured})"
        )
        table.add_row(
            row.name,
            str(row.num_envs),
            f"{1e3 * row.numba_seconds:.3f}",
            f"{1e3 * row.torch_seconds:.2f}",
            f"{1e3 * row.sklearn_seconds:.1f}{note}",
            f"{row.speedup:.0f}x",
            f"{row.torch_speedup:.1f}x",
            f"{1e3 * row.sklearn_default_seconds:.1f}{note}",
            f"{row.num_envs / row.numba_seconds:,.0f}",
        )
    yield table
    yield (
        "sklearn columns: GaussianMixture / KMeans(n_init=1) looped over the batch, with one "
        "thread (the reference backend's setting, fastest at this size) and with scikit-learn's "
        "default threads; for large B the loop is timed on 64 swarms and scaled (xN)."
    )


def env_report(options: BenchOptions) -> Iterator[Block]:
    scenario, actions = options.scenario, options.actions
    steps = {} if options.steps is None else {"steps": options.steps}
    rows = benchmark_pettingzoo(scenario, actions=actions, **steps)
    table = text_table(
        f"PettingZoo step on {scenario} (B = 1, {actions} actions)",
        ("backend", "ms/step", "steps/s", "x paper pipeline"),
        left=["backend"],
    )
    paper = next(row for row in rows if row.name == "paper pipeline")
    for row in rows:
        table.add_row(
            row.name,
            f"{1e3 * row.seconds / row.steps:.3f}",
            f"{row.env_steps_per_second:,.0f}",
            f"{paper.seconds / row.seconds:.1f}x",
        )
    yield table
    yield (
        "paper pipeline: the torch engine with scikit-learn fitting every mixture and k-means "
        "single-threaded (numpy + scikit-learn, as in the paper, which reports 25 ms)."
    )
    table = text_table(
        f"native TorchRL env on {scenario}: full decision step, {actions} actions",
        ("backend", "torch threads", "B", "env-steps/s", "ms/step", "memory MiB"),
        left=["backend"],
    )
    on_cpu = options.device == "cpu"
    for backend in options.backends if on_cpu else ["torch"]:  # numba runs on the CPU
        for row in benchmark_torchrl(
            scenario,
            options.env_sizes,
            steps=options.steps or 0,
            actions=actions,
            backend=backend,
            threads=options.torch_threads,
            device=options.device,
        ):
            table.add_row(
                row.name,
                str(row.torch_threads),
                str(row.num_envs),
                f"{row.env_steps_per_second:,.0f}",
                f"{1e3 * row.seconds / row.steps:.2f}",
                f"{row.memory_mib:.0f}",
            )
    yield table
    yield (
        "memory: growth of the process's resident set while building and running. torch "
        "threads: torch's intra-op threads during the rows (default 1 beside the numba "
        "kernels, whose own threads use the cores; --torch-threads N to choose)."
    )


def compile_report(options: BenchOptions) -> Iterator[Block]:
    times = benchmark_compile(options.scenario)
    yield (
        f"numba kernels, fresh process to its first steps (B = 1 and 64): "
        f"{times['cold']:.1f} s compiling into an empty cache, {times['cached']:.1f} s "
        "with the cache it wrote (what every later process pays)"
    )


def scale_report(options: BenchOptions) -> Iterator[Block]:
    columns = ("scenario", "units", "backend", "B", "ms/step", "env-steps/s", "µs/unit-step")
    table = text_table(
        "engine cost per swarm size: full decision step, random group actions",
        (*columns, "memory MiB", "guard MiB"),
        left=["scenario", "backend"],
    )
    rows = benchmark_scale(
        options.families or None,
        options.scales,
        options.scale_sizes,
        options.backends,
        options.steps,
    )
    for row in rows:
        if row.refused:  # the memory guard's message names the limit
            table.add_row(row.scenario, "", row.backend, str(row.num_envs), "refused")
            continue
        table.add_row(
            row.scenario,
            f"{row.units:,}",
            row.backend,
            str(row.num_envs),
            f"{row.ms_per_step:.2f}",
            f"{row.env_steps_per_second:,.0f}",
            f"{row.us_per_unit_step:.3f}",
            f"{row.memory_mib:.0f}",
            f"{row.estimate_mib:.0f}",
        )
    yield table
    yield (
        "µs/unit-step: time per unit and environment step (flat when cost grows linearly "
        "with N); memory: peak resident set of the row's own process over its size before "
        "building the engine; guard: the engine's memory estimate; refused: over the guard's "
        "limit (SWARM_MARL_MEMORY_LIMIT_GB)."
    )


def train_report(options: BenchOptions) -> Iterator[Block]:
    table = text_table(
        f"TD3 learner on paper_s1, {options.device}: updates of each agent preset, quiet and "
        "beside one CPU-bound process",
        ("agent", "threads", "condition", "updates/s", "samples/s", "ms/update", "vs quiet"),
        left=["agent", "threads", "condition"],
    )
    rows: list[LearnerBenchRow] = []
    for row in benchmark_train(
        options.agents, options.seconds, options.device, options.policies, options.conditions
    ):
        quiet = next(
            (
                r
                for r in rows
                if (r.agent, r.policy, r.condition) == (row.agent, row.policy, "quiet")
            ),
            None,
        )
        rows.append(row)
        table.add_row(
            row.agent,
            f"{row.policy} ({row.torch_threads})",
            row.condition,
            f"{row.updates_per_s:.1f}",
            f"{row.samples_per_s:,.0f}",
            f"{row.ms_per_update:.1f}",
            "" if quiet is None else f"{row.updates_per_s / quiet.updates_per_s:.2f}x",
        )
    yield table
    collection = text_table(
        "collection with each preset's settings (actor and exploration included)",
        ("agent", "num_envs", "frames/batch", "updates/batch", "env frames/s", "learner share"),
        left=["agent"],
    )
    for row in rows:
        if (row.policy, row.condition) != (rows[0].policy, "quiet"):
            continue
        collect = row.frames_per_batch / row.env_frames_per_s
        learn = row.updates_per_batch / row.updates_per_s
        collection.add_row(
            row.agent,
            str(row.num_envs),
            str(row.frames_per_batch),
            str(row.updates_per_batch),
            f"{row.env_frames_per_s:,.0f}",
            f"{100 * learn / (learn + collect):.0f}%",
        )
    yield collection
    yield (
        "threads: passive = swarm_marl's policy (idle OpenMP threads sleep, OMP_WAIT_POLICY="
        "PASSIVE), torch = torch's default (they spin); the number is torch's intra-op "
        "threads. contended: one CPU-bound process beside the learner for the whole case. "
        "learner share: of a batch's wall time (collect, then updates_per_batch updates)."
    )


BENCH_TARGETS: dict[str, Callable[[BenchOptions], Iterator[Block]]] = {
    "compile": compile_report,
    "engine": engine_report,
    "stats": stats_report,
    "env": env_report,
    "scale": scale_report,
    "train": train_report,
}
BENCH_ALL = ("compile", "engine", "stats", "env")
"""What `swarm-marl bench` runs with no target (`scale` and `train` take minutes: ask)."""


def bench_report(targets: Iterable[str], options: BenchOptions) -> Iterator[Block]:
    """The header line, then every target's tables and notes, each as soon as it is
    measured; `targets` are names of `BENCH_TARGETS` (or `all`: `BENCH_ALL`)."""
    targets = list(targets)
    names = BENCH_ALL if targets == ["all"] else targets
    unknown = [name for name in names if name not in BENCH_TARGETS]
    if unknown:
        raise ValueError(f"bench: unknown target(s) {unknown}; available: {list(BENCH_TARGETS)}")
    yield header()
    for name in names:
        yield from BENCH_TARGETS[name](options)


__all__ = [
    "BENCH_ALL",
    "BENCH_TARGETS",
    "PHASES",
    "BenchOptions",
    "Block",
    "bench_report",
    "compile_report",
    "engine_report",
    "env_report",
    "scale_report",
    "stats_report",
    "train_report",
]
