"""Evaluation during training: deterministic episodes on every scenario of a stage."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from swarm_marl.config.schema import safe_name
from swarm_marl.engine import SwarmEngagement
from swarm_marl.evaluation import play_episodes
from swarm_marl.train.builders import side_specs
from swarm_marl.train.config import StageConfig
from swarm_marl.train.policy import PolicyAgent

EVAL_SEED = 12_345  # every evaluation plays the same episodes, so curves are comparable


def evaluate(
    agent: PolicyAgent | Callable,
    stage: StageConfig,
    episodes: int,
    seed: int = EVAL_SEED,
    frames_out: dict[str, list] | None = None,
    opponent: str | None = None,
) -> dict[str, float]:
    """Deterministic episodes on every scenario of `stage`; per-scenario and mean figures.

    `agent` plays its side against `opponent` (a driver spec; None: each scenario's
    scripted attackers). `return` is the agent's own return; `commander_return` is
    always the commander's.
    """
    metrics: dict[str, float] = {}
    per_scenario = []
    side = getattr(agent, "side", "commander")
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        for name in stage.scenarios:
            engine = SwarmEngagement(
                name,
                num_envs=episodes,
                seed=seed,
                overrides=stage.overrides.get(name, []),
                **side_specs(side, opponent),
            )
            frames = [] if frames_out is not None else None
            figures = play_episodes(engine, frames=frames, **{side: agent})
            summary = figures.summary()
            summary["commander_return"] = summary["return"]
            if side == "adversary":
                summary["return"] = figures.adversary_returns.mean().item()
            if frames_out is not None:
                frames_out[name] = frames
            per_scenario.append(summary)
            metrics.update({f"eval/{name}/{key}": value for key, value in summary.items()})
    for key in per_scenario[0]:
        values = [s[key] for s in per_scenario if not math.isnan(s[key])]
        metrics[f"eval/{key}"] = sum(values) / len(values) if values else math.nan
    return metrics


def evaluate_baselines(
    stage: StageConfig, episodes: int, seed: int = EVAL_SEED, opponent: str | None = None
) -> dict[str, dict[str, float]]:
    """The heuristic and random commanders on the same episodes as `evaluate`."""
    from swarm_marl.baselines import COMMANDERS

    return {
        name: evaluate(make(seed=seed), stage, episodes, seed, opponent=opponent)
        for name, make in COMMANDERS.items()
    }


def write_gifs(run_dir: Path, gifs: dict[str, list] | None, frames: int) -> None:
    """One episode GIF per scenario under `run_dir/episodes/`."""
    if not gifs:
        return
    from swarm_marl.envs.render import write_video

    for name, shots in gifs.items():
        write_video(shots, run_dir / "episodes" / f"{frames:08d}_{safe_name(Path(name).stem)}.gif")


__all__ = ["EVAL_SEED", "evaluate", "write_gifs"]
