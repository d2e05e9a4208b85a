"""The TD3 training loop, top to bottom: collect, store, update, evaluate, promote, save.

A run folder holds `config.yaml` (the resolved config), `metrics.csv` (see
`swarm_marl.train.metrics`), `checkpoint.pt` + `replay-<frames>.pt` (everything needed
to resume) and `policy.pt` (the actor alone, for eval/play/render), `reward_curve.png`,
episode GIFs and, with `tensorboard: true`, TensorBoard event files in `tensorboard/`.

The folder is locked while a run uses it. SIGINT (Ctrl-C) and SIGTERM stop the run
between gradient steps: it saves a checkpoint and returns with `exit_code` 130 / 143;
`resume=True` continues from the last checkpoint, cutting metrics logged after it.

Exact resume. A checkpoint also holds the collection side at its batch boundary (its
`collection` entry, see `swarm_marl.train.checkpoint`): every environment's episode in
progress (engine state: units, counters, random streams, observer warm starts, group
memory, opponent drivers - a pool's member per environment and its stream, scripted
strategies' memory), the collector's carried observations and trajectory ids, and the
running episode returns; with the RNG states, the replay buffer's write position and the
learner's state saved beside it. A resumed run (after `kill -9` at any moment, too)
rebuilds its env and collector, loads that state into them, sets the global RNG states
of the moment of saving again, and collects the very batch the uninterrupted run
collected next: the same weights, checkpoints and metrics (but `perf/` timings). After a
stage change the next stage starts new environments either way (seed + frames).

Where the continuation is not exact (a warning says so on resume):
* checkpoints of older versions (no `collection` entry): environments restart from
  seed + frames;
* `save_replay: false` (or a replay file gone missing): the replay buffer starts empty;
* `collector.backend` `process` or `ray`: the workers' environments, carried
  observations and torch generators (exploration noise) live in other processes and are
  not saved; their environments restart from seed + frames;
* a SIGINT / SIGTERM stop that skipped gradient steps or an evaluation of its last
  batch (the usual case once updates have begun): the episodes continue, but the
  skipped work is not redone;
* resuming with another seed or device (a warm start from another run's checkpoint,
  said on the console) or another opponent: new environments.
Extending a finished run (a larger `total_frames`) continues its episodes, after the
final evaluation the shorter run made.
"""

from __future__ import annotations

import contextlib
import functools
import multiprocessing
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
import yaml
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from tensordict.nn import TensorDictSequential

import swarm_marl.train.builders as builders
from swarm_marl.files import atomic_write_text
from swarm_marl.train.checkpoint import (
    COLLECTION_FORMAT,
    CheckpointError,
    load_checkpoint,
    load_replay,
    replay_name,
    restore_rng_state,
    save_checkpoint,
    save_policy,
    save_replay,
)
from swarm_marl.train.config import RunConfig
from swarm_marl.train.curriculum import Curriculum, CurriculumState
from swarm_marl.train.learner import Learner
from swarm_marl.train.metrics import (
    EpisodeReturns,
    MetricsLog,
    batch_metrics,
    eval_status,
    perf_metrics,
    plot_reward_curve,
    read_metrics,
)
from swarm_marl.train.policy import PolicyAgent
from swarm_marl.train.prior import TeacherLabels, collect_prior, prior_policy
from swarm_marl.train.run_evaluation import evaluate, evaluate_baselines, write_gifs
from swarm_marl.train.run_folder import RunFolder, RunFolderError
from swarm_marl.train.stopping import StopRequest, ignore_interrupts_in_worker
from swarm_marl.train.transitions import replay_rows

PRIOR_SEED_OFFSET = 1_000_003  # prior episodes apart from the training environments' seeds
UNSAVED = "unsaved"  # a collection kind: the collector's state could not be saved


@dataclass
class TrainResult:
    frames: int
    updates: int
    stage: int
    last_eval: dict[str, float] = field(default_factory=dict)
    interrupted: bool = False
    exit_code: int = 0
    """130 after SIGINT, 143 after SIGTERM (the run saved a checkpoint first), else 0."""
    baselines: dict[str, dict[str, float]] = field(default_factory=dict)
    """Final-stage evaluation of the heuristic and random commanders on the same episodes
    (commander runs only)."""


def _write_config(config: RunConfig, run_dir: Path) -> None:
    atomic_write_text(run_dir / "config.yaml", yaml.safe_dump(config.model_dump(), sort_keys=False))


def _check_resumable(config: RunConfig, payload: dict[str, Any]) -> None:
    try:
        saved = RunConfig.model_validate(payload["config"])
    except ValueError as exc:
        raise CheckpointError(f"checkpoint holds an invalid run config ({exc})") from None
    if saved.side != config.side:
        raise CheckpointError(
            f"checkpoint trained the {saved.side}; it cannot resume as the {config.side}"
        )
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


def _worker_env(*args, **kwargs):
    """Env factory for collector worker processes: Ctrl-C is handled by the parent."""
    if multiprocessing.parent_process() is not None:
        ignore_interrupts_in_worker()
    return builders.make_env(*args, **kwargs)


def _is_worker_death(exc: BaseException) -> bool:
    """A Ray collector actor that died (killed, out of memory, node lost), or the gloo
    weight-sync group it left behind; checked by name, so Ray stays optional."""
    module = type(exc).__module__ or ""
    if module.startswith("ray") and type(exc).__name__ in (
        "ActorDiedError",
        "RayActorError",
        "ActorUnavailableError",
        "NodeDiedError",
    ):
        return True
    return isinstance(exc, RuntimeError) and "gloo" in str(exc).lower()


class TrainingRun:
    """One run's state between batches; `run()` trains until done or stopped."""

    def __init__(self, config: RunConfig, folder: RunFolder, resume: bool, console: Console):
        self.config, self.folder, self.console = config, folder, console
        self.run_dir = folder.path
        self.agent = config.agent
        torch.manual_seed(config.seed)
        self.curriculum = Curriculum(config.curriculum)
        self.frames = self.updates = self.evaluations = 0
        self.last_eval: dict[str, float] = {}
        self.last_eval_frames = -1
        self.timing = {"collect": 0.0, "update": 0.0}
        self.collector: Any = None
        """The current stage's collector while it runs."""
        self._collection: dict[str, Any] | str | None = None
        """The collector's state when it stopped, for the saves after it shut down
        (`UNSAVED` where it cannot be saved; None: no collector has run `self.env`)."""
        self._resume: dict[str, Any] | None = None
        """A checkpoint's collection state and RNG states, for the first collector."""
        self._cut_short = False
        """A stop request skipped gradient steps or an evaluation of a batch (the run no
        longer follows the uninterrupted one; its checkpoints say so)."""
        self.env = self._make_env()
        self.learner = Learner.build(config, self.env)
        self.returns = EpisodeReturns(builders.side_keys(config.side)["reward"])
        if resume:
            self._restore()
            self.env = self._make_env()
        _write_config(config, self.run_dir)
        self.metrics = MetricsLog(
            self.run_dir / "metrics.csv",
            self.run_dir / "tensorboard" if config.tensorboard else None,
            keep_until_frames=self.frames if resume else None,
        )
        if self.frames == 0:
            self.metrics.log(0, {"curriculum/stage": 0})
        self.reward_key = builders.side_keys(config.side)["reward"]
        self.agent_policy = PolicyAgent(self.learner.actor, config.side)
        self.policy = TensorDictSequential(self.learner.actor, self.learner.exploration)
        every = config.curriculum.eval_every_frames
        self.next_eval = (self.frames // every + 1) * every
        self.next_checkpoint = self.frames + config.checkpoint_every_frames

    # ------------------------------------------------------------------ pieces
    def _make_env(self):
        return builders.make_env(
            self.curriculum.stage,
            self.agent.collector.num_envs,
            self.config.device,
            self.config.seed + self.frames,
            side=self.config.side,
            opponent=self.config.opponent,
        )

    def _restore(self) -> None:
        path = self.run_dir / "checkpoint.pt"
        payload = load_checkpoint(path, restore_rng=True)
        _check_resumable(self.config, payload)
        try:
            self.learner.load_state_dict(payload)
            self.curriculum.state = CurriculumState(**payload["curriculum"])
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise CheckpointError(f"{path}: damaged training state ({message})") from None
        self.frames, self.updates = payload["frames"], payload["updates"]
        self.evaluations = payload["evaluations"]
        self.last_eval = payload.get("last_eval", {})
        self.last_eval_frames = payload.get("last_eval_frames", -1)
        self.timing.update(payload.get("timing", {}))
        replay = payload.get("replay_file")
        if replay and (self.run_dir / replay).is_file():
            self.learner.replay.extend(load_replay(self.run_dir / replay))
            _set_write_position(self.learner.replay, payload.get("replay_writer"))
        elif replay:
            warnings.warn(
                f"{self.run_dir / replay} is missing; resuming with an empty replay buffer",
                stacklevel=3,
            )
        elif self.frames:
            warnings.warn(
                f"{path} names no replay file (save_replay: false): resuming with an empty "
                "replay buffer, so the run continues differently from an uninterrupted one",
                stacklevel=3,
            )
        self._plan_continuation(path, payload)
        self.console.print(
            f"resumed {escape(str(self.run_dir))} at {self.frames:,} frames, "
            f"stage {self.curriculum.state.stage}"
        )

    def _collection_setup(self) -> dict[str, Any]:
        """What else a saved collection state needs to fit this run (the agent and the
        curriculum are checked by `_check_resumable`, the opponent by the engines)."""
        return {"seed": self.config.seed, "device": str(self.config.device)}

    def _plan_continuation(self, path: Path, payload: dict[str, Any]) -> None:
        """Decide from the checkpoint's `collection` entry how collection continues: from
        the saved episodes (`self._resume`, loaded into the first collector) or, as
        before, from new environments; say where that is not exact (module docstring)."""
        record = payload.get("collection")
        inexact = "so the run continues differently from an uninterrupted one"
        if not isinstance(record, dict) or record.get("format") != COLLECTION_FORMAT:
            warnings.warn(
                f"{path} holds no collection state (an older version wrote it): the "
                f"environments restart from seed + frames, {inexact}",
                stacklevel=4,
            )
            return
        if record.get("setup") != self._collection_setup():
            self.console.print(
                f"the checkpoint's environments were made for {record.get('setup')}, this run "
                f"uses {self._collection_setup()}: new environments from seed + frames"
            )
            return
        if not record.get("exact", False):
            warnings.warn(
                f"{path} was saved after a stop request skipped gradient steps or an "
                "evaluation of a batch: the episodes continue, but the run differs from an "
                "uninterrupted one",
                stacklevel=4,
            )
        if record["kind"] == UNSAVED:
            warnings.warn(
                f"collector.backend={self.agent.collector.backend}: the worker processes' "
                f"environments and generators were not saved; they restart from seed + "
                f"frames, {inexact}",
                stacklevel=4,
            )
        elif record["kind"] == "continue":
            self._resume = {"state": record["state"], "rng": payload["rng"]}

    def _collection_record(self, fresh: bool, exact: bool) -> dict[str, Any]:
        """The checkpoint's `collection` entry (see `swarm_marl.train.checkpoint`)."""
        record: dict[str, Any] = {
            "format": COLLECTION_FORMAT,
            "setup": self._collection_setup(),
            "exact": exact,
            "kind": "fresh",
        }
        if fresh:  # the next stage's new environments, as a resumed run makes them
            return record
        if self.collector is not None:
            state = builders.collector_state(self.collector, self.env) or UNSAVED
        else:
            state = self._collection
        if state is None:  # no collector has run `self.env` (new environments) yet
            return record
        if state == UNSAVED:
            record["kind"] = UNSAVED
            return record
        running = self.returns.running
        record["kind"] = "continue"
        record["state"] = {**state, "returns": None if running is None else running.clone()}
        return record

    def save(self, fresh_envs: bool = False, exact: bool = True) -> None:
        """Replay file first, then the checkpoint naming it, then the policy file.

        `fresh_envs`: the run continues with new environments (a stage change), so no
        episode state is saved; `exact`: False once a stop request cut a batch short
        (skipped gradient steps or an evaluation): a resumed run warns that it is not an
        exact continuation.
        """
        collection = self._collection_record(fresh_envs, exact)
        replay = self.learner.replay
        replay_file = None
        if self.config.save_replay and len(replay):
            replay_file = replay_name(self.frames)
            # only the filled part of the buffer (its storage is allocated in full)
            save_replay(self.run_dir / replay_file, replay.storage[: len(replay)])
        stage0 = builders.stage_scenario_config(self.config.curriculum.stages[0]).model_dump()
        save_checkpoint(
            self.run_dir / "checkpoint.pt",
            {
                "config": self.config.model_dump(),
                "scenario": stage0,  # what the actor's layout comes from
                "side": self.config.side,
                **self.learner.state_dict(),
                "curriculum": self.curriculum.state.to_dict(),
                "frames": self.frames,
                "updates": self.updates,
                "evaluations": self.evaluations,
                "last_eval": self.last_eval,
                "last_eval_frames": self.last_eval_frames,
                "replay_file": replay_file,
                "replay_writer": _write_position(replay),
                "timing": dict(self.timing),
                "collection": collection,
            },
        )
        for stale in self.run_dir.glob("replay-*.pt"):
            if stale.name != replay_file:
                stale.unlink(missing_ok=True)
        save_policy(
            self.run_dir / "policy.pt",
            self.learner.actor.module.state_dict(),
            agent=self.config.agent.model_dump(),
            scenario=stage0,
            side=self.config.side,
            metadata={"frames": self.frames, "stage": self.curriculum.state.stage},
        )

    def _evaluate(self, final: bool) -> None:
        cfg = self.config.curriculum
        self.evaluations += 1
        scheduled_gif = cfg.gif_every_evals and self.evaluations % cfg.gif_every_evals == 0
        gifs: dict[str, list] | None = {} if final or scheduled_gif else None
        self.last_eval = evaluate(
            self.agent_policy,
            self.curriculum.stage,
            cfg.eval_episodes,
            frames_out=gifs,
            opponent=self.config.opponent,
        )
        self.last_eval_frames = self.frames
        self.metrics.log(self.frames, self.last_eval)
        write_gifs(self.run_dir, gifs, self.frames)
        plot_reward_curve(self.run_dir / "metrics.csv", self.run_dir / "reward_curve.png")

    def _after_batch(self, batch, stop: StopRequest) -> bool:
        """Store, update, log, evaluate, promote, save; True when the stage changed."""
        agent, cfg = self.agent, self.config.curriculum
        self.frames += batch.numel()
        self.learner.replay.extend(
            replay_rows(
                batch,
                self.reward_key,
                builders.side_keys(self.config.side)["done"],
                agent.loss.reward_scale,
                agent.loss.n_step,
                agent.loss.gamma,
            )
        )
        self.learner.exploration.step(batch.numel())
        tick = time.perf_counter()
        losses: dict[str, float] = {}
        if self.frames >= agent.collector.init_random_frames:
            losses, steps = self.learner.update(agent, self.updates, stop)
            self.updates += steps
            self._cut_short |= steps < agent.collector.updates_per_batch
        self.timing["update"] += time.perf_counter() - tick
        self.metrics.log(
            self.frames,
            {
                **batch_metrics(batch, self.reward_key),
                **self.returns.update(batch),
                **losses,
                "train/sigma": float(self.learner.exploration.sigma),
                **perf_metrics(self.timing, self.frames, self.updates),
            },
        )
        final = self.frames >= self.config.total_frames
        stage_changed = False
        due = self.frames >= self.next_eval or final
        self._cut_short |= due and stop.requested
        if due and not stop.requested:
            self.next_eval = (self.frames // cfg.eval_every_frames + 1) * cfg.eval_every_frames
            self._evaluate(final)
            if not final:
                stage_changed = self.curriculum.after_evaluation(self.last_eval, self.frames)
        else:
            stage_changed = self.curriculum.check_budget(self.frames)
        if stage_changed:
            self.metrics.log(self.frames, {"curriculum/stage": self.curriculum.state.stage})
            self.console.print(f"{self.frames:,} frames: stage -> {self.curriculum.stage.name}")
        if self.frames >= self.next_checkpoint or stage_changed:
            self.next_checkpoint = self.frames + self.config.checkpoint_every_frames
            self.save(fresh_envs=stage_changed, exact=not self._cut_short)
        return stage_changed

    def _prepare_prior(self, stop: StopRequest) -> None:
        """Heuristic transitions of the current stage (collected again on a stage change or
        a resume, from a seed of their own); the warm start before the first online batch."""
        cfg = self.agent.prior
        stage = self.curriculum.state.stage
        if cfg.source == "none" or self.learner.prior_stage == stage:
            return
        tick = time.perf_counter()
        seed = self.config.seed + PRIOR_SEED_OFFSET + stage
        env = builders.make_env(
            self.curriculum.stage,
            self.agent.collector.num_envs,
            self.config.device,
            seed,
            opponent=self.config.opponent,
        )
        prior = collect_prior(
            env,
            cfg.frames,
            self.agent.collector.frames_per_batch,
            self.agent.loss.reward_scale,
            seed=seed,
            source=cfg.source,
            side=self.config.side,
            n_step=self.agent.loss.n_step,
            gamma=self.agent.loss.gamma,
            labelled=cfg.label_online,
        )
        self.learner.set_prior(prior)
        self.learner.prior_stage = stage
        elapsed = time.perf_counter() - tick
        self.timing["prior"] = self.timing.get("prior", 0.0) + elapsed
        message = f"prior: {prior.shape[0]:,} frames of {cfg.source} ({elapsed:.1f} s)"
        if self.frames == 0 and self.updates == 0 and cfg.pretrain_updates:
            tick = time.perf_counter()
            figures = self.learner.pretrain(self.agent, cfg.pretrain_updates, stop)
            self.metrics.log(0, figures)
            elapsed = time.perf_counter() - tick
            self.timing["prior"] += elapsed
            message += (
                f"; warm start {cfg.pretrain_updates:,} updates "
                f"(cloning loss {figures['pretrain/bc']:.3f}, {elapsed:.1f} s)"
            )
        self.console.print(message)

    def _make_collector(self):
        agent = self.agent
        return builders.make_collector(
            agent,
            self.env,
            self._collection_policy(),
            make_env_fn=functools.partial(
                _worker_env,
                self.curriculum.stage,
                agent.collector.num_envs,
                self.config.device,
                self.config.seed + self.frames,
                side=self.config.side,
                opponent=self.config.opponent,
            ),
            total_frames=self.config.total_frames - self.frames,
            init_random_frames=max(0, agent.collector.init_random_frames - self.frames),
            ray=self.config.ray,
        )

    def _resumed_collector(self, collector):
        """`collector` continuing the checkpoint's batch boundary: the saved episodes,
        carried data and running returns loaded, then the RNG states of the moment of
        saving set again (building the env, the prior and the collector drew from them).
        Where the saved state does not fit, a warning and new environments instead."""
        resume, self._resume = self._resume, None
        try:
            builders.load_collector_state(collector, self.env, resume["state"])
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            warnings.warn(
                f"the checkpoint's episodes could not be restored ({message}): new "
                "environments from seed + frames, so the run continues differently from "
                "an uninterrupted one",
                stacklevel=3,
            )
            collector.shutdown()
            self.env = self._make_env()
            return self._make_collector()
        returns = resume["state"].get("returns")
        self.returns.running = None if returns is None else returns.clone()
        restore_rng_state(resume["rng"])
        return collector

    def _train_stage(self, stop: StopRequest, progress: Progress, task) -> None:
        """Collect and learn on the current stage until it changes, the budget ends or a
        stop is requested."""
        self._prepare_prior(stop)
        collector = self._make_collector()
        if self._resume is not None:
            collector = self._resumed_collector(collector)
        self.collector, self._collection = collector, None
        stage_changed = False
        try:
            batches = iter(collector)
            while not (stage_changed or stop.requested):
                tick = time.perf_counter()
                with self._worker_deaths_in_one_line():
                    batch = next(batches, None)
                self.timing["collect"] += time.perf_counter() - tick
                if batch is None:
                    break
                stage_changed = self._after_batch(batch, stop)
                with self._worker_deaths_in_one_line():
                    builders.check_workers_alive(collector)
                    collector.update_policy_weights_()
                progress.update(
                    task,
                    completed=self.frames,
                    stage=self.curriculum.stage.name,
                    fps=f"{self.frames / max(sum(self.timing.values()), 1e-9):,.0f}",
                    status=eval_status(self.last_eval),
                )
            if not stage_changed:  # for the saves after the collector is gone
                self._collection = builders.collector_state(collector, self.env) or UNSAVED
        finally:
            self.collector = None
            try:
                collector.shutdown()
            except Exception as exc:  # a dead worker's shutdown: the run's error says it
                if not _is_worker_death(exc):
                    raise
        if stage_changed:
            self.env, self._collection = self._make_env(), None
            self.returns = EpisodeReturns(self.reward_key)

    @contextlib.contextmanager
    def _worker_deaths_in_one_line(self):
        """A dead collector worker: a checkpoint, then one line with the resume command."""
        try:
            yield
        except Exception as exc:
            if not _is_worker_death(exc):
                raise
            # the learner and replay as they stand; the collection restarts on resume
            self.collector, self._collection = None, UNSAVED
            self.save()
            message = str(exc).splitlines()[0] if str(exc) else "no message"
            raise RunFolderError(
                f"a collector worker died ({type(exc).__name__}: {message}); checkpoint "
                f"saved at {self.frames:,} frames: resume with `swarm-marl train --resume "
                f"{self.run_dir}`"
            ) from None

    def _collection_policy(self) -> TensorDictSequential:
        """Actor plus exploration noise; with `prior.label_online`, the prior source first,
        labelling each state of this stage's environments (`TeacherLabels`)."""
        prior = self.agent.prior
        if not prior.label_online:
            return self.policy
        seed = self.config.seed + PRIOR_SEED_OFFSET + self.curriculum.state.stage
        teacher = prior_policy(prior.source, self.env, self.config.side, seed)
        labels = TeacherLabels(teacher, self.config.side)
        return TensorDictSequential(labels, self.learner.actor, self.learner.exploration)

    def _progress(self) -> tuple[Progress, Any]:
        progress = Progress(
            TextColumn("[bold]{task.fields[stage]}"),
            BarColumn(),
            TextColumn("{task.completed:,.0f}/{task.total:,.0f} frames"),
            TextColumn("{task.fields[fps]} fps"),
            TextColumn("{task.fields[status]}"),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            console=self.console,
        )
        task = progress.add_task(
            "train",
            total=self.config.total_frames,
            completed=self.frames,
            stage=escape(self.curriculum.stage.name),
            fps="-",
            status=eval_status(self.last_eval),
        )
        return progress, task

    # ------------------------------------------------------------------ the run
    def run(self) -> TrainResult:
        progress, task = self._progress()
        with StopRequest() as stop:
            with progress:
                while self.frames < self.config.total_frames and not stop.requested:
                    self._train_stage(stop, progress, task)
            if stop.requested:
                self.save(exact=not self._cut_short)
                self.console.print(
                    f"{stop.name} at {self.frames:,} frames; checkpoint saved to "
                    f"{escape(str(self.run_dir / 'checkpoint.pt'))}"
                )
                return self._result(interrupted=True, exit_code=stop.exit_code)
            if self.last_eval_frames != self.frames:
                self._evaluate(final=True)
            self.save()
        result = self._result()
        if self.config.side == "commander":
            result.baselines = self._evaluate_baselines()
        return result

    def _evaluate_baselines(self) -> dict[str, dict[str, float]]:
        """Heuristic and random on the final evaluation's episodes, logged as `baseline/...`
        and drawn as reference lines on the reward curve."""
        cfg = self.config.curriculum
        baselines = evaluate_baselines(
            self.curriculum.stage, cfg.eval_episodes, opponent=self.config.opponent
        )
        self.metrics.log(
            self.frames,
            {f"baseline/{name}/return": m["eval/return"] for name, m in baselines.items()},
        )
        plot_reward_curve(self.run_dir / "metrics.csv", self.run_dir / "reward_curve.png")
        return baselines

    def _result(self, interrupted: bool = False, exit_code: int = 0) -> TrainResult:
        return TrainResult(
            self.frames,
            self.updates,
            self.curriculum.state.stage,
            self.last_eval,
            interrupted=interrupted,
            exit_code=exit_code,
        )

    def close(self) -> None:
        self.metrics.close()


def _write_position(replay) -> dict[str, int] | None:
    """The replay buffer's round-robin write position (where the next rows go)."""
    writer = getattr(replay, "_writer", None)
    cursor = getattr(writer, "_cursor", None)
    if not isinstance(cursor, int):
        return None
    return {"cursor": cursor, "write_count": int(getattr(writer, "_write_count", 0))}


def _set_write_position(replay, position: dict[str, int] | None) -> None:
    """After refilling a resumed buffer (from row 0, in storage order): write on where
    the saved buffer would have (a full buffer overwrites its oldest rows next)."""
    writer = getattr(replay, "_writer", None)
    if position is None or not isinstance(getattr(writer, "_cursor", None), int):
        return
    writer._cursor = int(position["cursor"])
    if hasattr(writer, "_write_count"):
        writer._write_count = int(position["write_count"])


def train(
    config: RunConfig,
    run_dir: str | Path,
    resume: bool = False,
    console: Console | None = None,
    overwrite: bool = False,
) -> TrainResult:
    """Train the commander through the curriculum; see the module docstring.

    A fresh run refuses a folder that already holds a run unless `overwrite`; `resume`
    continues the run held there.
    """
    mode = "resume" if resume else "overwrite" if overwrite else "new"
    with RunFolder.open(run_dir, mode) as folder:
        run = TrainingRun(config, folder, resume, console or Console())
        try:
            return run.run()
        finally:
            run.close()


__all__ = ["TrainResult", "TrainingRun", "evaluate", "plot_reward_curve", "read_metrics", "train"]
