"""Engine cost per swarm size over the `envs/scale/` family: `benchmark_scale`."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from swarm_marl.bench.env import BenchActions
from swarm_marl.bench.memory import reset_peak_rss, rss_mib, status_mib
from swarm_marl.config import ConfigError
from swarm_marl.core.memory import estimate_step_bytes
from swarm_marl.engine import SwarmEngagement
from swarm_marl.paths import config_dirs

SCALE_FACTORS = (1, 10, 100)
"""Sizes of the scale family: the base scenario and its `envs/scale/<base>_x<N>.yaml`."""


def scale_family() -> dict[str, dict[int, str]]:
    """Base scenario -> {scale factor: scenario name or path} for every shipped
    `envs/scale/<base>_x<N>.yaml` (scale 1: the base scenario itself)."""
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
from swarm_marl.bench.scale import _scale_case
print(json.dumps(dataclasses.asdict(_scale_case(**json.loads(sys.argv[1]), peak=True))))
"""


def _isolated_scale_case(case: dict[str, Any]) -> ScaleBenchRow:
    done = subprocess.run(
        [sys.executable, "-c", _SCALE_CASE, json.dumps(case)],
        capture_output=True,
        text=True,
        check=True,
    )
    return ScaleBenchRow(**json.loads(done.stdout.strip().splitlines()[-1]))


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
    peak = peak and reset_peak_rss()
    before = rss_mib()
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
    after = status_mib("VmHWM") if peak else rss_mib()
    row.memory_mib = max(after - before, 0.0)
    return row
