"""Config limits: every number finite (and within float32), every name a safe name."""

import pytest

from swarm_marl.config import ConfigError, load_scenario
from swarm_marl.config.schema import NAME_PATTERN, Section, safe_name
from swarm_marl.paths import available_names
from swarm_marl.train.config import load_run_config, load_saved_run_config, training_curricula


def _all_sections(cls: type = Section) -> list[type]:
    found = []
    for sub in cls.__subclasses__():
        found += [sub, *_all_sections(sub)]
    return found


def test_every_section_forbids_inf_and_nan():
    import swarm_marl.train.config  # noqa: F401  (registers the training sections)

    sections = _all_sections()
    assert len(sections) > 20
    assert all(section.model_config.get("allow_inf_nan") is False for section in sections)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("map.width=.inf", "paper_s1: map.width: Input should be a finite number (got inf)"),
        ("reward.elimination=.nan", "reward.elimination: Input should be a finite number"),
        ("dynamics.v_max=.inf", "dynamics.v_max: Input should be a finite number (got inf)"),
        ("dynamics.v_min=-.inf", "dynamics.v_min: Input should be a finite number (got -inf)"),
        ("commander.spawn.0.mean.1=.nan", "commander.spawn.0.mean.1: Input should be a finite"),
        ("commander.spawn.0.std=[0, 0, 0, .inf, 0]", "commander.spawn.0.std.3: Input should be a"),
        ("asset.position=[.nan, 0.0]", "asset.position.0: Input should be a finite number"),
        ("action.std_max=[.inf, 0.1]", "action.std_max.0: Input should be a finite number"),
        ("observation.min_std=.inf", "observation.min_std: Input should be a finite number"),
        ("adversary_reward.leak=.nan", "adversary_reward.leak: Input should be a finite"),
        (
            "adversary.strategy.params.speed=.inf",
            "adversary.strategy.params.speed: Input should be a finite number (got inf)",
        ),
        (
            "adversary.strategy.params={a: {b: [1.0, .nan]}}",
            "adversary.strategy.params.a.b.1: Input should be a finite number (got nan)",
        ),
        (  # strategy parameter models convert strings, so "inf" as text is caught too
            "adversary.strategy.params.speed='inf'",
            "adversary.strategy.params.speed: Input should be a finite number (got inf)",
        ),
        ("map.width=1.0e+39", "map.width: Input should be within the float32 range"),
        ("reward.leak=-1.0e+300", "reward.leak: Input should be within the float32 range"),
        ("asset.position=[1.0e+39, 0.0]", "asset.position.0: Input should be within the float32"),
    ],
)
def test_non_finite_scenario_numbers_are_config_errors_naming_the_key(override, message):
    with pytest.raises(ConfigError) as info:
        load_scenario("paper_s1", [override])
    assert message in str(info.value)


def test_non_finite_numbers_in_a_yaml_file(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("extends: paper_s1\nreward: {elimination: .nan}\n")
    with pytest.raises(ConfigError, match=r"reward\.elimination: Input should be a finite number"):
        load_scenario(path)


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("agent.optim.actor_lr=.nan", "agent.optim.actor_lr"),
        ("agent.loss.policy_noise=.inf", "agent.loss.policy_noise"),
        ("agent.exploration.sigma_init=.nan", "agent.exploration.sigma_init"),
        ("curriculum.stages.0.promotion.threshold=.inf", "curriculum.stages.0.promotion.threshold"),
        ("curriculum.stages.0.scenarios.paper_easy=.inf", r"curriculum.stages.0.scenarios.\S+"),
    ],
)
def test_non_finite_training_numbers_are_config_errors(override, key):
    with pytest.raises(ConfigError, match=rf"{key}: Input should be a finite number"):
        load_run_config("quick", "td3", [override])


BAD_NAMES = ["../../x", "..", "a..b", ".hidden", "a/b", "a\\b", "", "-x", "a b", "x" * 65]


@pytest.mark.parametrize("name", BAD_NAMES, ids=repr)
@pytest.mark.parametrize(
    "key", ["agent.name", "curriculum.name", "curriculum.stages.0.name"], ids=str
)
def test_training_names_must_be_names(key, name):
    with pytest.raises(ConfigError) as info:
        load_run_config("quick", "td3", [f"{key}='{name}'"])
    text = str(info.value)
    assert f"{key}: Input should be a name matching {NAME_PATTERN}" in text


@pytest.mark.parametrize("name", BAD_NAMES, ids=repr)
def test_scenario_name_must_be_a_name(name):
    with pytest.raises(ConfigError, match=r"paper_s1: name: Input should be a name matching"):
        load_scenario("paper_s1", {"name": name})


def test_names_through_key_value_text_and_yaml_files(tmp_path):
    with pytest.raises(ConfigError, match=r"curriculum\.name: Input should be a name"):
        load_run_config("quick", "td3", ["curriculum.name=../../x"])
    agent = tmp_path / "agent.yaml"
    agent.write_text("name: ../../outside\n")
    with pytest.raises(ConfigError, match=r"agent\.name: Input should be a name"):
        load_run_config("quick", agent)
    (tmp_path / "config.yaml").write_text("agent: {name: ../x}\n")
    with pytest.raises(ConfigError, match=r"agent\.name: Input should be a name"):
        load_saved_run_config(tmp_path)


@pytest.mark.parametrize("name", ["paper_s1", "td3_small", "easy+s1+s2", "v1.2-b", "A"])
def test_good_names_pass(name):
    assert load_scenario("paper_s1", {"name": name}).name == name
    assert load_run_config("quick", "td3", [f"curriculum.stages.0.name={name}"])


@pytest.mark.parametrize("curriculum", training_curricula())
@pytest.mark.parametrize("agent", available_names("agents"))
def test_shipped_agents_and_curricula_load(agent, curriculum):
    config = load_run_config(curriculum, agent)
    assert config.agent.name == agent and config.curriculum.name == curriculum


def test_a_self_play_config_is_not_a_training_curriculum():
    assert set(available_names("curricula")) - set(training_curricula()) == {
        "selfplay",
        "selfplay_league",
        "selfplay_smoke",
    }
    with pytest.raises(ConfigError, match=r"a self-play config.*swarm-marl selfplay"):
        load_run_config("selfplay_smoke", "td3_small")


def test_a_file_stem_that_is_no_name_gives_a_safe_default_name(tmp_path):
    path = tmp_path / "my scenario..v2.yaml"
    path.write_text("extends: paper_s1\n")
    assert load_scenario(path).name == "my_scenario_v2"
    assert safe_name("-x") == "n-x" and safe_name("") == "n"
