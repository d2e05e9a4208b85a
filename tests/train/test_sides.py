"""Either side learns: an attacker trained against a frozen commander, snapshot isolation."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from swarm_marl.cli import main
from swarm_marl.config import ConfigError
from swarm_marl.sides.policy_files import load_policy_file, save_policy, state_dict_hash
from swarm_marl.train import CheckpointError, load_checkpoint, load_run_config, train
from swarm_marl.train.builders import make_actor, stage_scenario_config
from swarm_marl.train.metrics import read_metrics
from tests.train.test_training import TINY

pytestmark = pytest.mark.slow  # training runs of either side

OVERRIDES = [a for a in TINY if a != "--set"] + ["total_frames=256", "eval_every_frames=256"]


@pytest.fixture(scope="module")
def commander_run(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("sides") / "commander"
    train(load_run_config("quick", "td3_small", OVERRIDES), folder)
    return folder


def test_an_attacker_trains_against_a_frozen_commander(commander_run: Path, tmp_path, capsys):
    frozen_hash = load_policy_file(commander_run)["sha256"]
    run = tmp_path / "attacker"
    argv = ["train", "quick", "--agent", "td3_small", *TINY, "--set", "total_frames=256"]
    argv += ["--side", "adversary", "--opponent", str(commander_run), "--run-dir", str(run)]
    assert main(argv) == 0
    # the quick curriculum keeps the paper's reward: the run says fleeing is free
    assert "reward.exited leaves fleeing free" in capsys.readouterr().out
    policy = load_policy_file(run)
    assert policy["side"] == "adversary"
    assert load_checkpoint(run)["config"]["opponent"] == f"policy:{commander_run}"
    assert load_policy_file(commander_run)["sha256"] == frozen_hash  # the opponent is untouched
    series = read_metrics(run / "metrics.csv")
    # zero-sum by default: the attacker's evaluation return is the commander's, negated
    (_, attacker), (_, commander) = series["eval/return"][-1], series["eval/commander_return"][-1]
    assert attacker == pytest.approx(-commander, abs=1e-3)
    capsys.readouterr()
    assert (
        main(["play", "paper_easy", "--commander", str(commander_run), "--adversary", str(run)])
        == 0
    )
    assert "vs policy:" in " ".join(capsys.readouterr().out.split())
    config = load_run_config("quick", "td3_small", OVERRIDES)  # side=commander
    with pytest.raises(CheckpointError, match="trained the adversary"):
        train(config, run, resume=True)


def test_an_attacker_trains_against_the_heuristic_commander(tmp_path):
    run = tmp_path / "attacker"
    argv = ["train", "quick", "--agent", "td3_small", *TINY, "--set", "total_frames=256"]
    argv += ["--side", "adversary", "--opponent", "heuristic", "--run-dir", str(run)]
    assert main(argv) == 0
    assert load_checkpoint(run)["config"]["opponent"] == "scripted:heuristic"
    series = read_metrics(run / "metrics.csv")
    (_, attacker), (_, commander) = series["eval/return"][-1], series["eval/commander_return"][-1]
    assert attacker == pytest.approx(-commander, abs=1e-3)


def test_training_the_adversary_needs_an_opponent_commander():
    with pytest.raises(ConfigError, match="training the adversary needs an opponent commander"):
        load_run_config("quick", "td3_small", ["side=adversary"])
    with pytest.raises(ConfigError, match="'external' cannot be trained against"):
        load_run_config("quick", "td3_small", ["opponent=external"])


def test_a_saved_snapshot_never_changes_when_the_live_network_trains(tmp_path: Path):
    config = load_run_config("quick", "td3_small", OVERRIDES)
    scenario = stage_scenario_config(config.curriculum.stages[0])
    actor = make_actor(config.agent, scenario)
    path = save_policy(
        tmp_path / "snapshot.pt",
        actor.module.state_dict(),
        config.agent.model_dump(),
        scenario.model_dump(),
    )
    saved = load_policy_file(path)
    optimizer = torch.optim.SGD(actor.parameters(), lr=0.1)
    actor.module(torch.rand(4, actor.module.encoder.size)).sum().backward()
    optimizer.step()
    live = state_dict_hash(actor.module.state_dict())
    assert live != saved["sha256"]  # the live network moved ...
    assert load_policy_file(path)["sha256"] == saved["sha256"]  # ... the snapshot did not
