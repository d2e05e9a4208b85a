"""Config input a probe found fatal: one configuration line naming the key, exit 2.

Seeds (a seed the run derives others from, an engine seed), devices, YAML alias bombs and
absurd map sizes are refused when the config is read, before any work starts.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import torch
import yaml

from swarm_marl.cli import main
from swarm_marl.config import ConfigError, load_scenario, read_yaml
from swarm_marl.config.loading import MAX_ALIASED_NODES, load_yaml_text
from swarm_marl.config.schema import MAX_MAP_SIZE
from swarm_marl.core.rng import RUN_SEED_LIMIT, SEED_LIMIT, check_seed
from swarm_marl.engine import SwarmEngagement
from swarm_marl.paths import resolve_config_path
from swarm_marl.selfplay.config import load_saved_selfplay_config, load_selfplay_config, seed_limit
from swarm_marl.selfplay.exploitability import fresh_best_responses
from swarm_marl.selfplay.paths import ROLES, RunPaths
from swarm_marl.selfplay.plan import best_response_job
from swarm_marl.selfplay.state import write_header
from swarm_marl.sides.baselines import HeuristicCommander
from swarm_marl.train.config import load_run_config, load_saved_run_config
from swarm_marl.train.loop import PRIOR_SEED_OFFSET


def _one_line(argv: list[str], capsys) -> tuple[int, str]:
    code = main(argv)
    out = capsys.readouterr().out
    assert "Traceback" not in out
    lines = out.strip().splitlines()
    assert len(lines) == 1, lines
    return code, lines[0]


# ------------------------------------------------------------------ seeds
TRAIN_SEED_LINE = (
    "configuration error: quick + td3: seed: must lie in [0, 2**63): the run derives "
    "further seeds from it (seed + frames, seed + 1_000_003 + stage), and those must stay "
    "below 2**64 (got {})"
)


@pytest.mark.parametrize("seed", [-1, 2**64, 2**64 - 1, 2**63])
def test_a_training_seed_out_of_range_is_one_config_line(seed, capsys):
    code, line = _one_line(["train", "quick", "--set", f"seed={seed}"], capsys)
    assert code == 2
    assert line == TRAIN_SEED_LINE.format(seed)


def test_the_largest_training_seed_keeps_every_derived_seed_valid():
    config = load_run_config("quick", "td3_small", [f"seed={RUN_SEED_LIMIT - 1}"])
    stages = len(config.curriculum.stages)
    scenarios = max(len(stage.scenarios) for stage in config.curriculum.stages)
    largest = config.seed + max(
        config.total_frames + config.agent.collector.frames_per_batch,  # seed + frames
        PRIOR_SEED_OFFSET + stages + config.agent.collector.num_envs,  # prior episodes
    )
    largest += 7919 * scenarios  # a mixed stage's scenario offsets
    assert check_seed(largest) == largest
    torch.manual_seed(largest)  # 2**64 or more: "Overflow when unpacking long long"
    with pytest.raises(ValueError, match="Overflow"):
        torch.manual_seed(SEED_LIMIT)


@pytest.mark.parametrize("seed", [2**64 - 1, -1])
def test_a_selfplay_seed_out_of_range_is_one_config_line(seed, capsys):
    code, line = _one_line(["selfplay", "selfplay_smoke", "--set", f"seed={seed}"], capsys)
    assert code == 2
    assert line == (
        f"configuration error: {resolve_config_path('curricula', 'selfplay_smoke')}: seed: "
        f"must lie in [0, 2**63 - 1000 * (generations + 1)) = [0, {seed_limit(2)}) with 2 "
        "generations: best responses train with seed + 1000 * generation + an offset below "
        f"1000, run seeds below 2**63 (got {seed})"
    )


@pytest.mark.parametrize("schedule", ["both", "league"])
def test_every_seed_a_selfplay_run_derives_from_its_largest_seed_is_valid(tmp_path, schedule):
    generations = 3
    largest = seed_limit(generations) - 1
    config = load_selfplay_config(
        "selfplay_smoke",
        [f"seed={largest}", f"generations={generations}", f"schedule={schedule}"],
    )
    paths = RunPaths(tmp_path)
    last = generations - 1
    planned = [
        best_response_job(config, paths, ["scripted:direct"], role, g, None, agent)
        for g in range(generations)
        for role, agent in config.agents(g)
    ]
    meta = {
        "commander_mixture": {"commander/g000": 1.0},
        "adversary_mixture": {"scripted:direct": 1.0},
    }
    planned += [job for job, _ in fresh_best_responses(config, paths, meta, last).values()]
    seeds = [job.inputs["run_config"]["seed"] for job in planned]
    assert len(seeds) >= len(ROLES) and max(seeds) < RUN_SEED_LIMIT  # each run config valid
    for seed in seeds:
        torch.manual_seed(seed)
    with pytest.raises(ConfigError, match=r"seed: must lie in \[0, 2\*\*63 - 1000"):
        load_selfplay_config("selfplay_smoke", [f"seed={largest + 1}", "generations=3"])


def test_a_resume_with_more_generations_checks_the_seed_again(tmp_path):
    config = load_selfplay_config("selfplay_smoke", [f"seed={seed_limit(2) - 1}"])
    write_header(tmp_path, config)
    assert load_saved_selfplay_config(tmp_path).seed == config.seed
    with pytest.raises(ConfigError, match=r"with 3 generations"):
        load_saved_selfplay_config(tmp_path, ["generations=3"])


@pytest.mark.parametrize("seed", [-1, 2**64])
def test_an_eval_seed_out_of_range_is_one_config_line(seed, capsys):
    code, line = _one_line(["selfplay", "selfplay_smoke", "--set", f"eval_seed={seed}"], capsys)
    assert code == 2
    assert line.endswith(f"eval_seed: must lie in [0, 2**64) (an engine seed) (got {seed})")


@pytest.mark.parametrize("command", ["play", "eval", "render", "tournament"])
def test_a_seed_flag_out_of_range_is_refused_by_every_command(command, capsys):
    with pytest.raises(SystemExit) as info:
        main([command, "--seed", str(2**64)])
    assert info.value.code == 2
    assert "expected an integer in [0, 2**64)" in capsys.readouterr().err


# ------------------------------------------------------------------ devices
def test_cuda_without_cuda_is_one_config_line(monkeypatch, capsys):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    code, line = _one_line(["train", "quick", "--set", "device=cuda"], capsys)
    assert code == 2
    assert line == (
        "configuration error: quick + td3: device: CUDA is not available here "
        "(torch.cuda.is_available() is False); use cpu (got 'cuda')"
    )


@pytest.mark.parametrize("device", ["garbage", "cuda:x", "meta", ""])
def test_an_unknown_device_is_one_config_line(device, capsys):
    code, line = _one_line(["train", "quick", "--set", f"device={device!r}"], capsys)
    assert code == 2
    assert line == (
        "configuration error: quick + td3: device: expected cpu, cuda, cuda:<index> or mps "
        f"(got {device!r})"
    )


def test_a_cuda_index_that_is_not_there(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    assert load_run_config("quick", "td3_small", ["device=cuda:0"]).device == "cuda:0"
    with pytest.raises(ConfigError, match=r"device: no CUDA device 1 here \(1 found"):
        load_run_config("quick", "td3_small", ["device=cuda:1"])


def test_train_resume_and_selfplay_check_the_device_too(tmp_path, monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    (tmp_path / "config.yaml").write_text(
        yaml.safe_dump(load_run_config("quick", "td3_small").model_dump())
    )
    assert load_saved_run_config(tmp_path).device == "cpu"
    with pytest.raises(ConfigError, match=r"config.yaml: device: CUDA is not available"):
        load_saved_run_config(tmp_path, ["device=cuda"])
    with pytest.raises(ConfigError, match=r"commander best responses: .*device: CUDA is not"):
        load_selfplay_config("selfplay_smoke", ["training_overrides=[device=cuda]"])


# ------------------------------------------------------------------ YAML aliases
def _alias_bomb(levels: int) -> str:
    names = "abcdefghij"
    lines = [f"{names[0]}: &{names[0]} [" + ", ".join(["lol"] * 9) + "]"]
    for i in range(1, levels):
        lines.append(f"{names[i]}: &{names[i]} [" + ", ".join([f"*{names[i - 1]}"] * 9) + "]")
    return "\n".join(lines) + "\n"


def test_a_nine_level_alias_bomb_is_refused_at_once(tmp_path, capsys):
    path = tmp_path / "bomb.yaml"
    path.write_text("extends: paper_s1\n" + _alias_bomb(9))
    start = time.perf_counter()
    code, line = _one_line(["play", str(path)], capsys)
    assert time.perf_counter() - start < 10.0
    assert code == 2
    assert line == (
        f"configuration error: {path}: line 6: aliases repeat more than {MAX_ALIASED_NODES} "
        "nodes (an alias bomb?); write the values out instead of aliasing them"
    )


@pytest.mark.parametrize("text", ["a: &a [*a]\n", "a: &a {b: {c: *a}}\n"])
def test_a_recursive_alias_is_refused(tmp_path, text):
    path = tmp_path / "loop.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        read_yaml(path)
    assert str(info.value) == (
        f"{path}: line 1: alias *a refers to a node that contains it (recursive aliases are "
        "not allowed)"
    )


def test_a_recursive_alias_in_a_set_value_is_refused(capsys):
    code, line = _one_line(["play", "--set", "map.width=&x [*x]"], capsys)
    assert code == 2
    assert "recursive aliases are not allowed" in line


@pytest.mark.parametrize(
    ("folder", "reader"),
    [
        ("curricula", lambda path: load_run_config(path, "td3_small")),
        ("agents", lambda path: load_run_config("quick", path)),
        ("curricula", load_selfplay_config),
    ],
)
def test_every_config_reader_refuses_an_alias_bomb(tmp_path, folder, reader):
    path = tmp_path / f"{folder}.yaml"
    path.write_text("kind: selfplay\n" + _alias_bomb(6))
    with pytest.raises(ConfigError, match=rf"{path}: line \d+: aliases repeat more than"):
        reader(path)


def test_moderate_aliases_still_work(tmp_path):
    path = tmp_path / "aliases.yaml"
    path.write_text(
        "extends: paper_s1\n"
        "commander:\n  spawn:\n    - &group {count: 10, mean: [0.0, 0.0, 0.0, 100.0, 0.0]}\n"
        "    - *group\n"
    )
    config = load_scenario(path)
    assert [group.count for group in config.commander.spawn] == [10, 10]
    assert load_yaml_text("base: &b {x: 1}\nmerged: {<<: *b, y: 2}\n")["merged"] == {
        "x": 1,
        "y": 2,
    }


def test_no_shipped_config_uses_anchors_or_aliases():
    root = Path(__file__).resolve().parents[1]
    paths = [*root.glob("experiments/*.yaml")]
    for folder in ("envs", "agents", "curricula"):
        paths += (root / folder).rglob("*.yaml")
    assert len(paths) > 20
    for path in paths:
        events = list(yaml.parse(path.read_text()))
        assert not any(isinstance(event, yaml.AliasEvent) for event in events), path
        assert not any(getattr(event, "anchor", None) for event in events), path
        read_yaml(path)


# ------------------------------------------------------------------ map size
def test_a_huge_map_is_one_config_line_naming_the_key(capsys):
    argv = ["play", "paper_s1", "--commander", "heuristic", "--set", "map.width=1e20"]
    code, line = _one_line(argv, capsys)
    assert code == 2
    assert line == (
        "configuration error: paper_s1: map.width: must lie in (0, 1e7] metres (10,000 km): "
        "the engine computes in float32, and larger maps overflow it (got 1e+20)"
    )
    with pytest.raises(ConfigError, match=r"map\.height: must lie in \(0, 1e7\]"):
        load_scenario("paper_s1", ["map.height=1.5e7"])


def test_the_heuristic_acts_finitely_on_the_largest_map():
    size = f"{MAX_MAP_SIZE:.0e}"
    engine = SwarmEngagement(
        "paper_s1",
        num_envs=2,
        seed=0,
        overrides=[f"map.width={size}", f"map.height={size}", "max_cycles=3"],
    )
    commander = HeuristicCommander()
    for _ in range(2):
        action = commander(engine)
        assert torch.isfinite(action).all()
        engine.step(action)
