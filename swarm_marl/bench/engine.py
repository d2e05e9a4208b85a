"""The engine decision step under per-unit controls: `benchmark_engine`."""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from swarm_marl.config import parse_override
from swarm_marl.engine import SwarmEngagement
from swarm_marl.sides.baselines import pursuit_controls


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
