"""CONTRIBUTING.md's recipes, followed as written: the code blocks are read from the
page itself, so a recipe that drifts from the code fails here."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import swarm_marl
from swarm_marl import paths
from swarm_marl.adversaries import available_strategies
from swarm_marl.cli import main

PAGE = Path(__file__).resolve().parents[1] / "CONTRIBUTING.md"


def recipe(title: str) -> tuple[str, list[tuple[str, str]]]:
    """(heading, [(language, code)]) of the recipe whose heading starts with `title`."""
    text = PAGE.read_text()
    sections = re.split(r"^### ", text, flags=re.MULTILINE)
    section = next(s for s in sections if s.startswith(title))
    heading = section.splitlines()[0]
    blocks = re.findall(r"^```(\w+)\n(.*?)^```", section, flags=re.MULTILINE | re.DOTALL)
    return heading, blocks


def files_touched(heading: str) -> int:
    return int(re.search(r"\((\d+) files?\)", heading).group(1))


@pytest.fixture
def scenario_folder(tmp_path, monkeypatch):
    """An `envs/` folder searched before the shipped ones (the recipe's `envs/`)."""
    folder = tmp_path / "envs"
    folder.mkdir()
    shipped = paths.config_dirs

    def dirs(kind: str) -> list[Path]:
        return [folder, *shipped(kind)] if kind == "envs" else shipped(kind)

    monkeypatch.setattr(paths, "config_dirs", dirs)
    return folder


def test_add_a_scenario(scenario_folder, capsys):
    heading, blocks = recipe("Add a scenario")
    assert files_touched(heading) == 1
    ((language, text),) = blocks
    assert language == "yaml"
    name = re.search(r"^name: (\w+)$", text, flags=re.MULTILINE).group(1)
    (scenario_folder / f"{name}.yaml").write_text(text)

    config = swarm_marl.load_scenario(name)
    assert config.name == name and config.adversary.strategy.params["speed"] == 90.0
    assert main(["list"]) == 0
    assert name in capsys.readouterr().out
    env = swarm_marl.parallel_env(scenario=name)
    observations, _ = env.reset(seed=0)
    actions = {agent: env.action_space(agent).sample() for agent in env.agents}
    env.step(actions)
    assert all(np.isfinite(o).all() for o in observations.values())


@pytest.mark.parametrize("backend", ["numba", "torch"])
def test_add_an_attack_strategy(tmp_path, backend):
    heading, blocks = recipe("Add an attack strategy (")
    assert files_touched(heading) == 1
    ((language, text),) = blocks
    assert language == "python"
    name = re.search(r'@register_strategy\("(\w+)"\)', text).group(1)
    if name not in available_strategies():  # the registry fills once per process
        module = tmp_path / "my_strategy.py"
        module.write_text(text)
        spec = importlib.util.spec_from_file_location("my_strategy", module)
        loaded = importlib.util.module_from_spec(spec)
        sys.modules["my_strategy"] = loaded
        spec.loader.exec_module(loaded)
    assert name in available_strategies()

    engine = swarm_marl.SwarmEngagement(
        "paper_s1", num_envs=2, seed=3, adversary=f"scripted:{name}", backend=backend
    )
    heading_before = engine.adversary_state[..., 2].clone()
    for _ in range(3):
        engine.step(torch.zeros(2, engine.action_size))
    alive = engine.adversary_alive
    # the units hold their course: headings unchanged up to the turn-rate controller's noise
    change = (engine.adversary_state[..., 2] - heading_before).abs()[alive]
    assert float(change.max()) < 0.05
