"""The TD3 training loop, top to bottom: collect, store, update, evaluate, promote, save.

A run folder holds `config.yaml` (the resolved config), `metrics.csv` (long format:
frames, key, value), `checkpoint.pt` (atomic; everything needed to resume),
`reward_curve.png` (evaluation return with stage changes marked), episode GIFs and,
with `tensorboard: true`, TensorBoard event files in `tensorboard/`.
Ctrl-C saves a checkpoint before leaving; `resume=True` continues from it.
"""

from __future__ import annotations

import csv
import functools
import importlib.util
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
import yaml
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from tensordict.nn import TensorDictSequential
from torchrl.envs.utils import ExplorationType, set_exploration_type

from swarm_marl.config import ConfigError
from swarm_marl.engine import SwarmEngagement
from swarm_marl.evaluation import play_episodes
from swarm_marl.train import builders
from swarm_marl.train.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from swarm_marl.train.config import RunConfig, StageConfig
from swarm_marl.train.curriculum import Curriculum, CurriculumState
from swarm_marl.train.policy import PolicyCommander

EVAL_SEED = 12_345  # every evaluation plays the same episodes, so curves are comparable


@dataclass
class TrainResult:
    frames: int
    updates: int
    stage: int
    last_eval: dict[str, float] = field(default_factory=dict)
    interrupted: bool = False


class MetricsLog:
    """Append-only CSV of (frames, key, value); keys are namespaced (`eval/return`).

    With `tensorboard_dir`, every value also goes to TorchRL's `TensorboardLogger`
    (scalar `key` at step `frames`).
    """

    def __init__(self, path: Path, tensorboard_dir: Path | None = None) -> None:
        self.path = path
        self.tensorboard = _tensorboard_logger(tensorboard_dir) if tensorboard_dir else None
        new = not path.exists()
        self.handle = open(path, "a", newline="")  # noqa: SIM115  (kept open for the run)
        self.writer = csv.writer(self.handle)
        if new:
            self.writer.writerow(["frames", "key", "value"])

    def log(self, frames: int, values: dict[str, float]) -> None:
        for key, value in values.items():
            self.writer.writerow([frames, key, f"{value:.6g}"])
            if self.tensorboard is not None:
                self.tensorboard.log_scalar(key, float(value), step=frames)
        self.handle.flush()

    def close(self) -> None:
        self.handle.close()
        if self.tensorboard is not None:
            self.tensorboard.experiment.close()


def _tensorboard_logger(log_dir: Path):
    """TorchRL's TensorboardLogger writing to `log_dir` (clear error if not installed)."""
    if importlib.util.find_spec("tensorboard") is None:
        raise ConfigError(
            "tensorboard: true needs the tensorboard package; "
            'install it with pip install "swarm-marl[tensorboard]"'
        )
    from torchrl.record.loggers import TensorboardLogger

    return TensorboardLogger(exp_name=log_dir.name, log_dir=str(log_dir.parent))


def read_metrics(path: Path) -> dict[str, list[tuple[int, float]]]:
    """metrics.csv as key -> [(frames, value), ...]."""
    series: dict[str, list[tuple[int, float]]] = {}
    with open(path, newline="") as handle:
        for row in csv.DictReader(handle):
            series.setdefault(row["key"], []).append((int(row["frames"]), float(row["value"])))
    return series


def evaluate(
    commander: PolicyCommander,
    stage: StageConfig,
    episodes: int,
    seed: int = EVAL_SEED,
    frames_out: dict[str, list] | None = None,
) -> dict[str, float]:
    """Deterministic episodes on every scenario of `stage`; per-scenario and mean figures."""
    metrics: dict[str, float] = {}
    per_scenario = []
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        for name in stage.scenarios:
            engine = SwarmEngagement(
                name, num_envs=episodes, seed=seed, overrides=stage.overrides.get(name, [])
            )
            frames = [] if frames_out is not None else None
            summary = play_episodes(engine, commander, frames=frames).summary()
            if frames_out is not None:
                frames_out[name] = frames
            per_scenario.append(summary)
            metrics.update({f"eval/{name}/{key}": value for key, value in summary.items()})
    for key in per_scenario[0]:
        values = [s[key] for s in per_scenario if not math.isnan(s[key])]
        metrics[f"eval/{key}"] = sum(values) / len(values) if values else math.nan
    return metrics


def plot_reward_curve(metrics_path: Path, out: Path) -> Path | None:
    """Evaluation return (and train episode return) against frames, stage changes marked."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    series = read_metrics(metrics_path)
    if "eval/return" not in series:
        return None
    figure = Figure(figsize=(7, 4), dpi=100)
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    if "train/episode_return" in series:
        x, y = zip(*series["train/episode_return"], strict=True)
        ax.plot(x, y, color="#9ecae1", lw=1, label="train episodes (mean per batch)")
    x, y = zip(*series["eval/return"], strict=True)
    ax.plot(x, y, "o-", color="#08519c", lw=2, label="evaluation (deterministic)")
    for frames, stage in series.get("curriculum/stage", []):
        if frames > 0:
            ax.axvline(frames, color="#d62728", ls="--", lw=1)
            ax.text(
                frames,
                ax.get_ylim()[1],
                f" stage {int(stage)}",
                color="#d62728",
                fontsize=8,
                va="top",
            )
    ax.set_xlabel("environment frames (decision steps)")
    ax.set_ylabel("episode return")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    figure.tight_layout()
    temporary = out.with_name(f".{out.name}.tmp.png")
    figure.savefig(temporary)
    temporary.replace(out)
    return out


def _write_config(config: RunConfig, run_dir: Path) -> None:
    path = run_dir / "config.yaml"
    temporary = path.with_name(".config.yaml.tmp")
    temporary.write_text(yaml.safe_dump(config.model_dump(), sort_keys=False))
    temporary.replace(path)


def _check_resumable(config: RunConfig, payload: dict[str, Any]) -> None:
    saved = RunConfig.model_validate(payload["config"])
    if saved.agent != config.agent:
        raise CheckpointError(
            "checkpoint was trained with another agent config; "
            "resume with the run's own config (its config.yaml)"
        )
    a, b = saved.curriculum.model_dump(), config.curriculum.model_dump()
    a.pop("total_frames"), b.pop("total_frames")
    if a != b:
        raise CheckpointError(
            "checkpoint belongs to another curriculum; only total_frames may change on resume"
        )


def train(
    config: RunConfig, run_dir: str | Path, resume: bool = False, console: Console | None = None
) -> TrainResult:
    """Train the commander through the curriculum; see the module docstring."""
    console = console or Console()
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    agent, curriculum_cfg = config.agent, config.curriculum
    torch.manual_seed(config.seed)

    curriculum = Curriculum(curriculum_cfg)
    scenario = builders.stage_scenario_config(curriculum_cfg.stages[0])
    actor = builders.make_actor(agent, scenario)
    critic = builders.make_critic(agent, scenario)
    env = builders.make_env(curriculum.stage, agent.collector.num_envs, config.device, config.seed)
    loss, target_updater = builders.make_loss(agent, actor, critic, env)
    exploration = builders.make_exploration(agent, env)
    optimizers = builders.make_optimizer(agent, loss)
    replay = builders.make_replay_buffer(agent, config.device)
    frames = updates = evaluations = 0
    last_eval: dict[str, float] = {}

    checkpoint_path = run_dir / "checkpoint.pt"
    if resume:
        payload = load_checkpoint(checkpoint_path, restore_rng=True)
        _check_resumable(config, payload)
        loss.load_state_dict(payload["loss"])
        for name, optimizer in optimizers.items():
            optimizer.load_state_dict(payload["optimizers"][name])
        exploration.load_state_dict(payload["exploration"])
        curriculum.state = CurriculumState(**payload["curriculum"])
        frames, updates, evaluations = payload["frames"], payload["updates"], payload["evaluations"]
        last_eval = payload.get("last_eval", {})
        if payload.get("replay") is not None:
            replay.extend(payload["replay"])
        env = builders.make_env(
            curriculum.stage, agent.collector.num_envs, config.device, config.seed + frames
        )
        console.print(f"resumed {run_dir} at {frames:,} frames, stage {curriculum.state.stage}")
    _write_config(config, run_dir)
    metrics = MetricsLog(
        run_dir / "metrics.csv", run_dir / "tensorboard" if config.tensorboard else None
    )
    if frames == 0:
        metrics.log(0, {"curriculum/stage": 0})

    def checkpoint() -> None:
        save_checkpoint(
            checkpoint_path,
            {
                "config": config.model_dump(),
                "actor": actor.state_dict(),
                "loss": loss.state_dict(),
                "optimizers": {name: opt.state_dict() for name, opt in optimizers.items()},
                "exploration": exploration.state_dict(),
                "curriculum": curriculum.state.to_dict(),
                "frames": frames,
                "updates": updates,
                "evaluations": evaluations,
                "last_eval": last_eval,
                # only the filled part of the buffer (its storage is allocated in full)
                "replay": replay.storage[: len(replay)].clone()
                if config.save_replay and len(replay)
                else None,
            },
        )

    policy = TensorDictSequential(actor, exploration)
    returns = EpisodeReturns()
    commander = PolicyCommander(actor)
    next_eval = (frames // curriculum_cfg.eval_every_frames + 1) * curriculum_cfg.eval_every_frames
    next_checkpoint = frames + config.checkpoint_every_frames
    timing = {"collect": 0.0, "update": 0.0}
    result = TrainResult(frames, updates, curriculum.state.stage)
    progress = Progress(
        TextColumn("[bold]{task.fields[stage]}"),
        BarColumn(),
        TextColumn("{task.completed:,.0f}/{task.total:,.0f} frames"),
        TextColumn("{task.fields[fps]} fps"),
        TextColumn("{task.fields[status]}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
    )
    task = progress.add_task(
        "train",
        total=config.total_frames,
        completed=frames,
        stage=curriculum.stage.name,
        fps="-",
        status="",
    )
    try:
        with progress:
            while frames < config.total_frames:
                env_factory = functools.partial(
                    builders.make_env,
                    curriculum.stage,
                    agent.collector.num_envs,
                    config.device,
                    config.seed + frames,
                )
                collector = builders.make_collector(
                    agent,
                    env,
                    policy,
                    make_env_fn=env_factory,
                    total_frames=config.total_frames - frames,
                    init_random_frames=max(0, agent.collector.init_random_frames - frames),
                )
                stage_changed = False
                tick = time.perf_counter()
                for batch in collector:
                    timing["collect"] += time.perf_counter() - tick
                    frames += batch.numel()
                    stored = batch.reshape(-1).clone()
                    stored["next", "commander", "reward"] *= agent.loss.reward_scale
                    replay.extend(stored)
                    exploration.step(batch.numel())
                    tick = time.perf_counter()
                    losses = {}
                    if frames >= agent.collector.init_random_frames:
                        losses = _update(agent, loss, target_updater, optimizers, replay, updates)
                        updates += agent.collector.updates_per_batch
                    timing["update"] += time.perf_counter() - tick
                    collector.update_policy_weights_()
                    metrics.log(
                        frames,
                        {
                            **_batch_metrics(batch),
                            **returns.update(batch),
                            **losses,
                            "train/sigma": float(exploration.sigma),
                            **_perf(timing, frames, updates),
                        },
                    )
                    if frames >= next_eval:
                        next_eval += curriculum_cfg.eval_every_frames
                        evaluations += 1
                        gifs = (
                            {}
                            if (
                                curriculum_cfg.gif_every_evals
                                and evaluations % curriculum_cfg.gif_every_evals == 0
                            )
                            else None
                        )
                        last_eval = evaluate(
                            commander,
                            curriculum.stage,
                            curriculum_cfg.eval_episodes,
                            frames_out=gifs,
                        )
                        metrics.log(frames, last_eval)
                        _write_gifs(run_dir, gifs, frames)
                        plot_reward_curve(run_dir / "metrics.csv", run_dir / "reward_curve.png")
                        stage_changed = curriculum.after_evaluation(last_eval, frames)
                    else:
                        stage_changed = curriculum.check_budget(frames)
                    if frames >= next_checkpoint:
                        next_checkpoint += config.checkpoint_every_frames
                        checkpoint()
                    progress.update(
                        task,
                        completed=frames,
                        stage=curriculum.stage.name,
                        fps=f"{frames / max(sum(timing.values()), 1e-9):,.0f}",
                        status=_status(last_eval),
                    )
                    if stage_changed:
                        metrics.log(frames, {"curriculum/stage": curriculum.state.stage})
                        console.print(f"{frames:,} frames: stage -> {curriculum.stage.name}")
                        break
                    tick = time.perf_counter()
                collector.shutdown()
                if stage_changed:
                    env = builders.make_env(
                        curriculum.stage,
                        agent.collector.num_envs,
                        config.device,
                        config.seed + frames,
                    )
                    returns = EpisodeReturns()
    except KeyboardInterrupt:
        checkpoint()
        metrics.close()
        console.print(f"interrupted at {frames:,} frames; checkpoint saved to {checkpoint_path}")
        result = TrainResult(frames, updates, curriculum.state.stage, last_eval, interrupted=True)
        return result
    gifs: dict[str, list] = {}
    last_eval = evaluate(commander, curriculum.stage, curriculum_cfg.eval_episodes, frames_out=gifs)
    metrics.log(frames, {**last_eval, **_perf(timing, frames, updates)})
    metrics.close()
    _write_gifs(run_dir, gifs, frames)
    checkpoint()
    plot_reward_curve(run_dir / "metrics.csv", run_dir / "reward_curve.png")
    return TrainResult(frames, updates, curriculum.state.stage, last_eval)


def _update(agent, loss, target_updater, optimizers, replay, updates_done) -> dict[str, float]:
    """`updates_per_batch` critic steps; the actor and targets every `policy_delay`."""
    total_q = total_actor = 0.0
    actor_steps = 0
    for index in range(agent.collector.updates_per_batch):
        sample = replay.sample()
        values = loss(sample)
        update_actor = (updates_done + index) % agent.loss.policy_delay == 0
        objective = values["loss_qvalue"] + (values["loss_actor"] if update_actor else 0.0)
        for optimizer in optimizers.values():
            optimizer.zero_grad(set_to_none=True)
        objective.backward()
        for optimizer in optimizers.values():
            params = [p for group in optimizer.param_groups for p in group["params"]]
            torch.nn.utils.clip_grad_norm_(params, agent.optim.grad_clip)
        optimizers["critic"].step()
        total_q += values["loss_qvalue"].item()
        if update_actor:
            optimizers["actor"].step()
            target_updater.step()
            total_actor += values["loss_actor"].item()
            actor_steps += 1
    result = {"loss/qvalue": total_q / agent.collector.updates_per_batch}
    if actor_steps:
        result["loss/actor"] = total_actor / actor_steps
    return result


def _batch_metrics(batch) -> dict[str, float]:
    """Mean reward per frame and figures of the episodes that ended in the batch."""
    done = batch["next", "done"].squeeze(-1)
    out = {"train/reward": float(batch["next", "commander", "reward"].mean())}
    if bool(done.any()):
        info = batch["next", "info"]
        out["train/episodes"] = float(done.sum())
        out["train/eliminated"] = float(info["eliminated"][done].float().mean())
        out["train/leaked"] = float(info["leaked"][done].float().mean())
    return out


class EpisodeReturns:
    """Running return of every collector environment across batches of (B, T) frames."""

    def __init__(self) -> None:
        self.running: torch.Tensor | None = None

    def update(self, batch) -> dict[str, float]:
        batch = batch.reshape(-1, batch.shape[-1])  # (envs [x collectors], time)
        reward = batch["next", "commander", "reward"].reshape(batch.shape)
        done = batch["next", "done"].reshape(batch.shape)
        if self.running is None or self.running.shape[0] != reward.shape[0]:
            self.running = torch.zeros(reward.shape[0])
        finished = []
        for t in range(reward.shape[1]):
            self.running += reward[:, t]
            finished += self.running[done[:, t]].tolist()
            self.running[done[:, t]] = 0.0
        return {"train/episode_return": sum(finished) / len(finished)} if finished else {}


def _perf(timing: dict[str, float], frames: int, updates: int) -> dict[str, float]:
    return {
        "perf/fps": frames / max(timing["collect"], 1e-9),
        "perf/updates_per_s": updates / max(timing["update"], 1e-9),
        "perf/collect_seconds": timing["collect"],
        "perf/update_seconds": timing["update"],
    }


def _status(last_eval: dict[str, float]) -> str:
    if not last_eval:
        return "eval: -"
    return (
        f"eval: elim {last_eval['eval/elimination_rate']:.0%} "
        f"leak {last_eval['eval/leak_rate']:.0%} ret {last_eval['eval/return']:.1f}"
    )


def _write_gifs(run_dir: Path, gifs: dict[str, list] | None, frames: int) -> None:
    if not gifs:
        return
    from swarm_marl.envs.render import write_video

    for name, shots in gifs.items():
        write_video(shots, run_dir / "episodes" / f"{frames:08d}_{name}.gif")


__all__ = ["TrainResult", "evaluate", "plot_reward_curve", "read_metrics", "train"]
