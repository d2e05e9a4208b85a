"""Scenario files load; configuration errors name the key and what is allowed."""

import pytest

from swarm_marl import SwarmEngagement
from swarm_marl.config import ConfigError, ScenarioConfig, load_scenario
from swarm_marl.paths import available_names
from tests.conftest import duel_scenario

SCENARIOS = available_names("envs")


def test_the_paper_scenarios_ship():
    assert {"paper_easy", "paper_s1", "paper_s2", "paper_s3"} <= set(SCENARIOS)


@pytest.mark.parametrize("name", SCENARIOS, ids=SCENARIOS)
def test_every_scenario_file_loads_and_builds_an_engine(name):
    config = load_scenario(name)
    assert isinstance(config, ScenarioConfig)
    assert config.name == name
    engine = SwarmEngagement(config, num_envs=2, seed=0)
    assert engine.commander_state.shape == (2, config.commander.num_units, 5)


def test_paper_counts_and_rewards():
    s1, s2, s3 = (load_scenario(f"paper_s{i}") for i in (1, 2, 3))
    assert (s1.commander.num_units, s1.adversary.num_units) == (100, 50)
    assert (s2.commander.num_units, s2.adversary.num_units) == (50, 50)
    assert s1.reward.superiority == 0 and s2.reward.superiority == 0
    assert s3.reward.superiority > 0
    # S3 is S2 with Reward-2: everything but the reward and the name is identical
    dump2, dump3 = s2.model_dump(), s3.model_dump()
    for key in ("reward", "name", "description"):
        dump2.pop(key), dump3.pop(key)
    assert dump2 == dump3


def test_easy_stage_gives_the_controlled_side_many_more_units():
    easy = load_scenario("paper_easy")
    assert easy.commander.num_units >= 2 * easy.adversary.num_units


def test_load_by_path(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("extends: paper_s1\nmax_cycles: 7\n")
    config = load_scenario(path)
    assert config.max_cycles == 7 and config.name == "mine"
    assert config.commander.num_units == 100


def test_unknown_scenario_lists_the_available_ones():
    with pytest.raises(ConfigError, match=r"unknown scenario 'paper_s9'.*paper_s1"):
        load_scenario("paper_s9")


def test_overrides_apply_with_dotted_keys_and_list_indices():
    config = load_scenario(
        "paper_s1",
        ["engagement.kill_probability=0.25", "commander.spawn.0.count=80", "max_cycles=12"],
    )
    assert config.engagement.kill_probability == 0.25
    assert config.commander.num_units == 80
    assert config.max_cycles == 12
    config = load_scenario("paper_s1", {"engagement.expend_interceptors": True})
    assert config.engagement.expend_interceptors is True


def test_exponent_numbers_without_a_dot_read_as_floats(tmp_path):
    from swarm_marl.train import load_run_config

    config = load_run_config("quick", "td3_small", ["agent.optim.actor_lr=1e-5"])
    assert config.agent.optim.actor_lr == 1e-5
    path = tmp_path / "s.yaml"
    path.write_text("extends: paper_s1\nreward: {time: -5E-2}\nname: 1e3x\n")
    config = load_scenario(path)
    assert config.reward.time == -0.05
    assert load_scenario("paper_s1", ["map.width=8e3"]).map.width == 8000.0


@pytest.mark.parametrize(
    ("override", "message"),
    [
        (
            "engagement.kill_prob=0.5",
            r"unknown key 'kill_prob' at engagement; allowed: .*"
            r"kill_probability",
        ),
        ("bogus=1", r"unknown key 'bogus' at top level"),
        (
            "engagement.kill_probability=1.5",
            r"engagement\.kill_probability: .*less than or equal "
            r"to 1 \(got 1\.5\)",
        ),
        ("max_cycles=ten", r"max_cycles: .*valid integer \(got 'ten'\)"),
        ("max_cycles=0", r"max_cycles: .*greater than or equal to 1"),
        ("commander.spawn.3.count=5", r"index '3' out of range 0\.\.0"),
        ("dynamics.v_min=400", r"dynamics: .*v_min \(400\.0\) must be below v_max"),
        ("engagement.expend_interceptors=maybe", r"engagement\.expend_interceptors: .*bool"),
        ("commander.spawn.0.std=[1, 1, 1, -1, 0]", r"std must be >= 0, negative for \['v'\]"),
        ("asset.position=[1, 2, 3]", r"asset\.position: .*at most 2 items"),
        ("reward.preset=reward_9", r"reward\.preset: .*'reward_1' or 'reward_2'"),
        ("novalue", r"expected key\.sub=value"),
    ],
)
def test_bad_values_name_the_key_and_what_is_allowed(override, message):
    with pytest.raises(ConfigError, match=message):
        load_scenario("paper_s1", [override])


def test_unknown_key_in_a_file_is_an_error(tmp_path):
    path = tmp_path / "typo.yaml"
    path.write_text("extends: paper_s1\nengagement: {impact_distanse: 20}\n")
    with pytest.raises(ConfigError, match=r"engagement\.impact_distanse: Extra inputs"):
        load_scenario(path)


def test_extends_loop_is_reported(tmp_path):
    (tmp_path / "a.yaml").write_text(f"extends: {tmp_path / 'b.yaml'}\n")
    (tmp_path / "b.yaml").write_text(f"extends: {tmp_path / 'a.yaml'}\n")
    with pytest.raises(ConfigError, match="extends chain loops"):
        load_scenario(tmp_path / "a.yaml")


def test_not_a_mapping_and_bad_yaml_are_clear(tmp_path):
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    (tmp_path / "broken.yaml").write_text("a: [1, 2\n")
    with pytest.raises(ConfigError, match="top level must be a mapping"):
        load_scenario(tmp_path / "list.yaml")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_scenario(tmp_path / "broken.yaml")


def test_reward_preset_fills_weights_and_explicit_weights_win():
    config = load_scenario("paper_s3", ["reward.superiority=2.0"])
    assert config.reward.superiority == 2.0
    assert config.reward.elimination == 1.0


def test_unknown_strategy_lists_the_registered_ones():
    with pytest.raises(ConfigError, match=r"unknown strategy 'kamikaze'; available: .*direct"):
        SwarmEngagement("paper_s1", overrides=["adversary.strategy.name=kamikaze"])


def test_strategy_params_are_validated():
    with pytest.raises(ConfigError, match=r"params \(spread\): spead: Extra inputs"):
        SwarmEngagement("paper_s1", overrides={"adversary.strategy.params": {"spead": 1.0}})
    with pytest.raises(ConfigError, match=r"speed: .*greater than 0"):
        SwarmEngagement("paper_s1", overrides={"adversary.strategy.params": {"speed": -3.0}})


def test_config_is_immutable():
    config = load_scenario(duel_scenario())
    with pytest.raises(Exception, match="frozen"):
        config.max_cycles = 3
