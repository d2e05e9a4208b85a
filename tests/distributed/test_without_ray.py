"""Without the `ray` extra, every Ray option is one clear error naming the extra."""

from __future__ import annotations

import sys

import pytest
import yaml

from swarm_marl.cli import main
from swarm_marl.cluster import RAY_EXTRA, require_ray
from swarm_marl.config.loading import ConfigError
from swarm_marl.selfplay.config import load_selfplay_config
from swarm_marl.selfplay.loop import run_selfplay
from swarm_marl.train import builders, load_run_config
from tests.selfplay.test_loop import TINY


@pytest.fixture
def no_ray(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError


def test_require_ray_names_the_extra(no_ray):
    with pytest.raises(ConfigError, match=r"executor: ray needs Ray.*swarm-marl\[ray\]"):
        require_ray("executor: ray")
    assert "swarm-marl[ray]" in RAY_EXTRA


def test_the_ray_collector_names_the_extra(no_ray):
    config = load_run_config("s1_only", "td3_small", ["collector.backend=ray"])
    with pytest.raises(ConfigError, match=r"collector.backend=ray needs Ray.*swarm-marl\[ray\]"):
        builders.make_collector(
            config.agent, None, None, total_frames=256, make_env_fn=lambda: None
        )


def test_the_ray_executor_names_the_extra_before_touching_the_run_folder(no_ray, tmp_path):
    path = tmp_path / "sp.yaml"
    path.write_text(yaml.safe_dump({**TINY, "executor": "ray"}))
    with pytest.raises(ConfigError, match=r"swarm-marl\[ray\]"):
        run_selfplay(load_selfplay_config(path), tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_a_tournament_on_ray_without_ray_exits_with_the_message(no_ray, tmp_path, capsys):
    from swarm_marl.sides.policy_files import save_policy

    config = load_run_config("s1_only", "td3_small", ["agent.network.features=8"])
    stage = config.curriculum.stages[0]
    scenario = builders.stage_scenario_config(stage)
    actor = builders.make_actor(config.agent, scenario)
    policy = save_policy(
        tmp_path / "c.pt",
        actor.module.state_dict(),
        config.agent.model_dump(),
        scenario.model_dump(),
    )
    command = ["tournament", str(policy), "--scripted", "direct", "--out", str(tmp_path / "t")]
    assert main([*command, "--set", "executor=ray"]) == 2
    assert "swarm-marl[ray]" in capsys.readouterr().out
    assert not (tmp_path / "t" / "payoff.csv").exists()
