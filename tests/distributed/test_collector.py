"""Training with TorchRL's RayCollector (`collector.backend=ray`): remote batched envs,
weights pushed to the workers after updates."""

from __future__ import annotations

import math
import time

import pytest
import torch
from tensordict.nn import TensorDictSequential

from swarm_marl.train import builders, load_run_config
from swarm_marl.train.loop import TrainingRun, load_checkpoint, read_metrics

pytestmark = pytest.mark.slow  # a local Ray instance and training runs

pytest.importorskip("ray")

SMALL = ["commander.spawn.0.count=12", "adversary.spawn.0.count=6", "max_cycles=12"]
RAY_COLLECTOR = [
    "collector.backend=ray",
    "collector.num_workers=2",
    "collector.num_envs=4",
    "collector.frames_per_batch=32",  # 2 workers x 4 envs x 4 steps
    "collector.init_random_frames=32",
    "collector.updates_per_batch=2",
    "total_frames=96",
    "eval_every_frames=100000",
    "eval_episodes=1",
    "agent.network.features=16",
    "agent.network.hidden=[16]",
    "agent.replay.size=1024",
    "agent.replay.batch_size=16",
    *[f"curriculum.stages.0.overrides.paper_s1={SMALL}".replace("'", "")],
]


def test_weights_reach_the_workers_after_an_update(ray_instance):
    config = load_run_config("s1_only", "td3_small", RAY_COLLECTOR)
    stage, agent = config.curriculum.stages[0], config.agent
    env = builders.make_env(stage, 4)
    actor = builders.make_actor(agent, builders.stage_scenario_config(stage))
    collector = builders.make_collector(
        agent,
        env,
        TensorDictSequential(actor),  # deterministic: actions are the actor's output
        total_frames=64,
        make_env_fn=lambda: builders.make_env(stage, 4),
    )
    try:
        batches = iter(collector)
        first = next(batches)[("commander", "action")]
        last_layer = [m for m in actor.module.modules() if isinstance(m, torch.nn.Linear)][-1]
        with torch.no_grad():  # every action becomes tanh(0.5) once the workers have these
            last_layer.weight.zero_()
            last_layer.bias.fill_(0.5)
        collector.update_policy_weights_()
        second = next(batches)[("commander", "action")]
    finally:
        collector.shutdown()
    expected = math.tanh(0.5)
    assert not torch.allclose(first, torch.full_like(first, expected))
    assert torch.allclose(second, torch.full_like(second, expected), atol=1e-6)


def _wait_until_dead(ray, actor) -> None:
    """`ray.kill` is asynchronous: the worker dies between two batches, as one killed by
    the system would."""
    from ray.exceptions import RayActorError

    with pytest.raises(RayActorError):
        for _ in range(600):
            ray.get(actor.__ray_ready__.remote())
            time.sleep(0.1)


def test_a_ray_run_collects_on_workers_and_resumes_after_a_killed_worker(
    ray_instance, tmp_path, monkeypatch, capsys
):
    """A tiny training run on two Ray workers; a real `ray.kill` of a collector actor
    after its first batch ends it in one line naming the error and the resume command,
    exit 2, the run folder kept; `--resume` then finishes the run on Ray workers."""
    from torchrl.collectors.distributed import RayCollector

    from swarm_marl.cli import main

    built, shapes, killed = [], [], []
    make_collector = builders.make_collector

    def spy(*args, **kwargs):
        collector = make_collector(*args, **kwargs)
        built.append(collector)
        return collector

    monkeypatch.setattr(builders, "make_collector", spy)
    original_after_batch = TrainingRun._after_batch

    def after_batch(self, batch, stop):
        shapes.append(tuple(batch.shape))
        changed = original_after_batch(self, batch, stop)
        if not killed:
            killed.append(self.collector.remote_collectors[0])
            ray_instance.kill(killed[0], no_restart=True)
            _wait_until_dead(ray_instance, killed[0])
        return changed

    monkeypatch.setattr(TrainingRun, "_after_batch", after_batch)
    run = tmp_path / "run"
    overrides = [item for o in RAY_COLLECTOR for item in ("--set", o)]
    code = main(["train", "s1_only", "--agent", "td3_small", *overrides, "--run-dir", str(run)])
    out = capsys.readouterr().out
    assert killed and code == 2 and "Traceback" not in out
    assert "collector worker died" in out and "swarm-marl train --resume" in " ".join(out.split())
    assert main(["train", "--resume", str(run)]) == 0
    assert [type(c) for c in built] == [RayCollector] * 2
    assert all(c.num_workers == 2 for c in built)
    assert set(shapes) == {(2, 4, 4)}  # (workers, envs per worker, steps)
    finished = load_checkpoint(run)
    assert finished["frames"] == 96 and finished["updates"] == 3 * 2  # from 32 frames on
    assert read_metrics(run / "metrics.csv")["perf/fps"] and (run / "policy.pt").is_file()
    # TorchRL's 60 s for the workers to join the weight sync was too short under load
    from torchrl.weight_update import _ray as ray_weight_sync

    assert ray_weight_sync._DIST_TIMEOUT >= builders.WEIGHT_SYNC_TIMEOUT
