"""Training end to end through the CLI at a tiny budget; resume; checkpoints; the critic."""

import json
import os
import signal
from pathlib import Path

import pytest
import torch

from swarm_marl.cli import main
from swarm_marl.config import ConfigError
from swarm_marl.train import CheckpointError, builders, load_checkpoint, load_run_config, train
from swarm_marl.train import loop as train_loop
from swarm_marl.train import metrics as train_metrics

pytestmark = pytest.mark.slow  # training runs

TINY = [
    "--set",
    "total_frames=512",
    "--set",
    "eval_every_frames=256",
    "--set",
    "eval_episodes=2",
    "--set",
    "checkpoint_every_frames=256",
    "--set",
    "agent.collector.num_envs=8",
    "--set",
    "agent.collector.frames_per_batch=64",
    "--set",
    "agent.collector.init_random_frames=128",
    "--set",
    "agent.collector.updates_per_batch=4",
    "--set",
    "agent.network.features=32",
    "--set",
    "agent.network.hidden=[32]",
]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("runs") / "tiny"
    extra = ["--set", "tensorboard=true"]  # the option; the test below reads its events
    command = ["train", "quick", "--agent", "td3_small", *TINY, *extra, "--run-dir", str(folder)]
    assert main(command) == 0
    return folder


def test_train_writes_a_complete_run_folder(run_dir: Path):
    for name in ("config.yaml", "metrics.csv", "checkpoint.pt", "reward_curve.png"):
        assert (run_dir / name).is_file(), name
    assert list((run_dir / "episodes").glob("*.gif"))
    series = train_loop.read_metrics(run_dir / "metrics.csv")
    for key in (
        "eval/elimination_rate",
        "eval/leak_rate",
        "eval/steps",
        "eval/return",
        "loss/qvalue",
        "perf/fps",
        "perf/updates_per_s",
        "train/reward",
        "baseline/heuristic/return",
        "baseline/random/return",
    ):
        assert key in series, key
    # the training wall time: collection, updates and prior data (none for td3_small)
    last = {key: series[key][-1][1] for key in series if key.startswith("perf/")}
    assert last["perf/prior_seconds"] == 0 and last["perf/train_seconds"] > 0
    parts = last["perf/collect_seconds"] + last["perf/update_seconds"]
    assert last["perf/train_seconds"] == pytest.approx(parts, rel=1e-4)
    # the baselines play the final evaluation's episodes
    assert series["baseline/heuristic/return"][-1][0] == series["eval/return"][-1][0]
    payload = load_checkpoint(run_dir)
    assert payload["frames"] >= 512 and payload["updates"] > 0


def test_tensorboard_option_mirrors_the_metrics(run_dir: Path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(run_dir / "tensorboard"))
    events.Reload()
    series = train_loop.read_metrics(run_dir / "metrics.csv")
    logged = events.Scalars("eval/return")
    assert [e.step for e in logged] == [frames for frames, _ in series["eval/return"]]
    values = [value for _, value in series["eval/return"]]
    assert [e.value for e in logged] == pytest.approx(values, rel=1e-5)


def test_resume_continues_from_the_saved_frames_with_the_same_config(run_dir: Path):
    before = load_checkpoint(run_dir)
    config_before = (run_dir / "config.yaml").read_text()
    assert main(["train", "--resume", str(run_dir), "--set", "total_frames=768"]) == 0
    after = load_checkpoint(run_dir)
    assert after["frames"] >= 768 > before["frames"]
    assert after["updates"] > before["updates"]
    assert config_before.replace("512", "768") == (run_dir / "config.yaml").read_text()
    series = train_loop.read_metrics(run_dir / "metrics.csv")
    frames = [f for f, _ in series["train/reward"]]
    assert frames == sorted(frames) and frames[-1] >= 768


def test_eval_json_and_render(run_dir: Path, tmp_path, capsys):
    assert (
        main(["eval", str(run_dir), "--scenario", "paper_easy", "--episodes", "2", "--json"]) == 0
    )
    result = json.loads(capsys.readouterr().out)
    assert 0.0 <= result["results"]["checkpoint"]["elimination_rate"] <= 1.0
    gif = tmp_path / "episode.gif"
    assert (
        main(
            [
                "render",
                str(run_dir / "checkpoint.pt"),
                "--scenario",
                "paper_easy",
                "--out",
                str(gif),
            ]
        )
        == 0
    )
    assert gif.is_file()
    assert main(["play", "paper_easy", "--commander", str(run_dir)]) == 0


def test_corrupt_and_foreign_checkpoints_give_clear_errors(tmp_path, capsys):
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="not a readable checkpoint"):
        load_checkpoint(garbage)
    foreign = tmp_path / "foreign.pt"
    torch.save({"state_dict": {}}, foreign)
    with pytest.raises(CheckpointError, match="not a swarm_marl file of the kind expected"):
        load_checkpoint(foreign)
    with pytest.raises(CheckpointError, match="no checkpoint at"):
        load_checkpoint(tmp_path / "missing.pt")
    assert main(["eval", str(garbage)]) == 2
    assert "checkpoint error" in capsys.readouterr().out


def test_mismatched_checkpoint_is_refused(run_dir: Path, tmp_path):
    other = tmp_path / "other"
    other.mkdir()
    (other / "checkpoint.pt").write_bytes((run_dir / "checkpoint.pt").read_bytes())
    tiny = [a for a in TINY if a != "--set"]
    config = load_run_config("quick", "td3_small", [*tiny, "agent.network.features=48"])
    with pytest.raises(CheckpointError, match="another agent config"):
        train(config, other, resume=True)


def test_sigint_during_an_update_saves_a_checkpoint_that_resumes(tmp_path, monkeypatch):
    config = load_run_config("quick", "td3_small", [a for a in TINY if a != "--set"])
    calls = {"n": 0}
    real_update = train_loop.Learner.update

    def interrupted_update(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:  # a real signal, delivered in the middle of the gradient steps
            os.kill(os.getpid(), signal.SIGINT)
        return real_update(self, *args, **kwargs)

    monkeypatch.setattr(train_loop.Learner, "update", interrupted_update)
    result = train(config, tmp_path / "run")
    assert result.interrupted and result.exit_code == 130
    saved = load_checkpoint(tmp_path / "run")
    assert saved["frames"] == result.frames > 0
    monkeypatch.setattr(train_loop.Learner, "update", real_update)
    finished = train(config, tmp_path / "run", resume=True)
    assert not finished.interrupted and finished.frames >= 512


def test_critic_loss_decreases_on_a_fixed_buffer():
    torch.manual_seed(0)
    config = load_run_config("quick", "td3_small", [a for a in TINY if a != "--set"])
    stage = config.curriculum.stages[0]
    env = builders.make_env(stage, 8)
    scenario = builders.stage_scenario_config(stage)
    actor = builders.make_actor(config.agent, scenario)
    critic = builders.make_critic(config.agent, scenario)
    loss, updater = builders.make_loss(config.agent, actor, critic, env)
    optimizers = builders.make_optimizer(config.agent, loss)
    replay = builders.make_replay_buffer(config.agent)
    replay.extend(env.rollout(40, break_when_any_done=False).reshape(-1))  # random actions
    fixed = replay.sample(256)
    losses = []
    for step in range(150):
        values = loss(fixed)
        optimizers["critic"].zero_grad()
        values["loss_qvalue"].backward()
        optimizers["critic"].step()
        if step % 2 == 0:
            updater.step()
        losses.append(values["loss_qvalue"].item())
    assert sum(losses[-10:]) / 10 < 0.5 * sum(losses[:10]) / 10


def test_collector_num_collectors_of_older_configs_reads_as_num_workers():
    from swarm_marl.train.config import CollectorConfig

    old = CollectorConfig.model_validate({"backend": "process", "num_collectors": 3})
    assert old.num_workers == 3 and "num_collectors" not in old.model_dump()


def test_tensorboard_without_the_package_is_a_clear_error(tmp_path, monkeypatch):
    real_find_spec = train_metrics.importlib.util.find_spec
    monkeypatch.setattr(
        train_metrics.importlib.util,
        "find_spec",
        lambda name, *a: None if name == "tensorboard" else real_find_spec(name, *a),
    )
    with pytest.raises(ConfigError, match=r"swarm-marl\[tensorboard\]"):
        train_metrics.MetricsLog(tmp_path / "metrics.csv", tmp_path / "tensorboard")
