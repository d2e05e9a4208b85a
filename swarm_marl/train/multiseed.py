"""Multi-seed jobs: train seeds seed..seed+N-1 one after another, then evaluate them all.

`plan_seeds` resolves the job (one run config per seed, the job folder `DIR` with one
`DIR/seed<k>` folder per seed); `train_seeds` trains every seed that is not finished and
then evaluates all of them next to the heuristic and random commanders on the last
stage's scenarios, writing `DIR/evaluation.json` and `DIR/reward_curves.png`.

Running the same job again continues it: finished seeds are skipped, an interrupted one
resumes from its checkpoint, the others start (`overwrite=True` starts every seed over).
`swarm-marl train --seeds N` is this module.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console

from swarm_marl.evaluation import aggregate_groups, json_figures, summarise
from swarm_marl.files import atomic_write_text
from swarm_marl.train.checkpoint import load_checkpoint
from swarm_marl.train.config import RunConfig, load_run_config
from swarm_marl.train.loop import train
from swarm_marl.train.metrics import plot_seed_curves
from swarm_marl.train.policy import load_policy
from swarm_marl.train.run_evaluation import (
    EVAL_SEED,
    baseline_episodes,
    evaluate_episodes,
    learner_name,
)
from swarm_marl.train.run_folder import default_run_dir, holds_a_run

SEED_MODES = ("new", "skip", "resume", "restart")
"""What a job does with one seed's folder (see `seed_mode`)."""
EVALUATION_FILE = "evaluation.json"
CURVES_FILE = "reward_curves.png"
LEVELS = ("heuristic", "random")  # baselines drawn as horizontal lines on the curves


@dataclass
class SeedJob:
    """A resolved multi-seed job: the first seed's config and one config per seed."""

    base: RunConfig
    root: Path
    configs: dict[int, RunConfig]  # seed -> its run config

    @property
    def seeds(self) -> list[int]:
        return list(self.configs)

    def folder(self, seed: int) -> Path:
        return self.root / f"seed{seed}"


def plan_seeds(
    curriculum: str | Path,
    agent: str | Path = "td3",
    overrides: Iterable[str] = (),
    count: int = 1,
    run_dir: str | Path | None = None,
) -> SeedJob:
    """The job of `count` seeds from the run config's `seed` on, in `run_dir` (default:
    a fresh folder under `runs/` named after the curriculum, agent and seed count)."""
    overrides = list(overrides)
    base = load_run_config(curriculum, agent, overrides)
    seeds = [base.seed + index for index in range(count)]
    root = (
        Path(run_dir)
        if run_dir
        else default_run_dir(base.curriculum.name, f"{base.agent.name}-{count}seeds", base.seed)
    )
    configs = {
        seed: load_run_config(curriculum, agent, [*overrides, f"seed={seed}"]) for seed in seeds
    }
    return SeedJob(base, root, configs)


def seed_mode(folder: Path, total_frames: int) -> str:
    """What a job does with one seed's folder: new, skip, resume or restart."""
    if not folder.is_dir() or not holds_a_run(folder):
        return "new"
    if not (folder / "checkpoint.pt").is_file():
        return "restart"  # stopped before its first checkpoint: nothing to resume
    finished = load_checkpoint(folder)["frames"] >= total_frames
    return "skip" if finished and (folder / "policy.pt").is_file() else "resume"


@dataclass
class SeedEvaluation:
    """Every seed's policy and the baselines on the last stage (`evaluate_seeds`)."""

    stage: str
    scenarios: list[str]
    episodes: int
    seed: int
    runs: dict[str, Path]  # "seed<k>" -> its folder
    results: dict[str, dict[str, float]]  # "<scenario>: <seed<k> or baseline>" -> figures
    aggregate: dict[str, Any]  # `aggregate_groups`: the learner's seeds and each baseline

    def payload(self) -> dict[str, Any]:
        """The contents of `evaluation.json` (NaN figures as None)."""
        return {
            "stage": self.stage,
            "scenarios": list(self.scenarios),
            "episodes": self.episodes,
            "seed": self.seed,
            "runs": {name: str(folder) for name, folder in self.runs.items()},
            "results": {name: json_figures(summary) for name, summary in self.results.items()},
            "aggregate": self.aggregate,
        }


def evaluate_seeds(base: RunConfig, folders: dict[int, Path]) -> SeedEvaluation:
    """Every seed's policy next to the heuristic and random commanders (commander runs)
    on the last stage's scenarios, with its evaluation episodes and seed."""
    stage = base.curriculum.stages[-1]
    episodes = base.curriculum.eval_episodes
    runs = {
        f"seed{seed}": evaluate_episodes(
            load_policy(folder, base.side)[0], stage, episodes, opponent=base.opponent
        )
        for seed, folder in folders.items()
    }
    groups = {learner_name(base.side): runs}
    if base.side == "commander":
        for name, figures in baseline_episodes(stage, episodes, opponent=base.opponent).items():
            groups[name] = {name: figures}
    aggregate = aggregate_groups(groups, side=base.side)
    results = {
        f"{scenario}: {label}": summarise(figures, base.side)
        for group in groups.values()
        for label, per_scenario in group.items()
        for scenario, figures in per_scenario.items()
    }
    return SeedEvaluation(
        stage=stage.name,
        scenarios=list(stage.scenarios),
        episodes=episodes,
        seed=EVAL_SEED,
        runs={f"seed{seed}": folder for seed, folder in folders.items()},
        results=results,
        aggregate=aggregate,
    )


@dataclass
class SeedJobResult:
    """How a job ended: stopped in one seed, or trained and evaluated."""

    job: SeedJob
    stopped_seed: int | None = None  # the seed a SIGINT / SIGTERM stopped
    exit_code: int = 0  # 130 / 143 when stopped (the seed saved a checkpoint first)
    evaluation: SeedEvaluation | None = None
    files: dict[str, Path] = field(default_factory=dict)  # "evaluation", "curves" -> path


SeedCallback = Callable[[int, Path, str], None]
"""Told `(seed, folder, mode)` before each seed trains, or is skipped (`mode == "skip"`)."""


def train_seeds(
    job: SeedJob,
    *,
    overwrite: bool = False,
    console: Console | None = None,
    on_seed: SeedCallback | None = None,
) -> SeedJobResult:
    """Train every seed of `job` that is not finished (`seed_mode`; with `overwrite`,
    every seed starts over), then evaluate them all (`evaluate_seeds`) and write
    `evaluation.json` and `reward_curves.png` in `job.root`. `console` is handed to
    `train` for its progress output. Stops at the first seed that is interrupted."""
    folders = {}
    for seed, config in job.configs.items():
        folder = folders[seed] = job.folder(seed)
        mode = "restart" if overwrite else seed_mode(folder, config.total_frames)
        if on_seed is not None:
            on_seed(seed, folder, mode)
        if mode == "skip":
            continue
        result = train(
            config, folder, resume=mode == "resume", console=console, overwrite=mode == "restart"
        )
        if result.interrupted:
            return SeedJobResult(job, stopped_seed=seed, exit_code=result.exit_code or 130)
    evaluation = evaluate_seeds(job.base, folders)
    files = {"evaluation": job.root / EVALUATION_FILE, "curves": job.root / CURVES_FILE}
    atomic_write_text(files["evaluation"], json.dumps(evaluation.payload(), indent=2) + "\n")
    levels = {
        name: group["metrics"]["return"]["iqm"]
        for name, group in evaluation.aggregate.get("groups", {}).items()
        if name in LEVELS
    }
    label = f"{job.base.agent.name}, {len(folders)} seeds"
    plot_seed_curves({label: list(folders.values())}, files["curves"], levels)
    return SeedJobResult(job, evaluation=evaluation, files=files)


__all__ = [
    "SEED_MODES",
    "SeedEvaluation",
    "SeedJob",
    "SeedJobResult",
    "evaluate_seeds",
    "plan_seeds",
    "seed_mode",
    "train_seeds",
]
