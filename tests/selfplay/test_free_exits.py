"""Exits are not free in self-play: shipped configs set an exit weight, and training a
learned attacker under `reward.exited=0` says so in one line naming the key."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from rich.console import Console

from swarm_marl.selfplay.config import load_selfplay_config
from swarm_marl.selfplay.loop import SelfPlayRun
from swarm_marl.selfplay.paths import RunPaths
from swarm_marl.selfplay.plan import best_response_run_config
from swarm_marl.train.config import RunConfig, free_exit_warning, load_run_config

PROJECT_ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted(
    path
    for folder in ("curricula", "experiments")
    for path in (PROJECT_ROOT / folder).glob("*.yaml")
    if yaml.safe_load(path.read_text()).get("kind") == "selfplay"
)


def adversary_run(config_path: Path | str, overrides=()) -> RunConfig:
    config = load_selfplay_config(config_path, list(overrides))
    data = best_response_run_config(config, RunPaths(Path("/nowhere")), "adversary", 0, 64)
    return RunConfig.model_validate(data)


def test_shipped_selfplay_configs_are_found():
    assert {"selfplay.yaml", "selfplay_smoke.yaml"} <= {path.name for path in SHIPPED}


@pytest.mark.parametrize("path", SHIPPED, ids=lambda path: path.name)
def test_every_shipped_selfplay_config_sets_an_exit_weight(path):
    overrides = yaml.safe_load(path.read_text()).get("scenario_overrides", [])
    weights = [float(o.partition("=")[2]) for o in overrides if o.startswith("reward.exited=")]
    assert weights and weights[-1] > 0.0


@pytest.mark.parametrize("name", ["selfplay", "selfplay_smoke"])
def test_the_attackers_of_the_shipped_curricula_pay_for_exits(name):
    assert free_exit_warning(adversary_run(name)) is None


def test_a_learned_attacker_with_free_exits_gets_one_line_naming_the_key():
    config = load_run_config("s1_only", "td3_small", ["side=adversary", "opponent=pool:pool"])
    message = free_exit_warning(config)
    assert message is not None and "\n" not in message
    assert "reward.exited" in message and "paper_s1" in message
    # the commander side and an exit weight are quiet
    assert free_exit_warning(load_run_config("s1_only", "td3_small")) is None
    overrides = ["scenario_overrides=[reward.exited=0.5]"]
    assert free_exit_warning(adversary_run("selfplay_smoke", overrides)) is None
    weights = ["scenario_overrides=[reward.exited=1.0,adversary_reward.mode=weights]"]
    own = free_exit_warning(adversary_run("selfplay_smoke", weights))
    assert own is not None and "adversary_reward.exited" in own


def test_the_selfplay_run_prints_the_warning(tmp_path):
    config = load_selfplay_config("selfplay_smoke", ["scenario_overrides=[]"])
    console = Console(record=True, width=400)
    run = SelfPlayRun(config, tmp_path / "run", console=console)
    try:
        run._warn_free_exits()
    finally:
        run.close()
    assert "reward.exited leaves fleeing free" in console.export_text()
