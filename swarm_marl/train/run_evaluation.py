"""Evaluation of trained runs: deterministic episodes on every scenario of a stage.

* `evaluate` (during training) and `evaluate_baselines` give summary figures per scenario;
  `evaluate_episodes` / `baseline_episodes` keep the per-episode figures they come from
  (aggregated over runs by `swarm_marl.evaluation.aggregate_groups`).
* `resolve_commander` turns a name into a baseline commander or a trained policy (a
  checkpoint or policy file, a run folder); `resolve_entries` does it for every RUN of
  `swarm-marl eval` (`swarm_marl.evaluation.compare_commanders` plays them).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from swarm_marl.config import ConfigError
from swarm_marl.config.schema import safe_name
from swarm_marl.engine import SwarmEngagement
from swarm_marl.evaluation import EpisodeFigures, play_episodes
from swarm_marl.evaluation.aggregate import summarise
from swarm_marl.evaluation.compare import RUNS_GROUP, EvaluationEntry
from swarm_marl.evaluation.episodes import Agent
from swarm_marl.sides.baselines import COMMANDERS, PER_UNIT_CONTROLLERS
from swarm_marl.train.builders import side_specs
from swarm_marl.train.checkpoint import CheckpointError
from swarm_marl.train.config import StageConfig
from swarm_marl.train.policy import PolicyAgent, load_policy

logger = logging.getLogger(__name__)

EVAL_SEED = 12_345  # every evaluation plays the same episodes, so curves are comparable
BASELINE_NAMES = (*COMMANDERS, *PER_UNIT_CONTROLLERS)
"""Names that `resolve_commander` reads as baselines, never as paths."""


def evaluate_episodes(
    agent: PolicyAgent | Callable,
    stage: StageConfig,
    episodes: int,
    seed: int = EVAL_SEED,
    frames_out: dict[str, list] | None = None,
    opponent: str | None = None,
) -> dict[str, EpisodeFigures]:
    """Deterministic episodes of `agent` on every scenario of `stage`: scenario -> figures.

    `agent` plays its side against `opponent` (a driver spec; None: each scenario's
    scripted attackers).
    """
    results: dict[str, EpisodeFigures] = {}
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
            results[name] = play_episodes(engine, frames=frames, **{side: agent})
            if frames_out is not None:
                frames_out[name] = frames
    return results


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
    side = getattr(agent, "side", "commander")
    metrics: dict[str, float] = {}
    per_scenario = []
    for name, figures in evaluate_episodes(
        agent, stage, episodes, seed, frames_out, opponent
    ).items():
        summary = summarise(figures, side)
        per_scenario.append(summary)
        metrics.update({f"eval/{name}/{key}": value for key, value in summary.items()})
    for key in per_scenario[0]:
        values = [s[key] for s in per_scenario if not math.isnan(s[key])]
        metrics[f"eval/{key}"] = sum(values) / len(values) if values else math.nan
    return metrics


def baseline_episodes(
    stage: StageConfig, episodes: int, seed: int = EVAL_SEED, opponent: str | None = None
) -> dict[str, dict[str, EpisodeFigures]]:
    """Per-episode figures of the heuristic and random commanders: name -> scenario -> figures."""
    return {
        name: evaluate_episodes(make(seed=seed), stage, episodes, seed, opponent=opponent)
        for name, make in COMMANDERS.items()
    }


def evaluate_baselines(
    stage: StageConfig, episodes: int, seed: int = EVAL_SEED, opponent: str | None = None
) -> dict[str, dict[str, float]]:
    """The heuristic and random commanders on the same episodes as `evaluate`."""
    return {
        name: evaluate(make(seed=seed), stage, episodes, seed, opponent=opponent)
        for name, make in COMMANDERS.items()
    }


def learner_name(side: str) -> str:
    """The name a trained `side` goes by in evaluation tables and aggregates."""
    return "TD3" if side == "commander" else "TD3 attacker"


def resolve_commander(name: str, seed: int = 0) -> tuple[Agent, bool]:
    """(commander, per_unit): a baseline by name, or a trained policy from a checkpoint
    file, policy file or run folder (`checkpoint:<path>` or the path itself)."""
    if name in COMMANDERS:
        return COMMANDERS[name](seed=seed), False
    if name in PER_UNIT_CONTROLLERS:
        return PER_UNIT_CONTROLLERS[name], True
    path = Path(name.removeprefix("checkpoint:"))
    if path.exists():
        try:
            return load_policy(path)[0], False
        except (CheckpointError, ConfigError):
            raise
        except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
            # a file of the right format but with missing or malformed entries
            raise CheckpointError(
                f"{path}: not a usable policy or checkpoint ({type(exc).__name__}: {exc})"
            ) from None
    choices = ", ".join(BASELINE_NAMES)
    raise ConfigError(f"commander: {name!r} is neither one of {choices} nor a checkpoint path")


def resolve_entries(
    names: Iterable[str],
    *,
    baselines: bool = False,
    seed: int = 0,
    on_note: Callable[[str], None] | None = None,
) -> list[EvaluationEntry]:
    """Resolve every RUN (and, with `baselines`, the heuristic and random commanders)
    before anything is played.

    A bare baseline name is the baseline even where a file or folder of that name
    exists (`on_note`, default a log warning, is told so); such a path is evaluated
    when written `./heuristic` or `checkpoint:heuristic`. One trained run gets the
    label `checkpoint`, several keep their names.
    """
    note = on_note or logger.warning
    names = list(names)
    if baselines:
        names += [name for name in COMMANDERS if name not in names]
    seen: set[str] = set()
    for name in names:
        if name in seen:
            raise ConfigError(f"RUN {name!r} is given twice")
        seen.add(name)
    trained = [name for name in names if name not in BASELINE_NAMES]
    entries = []
    for name in names:
        if name in BASELINE_NAMES:
            if Path(name).exists():
                note(f"note: {name} is the {name} baseline; write ./{name} for the path")
            commander, per_unit = resolve_commander(name, seed)
            entries.append(EvaluationEntry(name, name, commander, per_unit))
        else:
            if not Path(name.removeprefix("checkpoint:")).exists():
                raise ConfigError(
                    f"RUN {name!r}: no such file or folder (expected a run folder, a policy "
                    f"or checkpoint file, or a baseline: {', '.join(BASELINE_NAMES)})"
                )
            label = "checkpoint" if len(trained) == 1 else name  # one run: today's key
            entries.append(EvaluationEntry(label, RUNS_GROUP, resolve_commander(name, seed)[0]))
    return entries


def write_gifs(run_dir: Path, gifs: dict[str, list] | None, frames: int) -> None:
    """One episode GIF per scenario under `run_dir/episodes/`."""
    if not gifs:
        return
    from swarm_marl.views.render import write_video  # matplotlib: only when GIFs are written

    for name, shots in gifs.items():
        write_video(shots, run_dir / "episodes" / f"{frames:08d}_{safe_name(Path(name).stem)}.gif")


__all__ = [
    "BASELINE_NAMES",
    "EVAL_SEED",
    "baseline_episodes",
    "evaluate",
    "evaluate_baselines",
    "evaluate_episodes",
    "learner_name",
    "resolve_commander",
    "resolve_entries",
    "write_gifs",
]
