"""Self-play configs: the shipped ones validate; bad values give errors naming the key."""

from __future__ import annotations

import pytest
import yaml

from swarm_marl.cli import main
from swarm_marl.config import ConfigError
from swarm_marl.selfplay.config import load_saved_selfplay_config, load_selfplay_config
from swarm_marl.selfplay.paths import RunPaths
from swarm_marl.selfplay.plan import best_response_run_config


@pytest.mark.parametrize("name", ["selfplay", "selfplay_smoke"])
def test_shipped_selfplay_configs_load(name):
    config = load_selfplay_config(name)
    assert config.generations >= 2 and config.anchor_strategies
    assert config.roles(0) == ["commander"]


def test_schedules_pick_the_roles_of_each_generation():
    both = load_selfplay_config("selfplay_smoke", ["schedule=both"])
    assert both.roles(1) == both.roles(2) == ["commander", "adversary"]
    alternate = load_selfplay_config("selfplay_smoke", ["schedule=alternate"])
    assert [alternate.roles(g) for g in (1, 2, 3)] == [["adversary"], ["commander"], ["adversary"]]


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("schedule=sometimes", r"schedule: Input should be 'alternate', 'both' or 'league'"),
        ("meta_solver=best", r"meta_solver: Input should be 'nash', 'uniform', 'latest'"),
        ("br_budget_frames=0", r"br_budget_frames: Input should be greater than or equal to 1"),
        ("anchor_weight=1.5", r"anchor_weight: Input should be less than or equal to 1"),
        ("anchors=[direct, teleport]", r"anchors: .*unknown strategies \['teleport'\]"),
        ("br_init=warm", r"br_init: Input should be 'scratch' or 'latest'"),
        ("payoff_episodes=-2", r"payoff_episodes: Input should be greater than or equal to 1"),
        ("initial_commander=/nowhere/policy.pt", r"neither 'train' nor an existing policy"),
        ("generation=3", r"unknown key 'generation' at top level; allowed: .*generations"),
        ("win_scale=0", r"win_scale: Input should be greater than 0"),
    ],
)
def test_bad_values_name_the_key(override, message):
    with pytest.raises(ConfigError, match=message):
        load_selfplay_config("selfplay_smoke", [override])


def test_role_overrides_reach_only_their_role(tmp_path):
    config = load_selfplay_config(
        "selfplay_smoke",
        ["role_overrides={commander: [agent.prior.source=heuristic, agent.prior.frames=512]}"],
    )
    commander = best_response_run_config(config, RunPaths(tmp_path), "commander", 0, 1000)
    assert commander["agent"]["prior"]["source"] == "heuristic"
    assert commander["agent"]["prior"]["frames"] == 512
    with pytest.raises(
        ConfigError,
        match=r"adversary best responses: .*agent\.prior\.source='heuristic' is the commander's",
    ):
        load_selfplay_config(
            "selfplay_smoke", ["training_overrides=[agent.prior.source=heuristic]"]
        )
    with pytest.raises(ConfigError, match=r"commander best responses: .*agent\.prior\.ratio"):
        load_selfplay_config(
            "selfplay_smoke", ["role_overrides={commander: [agent.prior.ratio=2]}"]
        )


def test_missing_references_and_wrong_files_are_clear(tmp_path):
    with pytest.raises(ConfigError, match="unknown curriculum 'nope'"):
        load_selfplay_config("selfplay_smoke", ["curriculum=nope"])
    with pytest.raises(ConfigError, match="unknown agent 'nope'"):
        load_selfplay_config("selfplay_smoke", ["agent=nope"])
    with pytest.raises(ConfigError, match="not a self-play config"):
        load_selfplay_config("quick")
    with pytest.raises(ConfigError, match="unknown self-play config 'nope'"):
        load_selfplay_config("nope")
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "config.yaml").write_text(
        yaml.safe_dump(load_selfplay_config("selfplay_smoke").model_dump())
    )
    with pytest.raises(
        ConfigError,
        match=r"only generations, exploitability_frames, .*, executor, ray\.\* may change",
    ):
        load_saved_selfplay_config(folder, ["meta_solver=uniform"])
    assert load_saved_selfplay_config(folder, ["generations=5"]).generations == 5
    # Where the jobs run may change: a local run continues on a cluster and back.
    moved = load_saved_selfplay_config(
        folder, ["executor=ray", "ray.address=auto", "ray.best_response_cpus=2"]
    )
    assert moved.executor == "ray" and moved.ray.address == "auto"
    assert moved.ray.best_response_cpus == 2.0


def test_cli_reports_config_errors_with_exit_code_2(tmp_path, capsys):
    assert main(["selfplay", "selfplay_smoke", "--set", "schedule=x"]) == 2
    assert "schedule" in capsys.readouterr().out
    assert main(["selfplay", "--resume", str(tmp_path)]) == 2
    assert "no config.yaml" in capsys.readouterr().out
    assert main(["selfplay"]) == 2
