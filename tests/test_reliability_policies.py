"""Policy files and pools that do not fit are one clear line, never a traceback.

A commander policy of another observation size on `eval` / `play` / `render`; a policy
file whose stated network is far larger than the weights it holds; pool weights that
overflow, members outside the pool folder, a member swapped for another policy; a replay
buffer larger than the memory; `train --overwrite` into a self-play run's folder.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import pytest
import torch

import swarm_marl
from swarm_marl.cli import main
from swarm_marl.config import ConfigError, load_scenario
from swarm_marl.sides.policies import FrozenPolicy, read_pool, sampling_probabilities
from swarm_marl.sides.policy_files import CheckpointError, save_policy, state_dict_hash
from swarm_marl.train import load_run_config
from swarm_marl.train.builders import make_actor
from swarm_marl.train.run_folder import RunFolder, RunFolderError

SCENARIO = "paper_easy"
TINY = ["agent.network.features=16", "agent.network.hidden=[16]"]


def _policy(path: Path, side: str, seed: int, scenario_overrides=()) -> Path:
    torch.manual_seed(seed)
    config = load_run_config("quick", "td3_small", TINY)
    scenario = load_scenario(SCENARIO, list(scenario_overrides))
    actor = make_actor(config.agent, scenario, side)
    return save_policy(
        path, actor.module.state_dict(), config.agent.model_dump(), scenario.model_dump(), side
    )


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("reliability_policies")
    return {
        "five": _policy(root / "five.pt", "commander", 1, ["observation.n_components=5"]),
        "adversary_a": _policy(root / "adversary_a.pt", "adversary", 2),
        "adversary_b": _policy(root / "adversary_b.pt", "adversary", 3),
    }


def _one_line(capsys) -> str:
    out = capsys.readouterr()
    text = (out.out + out.err).strip()
    assert "Traceback" not in text
    assert len(text.splitlines()) == 1, text
    return text


@pytest.mark.parametrize(
    "command",
    [
        ["play", SCENARIO, "--commander", "{policy}"],
        ["eval", "{policy}", "--scenario", SCENARIO, "--episodes", "2"],
        ["render", "{policy}", "--scenario", SCENARIO, "--out", "{out}"],
    ],
    ids=["play", "eval", "render"],
)
def test_a_commander_policy_of_another_observation_size_is_one_line(
    files, tmp_path, capsys, command
):
    out = tmp_path / "episode.gif"
    argv = [part.format(policy=files["five"], out=out) for part in command]
    assert main(argv) == 2
    line = _one_line(capsys)
    assert str(files["five"]) in line and "expects observations of" in line
    assert not out.exists()


def test_a_policy_file_stating_a_huge_network_is_refused_before_allocating(files, tmp_path):
    payload = torch.load(files["adversary_a"], weights_only=True)
    payload["agent"]["network"] = {"features": 20000, "hidden": [20000, 20000]}
    payload["sha256"] = state_dict_hash(payload["actor"])  # the hash stays valid
    forged = tmp_path / "forged.pt"
    torch.save(payload, forged)
    start = time.perf_counter()
    with pytest.raises(CheckpointError) as info:
        FrozenPolicy.load(forged)
    assert time.perf_counter() - start < 5  # building the stated network takes ~35 s
    message = str(info.value)
    assert len(message.splitlines()) == 1
    assert message.startswith(f"{forged}: damaged policy file") and "features=20000" in message


def _pool(folder: Path, files, weights: dict) -> Path:
    folder.mkdir(parents=True)
    for name in ("adversary_a", "adversary_b"):
        (folder / f"{name}.pt").write_bytes(files[name].read_bytes())
    (folder / "mixture.json").write_text(json.dumps({"members": weights}))
    return folder


def test_pool_weights_near_the_float_limit_keep_their_ratio(files, tmp_path):
    pool = _pool(tmp_path / "pool", files, {"adversary_a.pt": 1e308, "adversary_b.pt": 1e308})
    probabilities = sampling_probabilities(read_pool(pool))
    assert torch.allclose(probabilities, torch.tensor([0.5, 0.5], dtype=torch.float64))
    engine = swarm_marl.SwarmEngagement(SCENARIO, num_envs=16, seed=0, adversary=f"pool:{pool}")
    assert set(engine.drivers["adversary"].member_of.tolist()) == {0, 1}


@pytest.mark.parametrize("weight", ["Infinity", "NaN", "-1"])
def test_pool_weights_that_are_not_finite_and_positive_are_refused(files, tmp_path, weight):
    pool = _pool(tmp_path / "pool", files, {"adversary_a.pt": 1.0})
    members = '{"adversary_a.pt": 1.0, "adversary_b.pt": ' + weight + "}"
    (pool / "mixture.json").write_text('{"members": ' + members + "}")  # json.dumps: no NaN
    with pytest.raises(ConfigError, match="weights must be finite and >= 0"):
        read_pool(pool)


@pytest.mark.parametrize("where", ["parent", "absolute"])
def test_pool_members_outside_the_pool_folder_are_refused(files, tmp_path, capsys, where):
    outside = files["adversary_a"]
    name = str(outside) if where == "absolute" else os.path.relpath(outside, tmp_path / "pool")
    pool = _pool(tmp_path / "pool", files, {name: 1.0})
    with pytest.raises(ConfigError) as info:
        read_pool(pool)
    assert str(info.value) == (
        f"pool: member {name!r} lies outside the pool folder {pool}; copy the policy "
        f"into {pool} and name it by its file name"
    )
    assert main(["play", SCENARIO, "--adversary", f"pool:{pool}"]) == 2
    assert "lies outside the pool folder" in _one_line(capsys)


def test_a_pool_member_swapped_for_another_policy_is_refused(files, tmp_path):
    pool = _pool(tmp_path / "pool", files, {"g001.pt": 1.0})
    (pool / "g001.pt").write_bytes(files["adversary_a"].read_bytes())
    recorded = torch.load(files["adversary_a"], weights_only=True)["sha256"]
    (pool / "g001.json").write_text(json.dumps({"name": "adversary_g001", "sha256": recorded}))
    engine = swarm_marl.SwarmEngagement(SCENARIO, num_envs=2, adversary=f"pool:{pool}")
    assert engine.drivers["adversary"].member_names[0].startswith(f"policy:{recorded}")
    (pool / "g001.pt").write_bytes(files["adversary_b"].read_bytes())  # another valid policy
    with pytest.raises(CheckpointError) as info:
        swarm_marl.SwarmEngagement(SCENARIO, num_envs=2, adversary=f"pool:{pool}")
    message = str(info.value)
    assert len(message.splitlines()) == 1
    assert message.startswith(f"pool: member {pool / 'g001.pt'} is not the snapshot recorded")


def test_a_replay_buffer_larger_than_the_memory_is_refused_at_config_load(monkeypatch):
    monkeypatch.setenv("SWARM_MARL_MEMORY_LIMIT_GB", "2")
    load_run_config("quick", "td3_small", TINY)  # 100,000 rows: about 0.06 GB
    with pytest.raises(ConfigError) as info:
        load_run_config("quick", "td3_small", [*TINY, "agent.replay.size=100000000"])
    assert str(info.value) == (
        "quick + td3_small: agent.replay.size=100,000,000 needs at least 59.5 GB of replay "
        "memory, over the limit of 2.0 GB on cpu; use a smaller agent.replay.size (or set "
        "SWARM_MARL_MEMORY_LIMIT_GB)"
    )


def test_train_with_a_replay_buffer_larger_than_the_memory_is_one_line(
    tmp_path, capsys, monkeypatch
):
    monkeypatch.setenv("SWARM_MARL_MEMORY_LIMIT_GB", "2")
    run_dir = tmp_path / "run"
    argv = ["train", "quick", "--agent", "td3_small", "--run-dir", str(run_dir)]
    assert main([*argv, "--set", "agent.replay.size=1000000000"]) == 2
    assert "agent.replay.size=1,000,000,000 needs at least" in _one_line(capsys)
    assert not run_dir.exists()


def _finished_best_response(tmp_path: Path) -> Path:
    root = tmp_path / "selfplay"
    run_dir = root / "runs" / "g001-commander"
    run_dir.mkdir(parents=True)
    (root / "selfplay_state.json").write_text("{}")
    for name in ("config.yaml", "checkpoint.pt", "policy.pt"):
        (run_dir / name).write_text(name)
    return run_dir


def test_train_overwrite_into_a_selfplay_best_response_is_refused(tmp_path, capsys):
    run_dir = _finished_best_response(tmp_path)
    argv = ["train", "quick", "--agent", "td3_small", "--run-dir", str(run_dir), "--overwrite"]
    assert main(argv) == 2
    root = run_dir.parents[1]
    out = capsys.readouterr()
    assert "Traceback" not in out.out + out.err
    assert (out.out + out.err).strip().splitlines()[-1] == (
        f"run folder error: run folder {run_dir} belongs to the self-play run "
        f"{root.resolve()} (selfplay_state.json); --overwrite would replace its run: train "
        f"into another --run-dir, or continue the self-play with `swarm-marl selfplay "
        f"--resume {root.resolve()}`"
    )
    assert (run_dir / "policy.pt").read_text() == "policy.pt"  # nothing lost


def test_the_selfplay_run_itself_may_start_its_best_response_over(tmp_path):
    run_dir = _finished_best_response(tmp_path)
    RunFolder.open(run_dir, "overwrite", selfplay_job=True).close()
    assert not (run_dir / "policy.pt").exists()


def test_a_run_folder_inside_a_selfplay_run_is_not_cleared_by_overwrite(tmp_path):
    run_dir = _finished_best_response(tmp_path)
    with pytest.raises(RunFolderError, match="belongs to the self-play run"):
        RunFolder.open(run_dir, "overwrite")
    assert (run_dir / "checkpoint.pt").read_text() == "checkpoint.pt"
