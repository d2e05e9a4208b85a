"""A run killed at any moment and resumed equals the uninterrupted run.

The final `policy.pt`, the checkpoint's networks, optimisers and counters, the replay
file and every metric but the `perf/` timings must be bit-identical (the checkpoint's
collection state, see `swarm_marl.train.loop`). A crash is a `Crash` raised inside the
run (nothing is saved on the way out, as after `kill -9`), or a real SIGKILL of a
training process; both at fixed frame counts, so nothing depends on timing.
"""

from __future__ import annotations

import io
import json
import math
import os
import random
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from rich.console import Console

from swarm_marl.engine import SwarmEngagement
from swarm_marl.sides.policy_files import save_policy
from swarm_marl.train import builders, load_run_config, train
from swarm_marl.train import checkpoint as ckpt
from swarm_marl.train import loop as train_loop
from swarm_marl.train.config import RunConfig
from swarm_marl.train.metrics import read_metrics

REPO = Path(__file__).resolve().parents[2]
TINY = [  # curricula/selfplay_smoke.yaml's training overrides, checkpoints every 128 frames
    "total_frames=640",
    "eval_every_frames=512",
    "eval_episodes=2",
    "checkpoint_every_frames=128",
    "agent.collector.num_envs=8",
    "agent.collector.frames_per_batch=64",
    "agent.collector.init_random_frames=128",
    "agent.collector.updates_per_batch=4",
    "agent.network.features=32",
    "agent.network.hidden=[32]",
    "agent.replay.size=4096",
]
SMALL_SWARMS = ["commander.spawn.0.count=20", "adversary.spawn.0.count=10"]
QUIET = Console(quiet=True)


class Crash(BaseException):
    """Raised inside a run: it propagates past every handler, so nothing is saved."""


def run_config(
    extra: list[str] = (),
    scenario: list[str] = (),
    stages: list[dict[str, Any]] | None = None,
) -> RunConfig:
    """The tiny run: `extra` run overrides, `scenario` overrides on every stage."""
    data = load_run_config("s1_only", "td3_small", [*TINY, *extra]).model_dump()
    if stages is not None:
        data["curriculum"]["stages"] = stages
    for stage in data["curriculum"]["stages"]:
        own = stage.setdefault("overrides", {})
        for name in stage["scenarios"]:
            own[name] = [*SMALL_SWARMS, *scenario, *own.get(name, [])]
    return RunConfig.model_validate(data)


@pytest.fixture
def quick_evaluation(monkeypatch):
    """Evaluations without episode GIFs and without the final baselines (pictures and
    figures after the last update, the slow part of a tiny run); training is unchanged."""
    evaluate_quickly(monkeypatch.setattr)


def seed_global_rngs() -> None:
    """numpy's and Python's global generators, which a checkpoint saves and restores but
    training never seeds: a run in another process starts from the same states."""
    np.random.seed(0)
    random.seed(0)


def evaluate_quickly(setattr: Callable[[Any, str, Any], None]) -> None:
    """`quick_evaluation` with `setattr` (a monkeypatch's, or the builtin in a child)."""
    evaluate = train_loop.evaluate

    def without_gifs(*args, frames_out=None, **kwargs):
        return evaluate(*args, frames_out=None, **kwargs)

    setattr(train_loop, "evaluate", without_gifs)
    setattr(train_loop.TrainingRun, "_evaluate_baselines", lambda self: {})


def _crash_past(frames: int, action: Callable[[], None]):
    """`TrainingRun._after_batch` that calls `action` on the batch taking the run past
    `frames` (that batch is lost, as in a kill while it was collected)."""
    after_batch = train_loop.TrainingRun._after_batch

    def patched(self, batch, stop):
        if self.frames + batch.numel() > frames:
            action()
        return after_batch(self, batch, stop)

    return patched


def _raise_crash() -> None:
    raise Crash


def crash_and_resume(config: RunConfig, folder: Path, monkeypatch, *crash_at: int) -> list:
    """Train into `folder`, crashing past each of `crash_at` (resuming after each), to
    the end; returns the `collection` entries of the checkpoints resumed from."""
    resumed_from = []
    for index, frames in enumerate(crash_at):
        with monkeypatch.context() as patch:
            patch.setattr(train_loop.TrainingRun, "_after_batch", _crash_past(frames, _raise_crash))
            with pytest.raises(Crash):
                train(config, folder, resume=index > 0, console=QUIET)
        saved = ckpt.load_checkpoint(folder)
        assert 0 < saved["frames"] <= frames
        resumed_from.append(saved.get("collection"))
    train(config, folder, resume=True, console=QUIET)
    return resumed_from


def in_progress(collection: dict[str, Any]) -> bool:
    """Whether a saved collection state continues episodes under way (not all new)."""
    assert collection["exact"] and collection["kind"] == "continue"
    engines = [part["engine"] for part in collection["state"]["env"]["parts"]]
    return all(bool((engine["step_count"] > 0).any()) for engine in engines)


def _same(a: Any, b: Any, where: str = "") -> None:
    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and a.dtype == b.dtype, where
        assert torch.equal(a, b), where
    elif isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for key in a:
            _same(a[key], b[key], f"{where}/{key}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for index, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{index}]")
    elif isinstance(a, float) and math.isnan(a):  # e.g. steps to clear, none cleared
        assert isinstance(b, float) and math.isnan(b), where
    else:
        assert a == b, where


def _metrics(folder: Path) -> dict[str, list[tuple[int, float]]]:
    series = read_metrics(folder / "metrics.csv")
    return {key: rows for key, rows in series.items() if not key.startswith("perf/")}


def assert_same_run(reference: Path, resumed: Path) -> None:
    """Policy, checkpoint (all but timings), replay file and metrics are identical."""
    policies = [torch.load(f / "policy.pt", weights_only=True) for f in (reference, resumed)]
    _same(policies[0]["actor"], policies[1]["actor"], "policy.pt")
    assert policies[0]["sha256"] == policies[1]["sha256"]
    first, second = (ckpt.load_checkpoint(f) for f in (reference, resumed))
    for key in ("actor", "loss", "optimizers", "exploration", "curriculum", "frames", "updates"):
        _same(first[key], second[key], key)
    for key in ("evaluations", "last_eval", "rng", "replay_writer", "collection"):
        _same(first[key], second[key], key)
    assert first["replay_file"] == second["replay_file"]
    replays = [ckpt.load_replay(f / first["replay_file"]) for f in (reference, resumed)]
    _same(replays[0].to_dict(), replays[1].to_dict(), "replay")
    _same(_metrics(reference), _metrics(resumed), "metrics")


@pytest.fixture(scope="module")
def scripted_pool(tmp_path_factory) -> Path:
    """A pool of two scripted attackers that keep memory (waves, zigzag phases)."""
    folder = tmp_path_factory.mktemp("pool")
    members = {"scripted:zigzag": 1.0, "scripted:waves": 2.0}
    (folder / "mixture.json").write_text(json.dumps({"members": members}))
    return folder


def _policy_file(path: Path, side: str, seed: int) -> Path:
    """A random tiny actor of `side` for the small-swarm scenario, as a policy file."""
    config = run_config()
    scenario = builders.stage_scenario_config(config.curriculum.stages[0])
    torch.manual_seed(seed)
    actor = builders.make_actor(config.agent, scenario, side)
    return save_policy(
        path, actor.module.state_dict(), config.agent.model_dump(), scenario.model_dump(), side
    )


# ---------------------------------------------------------------------------- training
@pytest.mark.slow
def test_a_crash_after_a_checkpoint_resumes_to_the_same_weights(
    tmp_path, monkeypatch, quick_evaluation
):
    config = run_config()
    train(config, tmp_path / "reference", console=QUIET)
    (resumed_from,) = crash_and_resume(config, tmp_path / "resumed", monkeypatch, 300)
    assert_same_run(tmp_path / "reference", tmp_path / "resumed")
    assert in_progress(resumed_from)  # episodes were under way at the checkpoint


@pytest.mark.slow
def test_a_run_against_a_pool_resumes_to_the_same_weights_after_crashes_or_a_kill_9(
    tmp_path, monkeypatch, quick_evaluation, scripted_pool
):
    """Two crashes in this process, and a SIGKILL of a training process of its own (no
    cleanup, no last save), each resumed: the uninterrupted run's weights, replay and
    metrics."""
    config = run_config([f"opponent=pool:{scripted_pool}"])
    seed_global_rngs()
    train(config, tmp_path / "reference", console=QUIET)
    resumed_from = crash_and_resume(config, tmp_path / "resumed", monkeypatch, 200, 470)
    assert_same_run(tmp_path / "reference", tmp_path / "resumed")
    for collection in resumed_from:
        assert in_progress(collection)
        engine = collection["state"]["env"]["parts"][0]["engine"]
        assert set(engine["drivers"]["adversary"]["member_of"].tolist()) == {0, 1}

    (tmp_path / "config.json").write_text(config.model_dump_json())
    command = [sys.executable, "-c", KILLED_RUN, str(tmp_path / "config.json")]
    environment = {**os.environ, "PYTHONPATH": str(REPO)}
    killed = subprocess.run(
        [*command, str(tmp_path / "killed"), "420"],
        cwd=REPO,
        env=environment,
        capture_output=True,
        timeout=600,
    )
    assert killed.returncode == -signal.SIGKILL, killed.stderr.decode()[-2000:]
    assert ckpt.load_checkpoint(tmp_path / "killed")["frames"] == 384
    train(config, tmp_path / "killed", resume=True, console=QUIET)
    assert_same_run(tmp_path / "reference", tmp_path / "killed")


@pytest.mark.slow
def test_a_crash_on_the_torch_backend_resumes_to_the_same_weights(
    tmp_path, monkeypatch, quick_evaluation
):
    config = run_config(scenario=["backend=torch"])
    train(config, tmp_path / "reference", console=QUIET)
    (resumed_from,) = crash_and_resume(config, tmp_path / "resumed", monkeypatch, 350)
    assert_same_run(tmp_path / "reference", tmp_path / "resumed")
    assert in_progress(resumed_from)


@pytest.mark.slow
def test_an_adversary_best_response_against_a_policy_pool_resumes_to_the_same_weights(
    tmp_path, monkeypatch, quick_evaluation
):
    pool = tmp_path / "pool"
    pool.mkdir()
    for seed in (1, 2):
        _policy_file(pool / f"g{seed:03d}.pt", "commander", seed)
    config = run_config(["side=adversary", f"opponent=pool:{pool}"])
    train(config, tmp_path / "reference", console=QUIET)
    (resumed_from,) = crash_and_resume(config, tmp_path / "resumed", monkeypatch, 330)
    assert_same_run(tmp_path / "reference", tmp_path / "resumed")
    assert in_progress(resumed_from)


@pytest.mark.slow
def test_crashes_around_a_stage_change_with_prior_data_resume_to_the_same_weights(
    tmp_path, monkeypatch, quick_evaluation
):
    stages = [
        {"name": "a", "scenarios": {"paper_s1": 1.0}, "promotion": {"frames": 192}},
        {
            "name": "b",
            "scenarios": {"paper_s1": 1.0},
            "overrides": {"paper_s1": ["adversary.spawn.0.count=12"]},
            "promotion": {"frames": 640},
        },
    ]
    prior = [
        "agent.prior.source=heuristic",
        "agent.prior.frames=128",
        "agent.prior.bc_alpha=2.5",
        "agent.prior.label_online=true",
    ]
    config = run_config(prior, stages=stages)
    train(config, tmp_path / "reference", console=QUIET)
    # past the stage change at 192 (new environments next), then inside stage b
    at_change, in_b = crash_and_resume(config, tmp_path / "resumed", monkeypatch, 230, 500)
    assert_same_run(tmp_path / "reference", tmp_path / "resumed")
    assert at_change["exact"] and at_change["kind"] == "fresh"
    assert in_progress(in_b)


KILLED_RUN = """
import os, signal, sys
from pathlib import Path
from rich.console import Console
from swarm_marl.train import loop, train
from swarm_marl.train.config import RunConfig
from tests.train.test_exact_resume import _crash_past, evaluate_quickly, seed_global_rngs
config = RunConfig.model_validate_json(Path(sys.argv[1]).read_text())
kill = lambda: os.kill(os.getpid(), signal.SIGKILL)
evaluate_quickly(setattr)  # as the reference run was evaluated
seed_global_rngs()  # as before the reference run
loop.TrainingRun._after_batch = _crash_past(int(sys.argv[3]), kill)
train(config, sys.argv[2], console=Console(quiet=True))
"""


@pytest.mark.slow
def test_a_checkpoint_without_collection_state_resumes_with_a_warning(
    tmp_path, monkeypatch, quick_evaluation
):
    config = run_config(["total_frames=384"])
    folder = tmp_path / "old"
    with monkeypatch.context() as patch:
        patch.setattr(train_loop.TrainingRun, "_after_batch", _crash_past(300, _raise_crash))
        with pytest.raises(Crash):
            train(config, folder, console=QUIET)
    payload = torch.load(folder / "checkpoint.pt", weights_only=True)
    for key in ("collection", "replay_writer", "timing"):  # what older versions lack
        del payload[key]
    torch.save(payload, folder / "checkpoint.pt")
    with pytest.warns(UserWarning, match="holds no collection state"):
        result = train(config, folder, resume=True, console=QUIET)
    assert result.frames == 384 and not result.interrupted


@pytest.mark.slow
def test_a_stop_request_that_skipped_updates_says_its_resume_is_not_exact(
    tmp_path, monkeypatch, quick_evaluation
):
    config = run_config(["total_frames=384"])
    update, calls = train_loop.Learner.update, []

    def interrupted_update(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 2:  # a real SIGINT before this batch's gradient steps
            os.kill(os.getpid(), signal.SIGINT)
        return update(self, *args, **kwargs)

    with monkeypatch.context() as patch:
        patch.setattr(train_loop.Learner, "update", interrupted_update)
        result = train(config, tmp_path / "run", console=QUIET)
    assert result.interrupted and result.frames == 192
    collection = ckpt.load_checkpoint(tmp_path / "run")["collection"]
    assert collection["kind"] == "continue" and not collection["exact"]
    with pytest.warns(UserWarning, match="stop request skipped"):
        result = train(config, tmp_path / "run", resume=True, console=QUIET)
    assert result.frames == 384 and not result.interrupted


@pytest.mark.slow
def test_a_multi_process_collector_says_its_resume_is_not_exact(
    tmp_path, monkeypatch, quick_evaluation
):
    """Trains on a worker process (the `collector.backend=process` option), then resumes
    after a crash with a warning that the collection is not replayed."""
    config = run_config(["total_frames=256", "agent.collector.backend=process"])
    folder = tmp_path / "process"
    with monkeypatch.context() as patch:
        patch.setattr(train_loop.TrainingRun, "_after_batch", _crash_past(200, _raise_crash))
        with pytest.raises(Crash):
            train(config, folder, console=QUIET)
    assert ckpt.load_checkpoint(folder)["collection"]["kind"] == "unsaved"
    with pytest.warns(UserWarning, match="backend=process.*not saved"):
        result = train(config, folder, resume=True, console=QUIET)
    assert result.frames >= 256 and not result.interrupted


# ---------------------------------------------------------------------------- the engine
def _play(engine: SwarmEngagement, actions: list[torch.Tensor]) -> list[torch.Tensor]:
    """Step `engine` through `actions`, resetting finished environments as views do;
    every observation, reward and done flag in order."""
    seen = []
    for action in actions:
        outcome = engine.step(action)
        done = outcome.terminated | outcome.truncated
        seen += [outcome.observations["commander"], outcome.reward, done]
        if bool(done.any()):
            engine.reset(env_ids=done)
            seen.append(engine.observe(env_ids=done)["commander"])
    return [value.clone() for value in seen]


@pytest.mark.parametrize("backend", ["numba", "torch"])
@pytest.mark.parametrize("adversary", ["scripted:direct", "scripted:zigzag", "pool"])
def test_an_engine_state_continues_the_episodes_in_another_engine(
    backend, adversary, tmp_path, scripted_pool
):
    if adversary == "pool":  # a policy member and a scripted one with memory
        _policy_file(tmp_path / "a.pt", "adversary", 3)
        members = {"a.pt": 1.0, "scripted:zigzag": 1.0}
        (tmp_path / "mixture.json").write_text(json.dumps({"members": members}))
        adversary = f"pool:{tmp_path}"

    def engine(seed: int) -> SwarmEngagement:
        return SwarmEngagement(
            "paper_s1",
            num_envs=4,
            seed=seed,
            overrides=[*SMALL_SWARMS, "max_cycles=6"],
            backend=backend,
            adversary=adversary,
        )

    generator = torch.Generator().manual_seed(0)
    actions = [torch.rand(4, 21, generator=generator) * 2 - 1 for _ in range(16)]
    saved = engine(1)
    _play(saved, actions[:9])  # one episode ended, the next one under way
    buffer = io.BytesIO()
    torch.save(saved.state_dict(), buffer)  # what a checkpoint holds: plain tensors
    buffer.seek(0)
    state = torch.load(buffer, weights_only=True)
    expected = _play(saved, actions[9:])
    other = engine(99)
    _play(other, actions[:4])
    assert not all(map(torch.equal, _play(engine(99), actions[9:]), expected))
    other.load_state_dict(state)
    _same(_play(other, actions[9:]), expected)
    other.load_state_dict(state)  # the state stays usable: loading copied it
    _same(_play(other, actions[9:]), expected)


def test_an_engine_state_of_another_scenario_or_opponent_is_refused(tmp_path):
    def engine(**kwargs) -> SwarmEngagement:
        options = {"num_envs": 2, "seed": 0, "overrides": SMALL_SWARMS, **kwargs}
        return SwarmEngagement("paper_s1", **options)

    state = engine().state_dict()
    with pytest.raises(ValueError, match="num_envs"):
        engine(num_envs=3).load_state_dict(state)
    with pytest.raises(ValueError, match="config_sha256"):
        engine(overrides=[*SMALL_SWARMS, "max_cycles=7"]).load_state_dict(state)
    with pytest.raises(ValueError, match="plays 'scripted:zigzag'"):
        engine(adversary="scripted:zigzag").load_state_dict(state)
    mixture = tmp_path / "mixture.json"
    mixture.write_text(json.dumps({"members": {"scripted:zigzag": 1.0, "scripted:waves": 2.0}}))
    pooled = engine(adversary=f"pool:{tmp_path}").state_dict()
    mixture.write_text(json.dumps({"members": {"scripted:zigzag": 1.0, "scripted:waves": 3.0}}))
    with pytest.raises(ValueError, match=r"waves=3\.0"):  # the pool's weights changed
        engine(adversary=f"pool:{tmp_path}").load_state_dict(pooled)
