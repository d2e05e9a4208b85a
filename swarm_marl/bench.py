"""Benchmarks printed by `swarm-marl bench`: the engine step, the swarm statistics, the
environment views, kernel compile time and engine cost per swarm size (`scale`)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from swarm_marl.baselines import pursuit_controls
from swarm_marl.config import ConfigError, parse_override
from swarm_marl.core.memory import estimate_step_bytes
from swarm_marl.engine import SwarmEngagement
from swarm_marl.stats import fit_gmm, fit_gmm_sklearn, kmeans, kmeans_sklearn
from swarm_marl.stats.numba_backend import fit_gmm_numba, kmeans_numba


@dataclass
class EngineBenchResult:
    """Figures of one batch size; times are seconds summed over the measured steps."""

    case: str
    num_envs: int
    steps: int
    step_seconds: float
    controller_seconds: float
    phases: dict[str, float] = field(default_factory=dict)
    eliminations_per_step: float = 0.0

    @property
    def env_steps_per_second(self) -> float:
        return self.steps * self.num_envs / self.step_seconds

    @property
    def ms_per_step(self) -> float:
        return 1e3 * self.step_seconds / self.steps


def worst_case_overrides(engine_scenario: str) -> dict[str, Any]:
    """Both swarms spawned on top of each other, flying together, nobody ever dies.

    Every pair stays within impact range for the whole run: the contact search and
    resolution then do their maximum work each step.
    """
    probe = SwarmEngagement(engine_scenario, num_envs=1, seed=0)
    spawn = probe.config.commander.spawn[0]
    return {
        "engagement.kill_probability": 0.0,
        "adversary.spawn": [
            {"count": probe.num_adversary_units, "mean": list(spawn.mean), "std": list(spawn.std)}
        ],
    }


def benchmark_engine(
    scenario: str = "paper_s1",
    sizes: Sequence[int] = (1, 64, 1024),
    steps: int | Mapping[int, int] | None = None,
    warmup: int = 3,
    worst_case: bool = False,
    overrides: Iterable[str] = (),
    backend: str = "numba",
) -> list[EngineBenchResult]:
    """Time `step_controls` under pursuit (commander) and scripted (adversary) controls.

    Controller time is measured apart from the step. Finished environments are reset
    between steps (not timed), so the figures mix every phase of an episode. With
    `worst_case`, the swarms overlap for the whole run (see `worst_case_overrides`).
    """
    results = []
    extra: dict[str, Any] = worst_case_overrides(scenario) if worst_case else {}
    for num_envs in sizes:
        count = _steps_for(num_envs, steps)
        engine = SwarmEngagement(
            scenario,
            num_envs=num_envs,
            seed=0,
            overrides={**dict(_pairs(overrides)), **extra},
            adversary_strategy="external" if worst_case else None,
            backend=backend,
        )
        result = EngineBenchResult(
            case=f"{backend} {scenario}{' (worst)' if worst_case else ''}",
            num_envs=num_envs,
            steps=count,
            step_seconds=0.0,
            controller_seconds=0.0,
        )
        eliminations = 0
        for index in range(warmup + count):
            measuring = index >= warmup
            engine.timer.enabled = measuring
            start = time.perf_counter()
            if worst_case:
                commander = engine.zero_controls("commander")
                adversary = engine.zero_controls("adversary")
            else:
                commander = pursuit_controls(engine)
                adversary = engine.scripted_adversary_controls()
            middle = time.perf_counter()
            out = engine.step_controls(commander, adversary)
            end = time.perf_counter()
            if measuring:
                result.controller_seconds += middle - start
                result.step_seconds += end - middle
                eliminations += int(out.counters["eliminated"].sum())
            done = out.terminated | out.truncated
            if done.any():
                engine.reset(env_ids=done)
        result.phases = dict(engine.timer.seconds)
        result.eliminations_per_step = eliminations / count
        results.append(result)
    return results


def _steps_for(num_envs: int, steps: int | Mapping[int, int] | None) -> int:
    if isinstance(steps, int):
        return steps
    if isinstance(steps, Mapping) and num_envs in steps:
        return steps[num_envs]
    return 200 if num_envs <= 64 else 60


def _pairs(overrides: Iterable[str]) -> list[tuple[str, Any]]:
    return [(".".join(path), value) for path, value in map(parse_override, overrides)]


def random_blob_swarms(count: int, points: int = 100, seed: int = 0) -> torch.Tensor:
    """(count, points, 2) float64 swarms, each drawn from 1-3 random anisotropic blobs."""
    gen = np.random.default_rng(seed)
    swarms = []
    for _ in range(count):
        blobs = gen.integers(1, 4)
        sizes = gen.multinomial(points, np.ones(blobs) / blobs)
        parts = [
            gen.normal(size=(n, 2)) @ gen.normal(0, 0.15, (2, 2)) + gen.uniform(-1, 1, 2)
            for n in sizes
        ]
        swarms.append(np.concatenate(parts))
    return torch.tensor(np.stack(swarms))


@dataclass
class StatsBenchRow:
    """One statistic at one batch size: seconds per batch for torch and scikit-learn.

    scikit-learn is timed single-threaded (its fastest setting on 100-point swarms, and
    what the reference backend uses) and with its default threads.
    """

    name: str
    num_envs: int
    torch_seconds: float
    sklearn_seconds: float  # the per-environment loop, extrapolated from `sklearn_measured`
    sklearn_measured: int
    sklearn_default_seconds: float  # the same loop with scikit-learn's default threads
    numba_seconds: float = math.nan

    @property
    def speedup(self) -> float:
        """numba against single-threaded scikit-learn."""
        return self.sklearn_seconds / self.numba_seconds

    @property
    def torch_speedup(self) -> float:
        return self.sklearn_seconds / self.torch_seconds


def _best_time(call: Callable[[], Any], repeats: int) -> float:
    """Fastest of `repeats` timed calls after one warm-up (least disturbed by the machine)."""
    call()
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - start)
    return best


_STATISTICS = {  # name: (torch, scikit-learn, numba function, keyword arguments)
    "fit_gmm": (fit_gmm, fit_gmm_sklearn, fit_gmm_numba, {}),
    "kmeans": (kmeans, kmeans_sklearn, kmeans_numba, {"k": 3}),
}


def _single_swarm_rows(points: int, swarms: int = 32) -> list[StatsBenchRow]:
    """B = 1 rows: mean seconds per fit over `swarms` different swarms, one at a time."""
    singles = list(random_blob_swarms(swarms, points, seed=1).float().split(1))
    rows = []
    for name, (ours, reference, compiled, kwargs) in _STATISTICS.items():
        torch_seconds = _best_time(lambda f=ours, kw=kwargs: [f(x, **kw) for x in singles], 3)
        numba_seconds = _best_time(lambda f=compiled, kw=kwargs: [f(x, **kw) for x in singles], 3)
        sklearn_seconds = [
            _best_time(
                lambda f=reference, kw=kwargs, one=one: [
                    f(x, **kw, single_thread=one) for x in singles
                ],
                3,
            )
            / swarms
            for one in (True, False)
        ]
        rows.append(
            StatsBenchRow(
                name,
                1,
                torch_seconds / swarms,
                sklearn_seconds[0],
                1,
                sklearn_seconds[1],
                numba_seconds / swarms,
            )
        )
    return rows


def benchmark_stats(
    sizes: Sequence[int] = (1, 1024), points: int = 100, sklearn_envs: int = 64
) -> list[StatsBenchRow]:
    """`fit_gmm` (3 components) and `kmeans` (k = 3) against scikit-learn on the same swarms.

    B = 1 is averaged over 32 different swarms fitted one at a time. For larger B the
    scikit-learn loop is timed on the first `sklearn_envs` swarms and scaled to B (it is
    a plain loop, so its cost is linear in B).
    """
    rows = []
    for num_envs in sizes:
        if num_envs == 1:  # one swarm at a time, averaged over many different swarms
            rows += _single_swarm_rows(points)
            continue
        data = random_blob_swarms(num_envs, points, seed=num_envs).float()
        measured = min(num_envs, sklearn_envs)
        subset = data[:measured]
        for name, (ours, reference, compiled, kwargs) in _STATISTICS.items():
            torch_seconds = _best_time(lambda f=ours, kw=kwargs, d=data: f(d, **kw), 3)
            numba_seconds = _best_time(lambda f=compiled, kw=kwargs, d=data: f(d, **kw), 3)
            sklearn_seconds = [
                _best_time(
                    lambda f=reference, kw=kwargs, s=subset, one=one: f(s, **kw, single_thread=one),
                    1,
                )
                * num_envs
                / measured
                for one in (True, False)
            ]
            rows.append(
                StatsBenchRow(
                    name,
                    num_envs,
                    torch_seconds,
                    sklearn_seconds[0],
                    measured,
                    sklearn_seconds[1],
                    numba_seconds,
                )
            )
    return rows


def _rss_mib() -> float:
    """Resident memory of this process in MiB (Linux /proc; 0 where unavailable)."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


@dataclass
class EnvBenchRow:
    name: str
    num_envs: int
    steps: int
    seconds: float
    memory_mib: float = 0.0
    torch_threads: int = 0
    """torch's intra-op threads while measuring (0: not set by the benchmark)."""

    @property
    def env_steps_per_second(self) -> float:
        return self.steps * self.num_envs / self.seconds


ACTION_MODES = ("random", "steady")


class BenchActions:
    """Benchmark actions for B environments: `random` draws all 21 numbers every step;
    `steady` keeps each environment's group count (a[0]) for the whole run and draws
    the rest, as a trained policy that holds its grouping does (k-means then starts
    from the previous step's groups)."""

    def __init__(self, mode: str, num_envs: int, size: int, seed: int = 0) -> None:
        if mode not in ACTION_MODES:
            raise ValueError(f"actions: unknown {mode!r}; available: {', '.join(ACTION_MODES)}")
        self.mode = mode
        self.gen = torch.Generator().manual_seed(seed)
        self.shape = (num_envs, size)
        self.group_entry = torch.rand(num_envs, generator=self.gen) * 2 - 1

    def __call__(self) -> torch.Tensor:
        action = torch.rand(*self.shape, generator=self.gen) * 2 - 1
        if self.mode == "steady":
            action[:, 0] = self.group_entry
        return action


def benchmark_pettingzoo(
    scenario: str = "paper_s1", steps: int = 200, actions: str = "random", warmup: int = 25
) -> list[EnvBenchRow]:
    """The PettingZoo step with each backend, and with the paper's pipeline.

    `paper pipeline` is the torch engine with scikit-learn fitting every mixture and
    k-means (numpy + scikit-learn, single-threaded), as the paper's implementation does.
    """
    from swarm_marl.swarm_engagement_v0 import parallel_env

    rows = []
    for label, options in PETTINGZOO_CASES.items():
        env = parallel_env(scenario=scenario, overrides=options)
        draw = BenchActions(actions, 1, env.action_space("commander_0").shape[0])
        env.reset(seed=0)
        seconds = 0.0
        # warm-up steps, about an episode: kernels load from the cache, first calls
        # of every code path (resets included) are not timed
        for index in range(steps + warmup):
            if not env.agents:
                env.reset()
            action = draw()[0].numpy()
            start = time.perf_counter()
            env.step({agent: action for agent in env.agents})
            if index >= warmup:
                seconds += time.perf_counter() - start
        rows.append(EnvBenchRow(label, 1, steps, seconds))
    return rows


PETTINGZOO_CASES = {
    "numba": {"backend": "numba"},
    "torch": {"backend": "torch"},
    "paper pipeline": {"backend": "torch", "stats_backend": "sklearn"},
}


def default_torch_threads(backend: str) -> int:
    """torch's intra-op threads for the env rows of `backend`: one beside the numba
    kernels (on a 2-core machine a second torch thread spins while the kernels' threads
    run: 23.4k against 20.7k env-steps/s at B = 1024, measured), all for torch."""
    return 1 if backend == "numba" else torch.get_num_threads()


@contextmanager
def torch_threads(count: int) -> Iterator[None]:
    """Run the body with torch's intra-op thread count at `count`, then restore it."""
    before = torch.get_num_threads()
    torch.set_num_threads(count)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def benchmark_torchrl(
    scenario: str = "paper_s1",
    sizes: Sequence[int] = (1, 64, 256, 1024, 4096),
    steps: int = 0,
    actions: str = "random",
    backend: str = "numba",
    threads: int | None = None,
) -> list[EnvBenchRow]:
    """Native TorchRL env: env-steps/s of `step_and_maybe_reset` (see `BenchActions`),
    with torch on `threads` intra-op threads (default: `default_torch_threads`)."""
    threads = default_torch_threads(backend) if threads is None else threads
    with torch_threads(threads):
        return _torchrl_rows(scenario, sizes, steps, actions, backend, threads)


def _torchrl_rows(scenario, sizes, steps, actions, backend, threads) -> list[EnvBenchRow]:
    from swarm_marl.envs.torchrl_env import make_torchrl_env

    rows = []
    for num_envs in sizes:
        count = steps or (100 if num_envs <= 64 else 30 if num_envs <= 1024 else 10)
        before = _rss_mib()
        env = make_torchrl_env(scenario, num_envs=num_envs, seed=0, backend=backend)
        td = env.reset()
        draw = BenchActions(actions, num_envs, env.engine.action_size)
        seconds = 0.0
        for index in range(count + 2):  # two warm-up steps
            td["commander", "action"] = draw()[:, None]
            start = time.perf_counter()
            _, td = env.step_and_maybe_reset(td)
            if index >= 2:
                seconds += time.perf_counter() - start
        memory = max(_rss_mib() - before, 0.0)
        rows.append(EnvBenchRow(backend, num_envs, count, seconds, memory, threads))
        del env, td
    return rows


_FIRST_STEP = """
import time
start = time.perf_counter()
from swarm_marl.engine import SwarmEngagement
from swarm_marl.baselines import RandomCommander
for num_envs in (1, 64):  # the serial and the parallel kernels
    engine = SwarmEngagement({scenario!r}, num_envs=num_envs, seed=0, backend="numba")
    engine.observe()
    engine.step(RandomCommander(0)(engine))
print(time.perf_counter() - start)
"""


def benchmark_compile(scenario: str = "paper_s1") -> dict[str, float]:
    """Seconds from a fresh process's start to its first numba steps (B = 1 and 64).

    `cold`: with an empty kernel cache (every kernel compiles); `cached`: a second
    process reading the cache the first one wrote (what every later run pays).
    """
    import os
    import subprocess
    import sys
    import tempfile

    code = _FIRST_STEP.format(scenario=scenario)
    times = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label in ("cold", "cached"):
            done = subprocess.run(
                [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
            )
            times[label] = float(done.stdout.strip().splitlines()[-1])
    return times


# --------------------------------------------------------------------------- scale
SCALE_FACTORS = (1, 10, 100)
"""Sizes of the scale family: the base scenario and its `envs/scale/<base>_x<N>.yaml`."""


def scale_family() -> dict[str, dict[int, str]]:
    """Base scenario -> {scale factor: scenario name or path} for every shipped
    `envs/scale/<base>_x<N>.yaml` (scale 1: the base scenario itself)."""
    from swarm_marl.paths import config_dirs

    family: dict[str, dict[int, str]] = {}
    for directory in config_dirs("envs"):
        for path in sorted((directory / "scale").glob("*_x*.yaml")):
            base, _, factor = path.stem.rpartition("_x")
            if base and factor.isdigit():
                family.setdefault(base, {1: base})[int(factor)] = str(path)
    return family


@dataclass
class ScaleBenchRow:
    """The full decision step (`engine.step`) of one scenario size, batch size and backend."""

    scenario: str
    scale: int
    backend: str
    num_envs: int
    units: int  # controlled + adversary units per environment
    steps: int = 0
    seconds: float = 0.0
    memory_mib: float = 0.0  # growth of the resident set while building and running
    estimate_mib: float = 0.0  # the engine's memory guard estimate for this size
    refused: str = ""  # the memory guard's message when it refused this size

    @property
    def ms_per_step(self) -> float:
        return 1e3 * self.seconds / self.steps

    @property
    def env_steps_per_second(self) -> float:
        return self.steps * self.num_envs / self.seconds

    @property
    def us_per_unit_step(self) -> float:
        """Microseconds per unit and environment step: flat if cost grows linearly in N."""
        return 1e6 * self.seconds / (self.steps * self.num_envs * self.units)


def benchmark_scale(
    bases: Sequence[str] | None = None,
    scales: Sequence[int] = SCALE_FACTORS,
    sizes: Sequence[int] = (1, 64),
    backends: Sequence[str] = ("numba", "torch"),
    steps: int | None = None,
    budget_seconds: float = 2.0,
    seed: int = 0,
    isolate: bool = True,
) -> list[ScaleBenchRow]:
    """Engine cost per swarm size: `engine.step` under random group actions (`BenchActions`).

    For each base scenario of `scale_family()` (all by default), each scale factor, batch
    size and backend: two untimed warm-up steps, then `steps` timed steps (None: at least
    3, then until `budget_seconds` of stepping or 100 steps). Finished environments are
    reset between steps, untimed. Sizes the memory guard refuses come back as rows with
    `refused` set.

    `isolate`: each row in a fresh process, so that its memory figure (peak resident
    set over the process's size before building the engine, kernels already loaded) is
    its own; without it the rows share this process and the figure is the growth of
    its resident set, which memory freed by earlier rows hides.
    """
    family = scale_family()
    unknown = sorted(set(bases or ()) - set(family))
    if unknown:
        raise ValueError(f"scale: no scale family for {unknown}; available: {sorted(family)}")
    rows = []
    for base in list(bases or sorted(family)):
        for scale in scales:
            scenario = family[base].get(scale)
            if scenario is None:
                continue
            for num_envs in sizes:
                for backend in backends:
                    case = {
                        "base": base,
                        "scale": scale,
                        "scenario": scenario,
                        "num_envs": num_envs,
                        "backend": backend,
                        "steps": steps,
                        "budget": budget_seconds,
                        "seed": seed,
                    }
                    rows.append(_isolated_scale_case(case) if isolate else _scale_case(**case))
    return rows


_SCALE_CASE = """
import dataclasses, json, sys
from swarm_marl.bench import _scale_case
print(json.dumps(dataclasses.asdict(_scale_case(**json.loads(sys.argv[1]), peak=True))))
"""


def _isolated_scale_case(case: dict[str, Any]) -> ScaleBenchRow:
    import json
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-c", _SCALE_CASE, json.dumps(case)],
        capture_output=True,
        text=True,
        check=True,
    )
    return ScaleBenchRow(**json.loads(done.stdout.strip().splitlines()[-1]))


def _status_mib(field: str) -> float:
    """A memory line of /proc/self/status (`VmRSS`, `VmHWM`) in MiB; 0 where unavailable."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith(f"{field}:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def _reset_peak_rss() -> bool:
    """Restart this process's peak resident set (`VmHWM`) from its current size (Linux
    /proc/self/clear_refs); False where that is not possible."""
    try:
        with open("/proc/self/clear_refs", "w") as refs:
            refs.write("5")
    except OSError:
        return False
    return True


def _scale_case(
    base: str,
    scale: int,
    scenario: str,
    num_envs: int,
    backend: str,
    steps: int | None,
    budget: float,
    seed: int,
    peak: bool = False,
) -> ScaleBenchRow:
    """One row. `peak`: memory is this process's peak resident set while building and
    running the engine over its size before (in a fresh process, whose earlier peaks,
    e.g. loading kernels, are cleared first where Linux allows); otherwise the growth
    of its current resident set."""
    label = base if scale == 1 else f"{base}_x{scale}"
    try:  # kernels load (or compile) here, not in this row's figures
        warm = SwarmEngagement(base, num_envs=1, seed=seed, backend=backend)
        warm.step(BenchActions("random", 1, warm.action_size, seed=seed)())
        del warm
    except ConfigError:  # refused by the memory guard: so will this row be
        pass
    peak = peak and _reset_peak_rss()
    before = _rss_mib()
    try:
        engine = SwarmEngagement(scenario, num_envs=num_envs, seed=seed, backend=backend)
    except ConfigError as exc:
        return ScaleBenchRow(label, scale, backend, num_envs, 0, refused=str(exc))
    units = engine.num_commander_units + engine.num_adversary_units
    row = ScaleBenchRow(label, scale, backend, num_envs, units)
    row.estimate_mib = (
        estimate_step_bytes(
            num_envs,
            engine.num_commander_units,
            engine.num_adversary_units,
            engine.config.dynamics.substeps,
            dense_pairs=backend == "torch",
        )
        / 2**20
    )
    draw = BenchActions("random", num_envs, engine.action_size, seed=seed)
    engine.observe()
    index = 0
    while True:
        if index >= 2:  # two warm-up steps
            measured = index - 2
            if steps is not None and measured >= steps:
                break
            if steps is None and measured >= 3 and (row.seconds >= budget or measured >= 100):
                break
        action = draw()
        start = time.perf_counter()
        out = engine.step(action)
        if index >= 2:
            row.seconds += time.perf_counter() - start
            row.steps += 1
        done = out.terminated | out.truncated
        if bool(done.any()):
            engine.reset(env_ids=done)
            engine.observe(env_ids=done)
        index += 1
    after = _status_mib("VmHWM") if peak else _rss_mib()
    row.memory_mib = max(after - before, 0.0)
    return row
