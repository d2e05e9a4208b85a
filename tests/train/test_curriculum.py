"""Curriculum promotion rules, configs, and the scenario-mixture env."""

import pytest
from torchrl.envs.utils import check_env_specs

from swarm_marl.config import ConfigError
from swarm_marl.train.config import CurriculumConfig, load_run_config
from swarm_marl.train.curriculum import Curriculum
from swarm_marl.train.scenario_mix import ScenarioMixEnv, split_batch


def curriculum(**promotion):
    return Curriculum(
        CurriculumConfig.model_validate(
            {
                "stages": [
                    {"name": "a", "scenarios": {"paper_easy": 1.0}, "promotion": promotion},
                    {"name": "b", "scenarios": {"paper_s1": 1.0}, "promotion": {"frames": 100}},
                ]
            }
        )
    )


def test_threshold_must_hold_for_k_evaluations():
    c = curriculum(metric="elimination_rate", threshold=0.9, hold=2)
    assert not c.after_evaluation({"elimination_rate": 0.95}, 10)
    assert not c.after_evaluation({"elimination_rate": 0.5}, 20)  # streak broken
    assert not c.after_evaluation({"elimination_rate": 0.91}, 30)
    assert c.after_evaluation({"elimination_rate": 0.92}, 40)
    assert c.state.stage == 1 and c.state.stage_start_frames == 40 and c.state.hold == 0


def test_leak_rate_promotes_when_low_enough():
    c = curriculum(metric="leak_rate", threshold=0.1, hold=1)
    assert not c.after_evaluation({"leak_rate": 0.3}, 10)
    assert c.after_evaluation({"leak_rate": 0.05}, 20)


def test_frame_budget_ends_a_stage_and_the_last_stage_stays():
    c = curriculum(frames=50)
    assert not c.check_budget(49)
    assert c.check_budget(50)
    assert not c.check_budget(10_000)  # last stage
    assert c.stage.name == "b"


def test_a_stage_needs_some_promotion_rule():
    with pytest.raises(ValueError, match="give a threshold, a frames budget, or both"):
        curriculum()


def test_shipped_curricula_and_agents_load():
    for name in ("quick", "paper"):
        for agent in ("td3", "td3_small"):
            config = load_run_config(name, agent)
            assert config.curriculum.stages and config.agent.network.hidden
    paper = load_run_config("paper").curriculum
    assert [list(s.scenarios) for s in paper.stages][-1] == [
        "paper_easy",
        "paper_s1",
        "paper_s2",
        "paper_s3",
    ]
    assert load_run_config("paper").agent.network.hidden == [500, 300, 100]


def test_run_config_errors_name_the_key():
    with pytest.raises(ConfigError, match="unknown curriculum 'fast'"):
        load_run_config("fast")
    with pytest.raises(ConfigError, match=r"unknown key 'lr' at agent\.optim; allowed: actor_lr"):
        load_run_config("quick", overrides=["agent.optim.lr=1"])
    with pytest.raises(
        ConfigError, match=r"curriculum\.total_frames: .*greater than or equal to 1"
    ):
        load_run_config("quick", overrides=["total_frames=0"])


def test_split_batch():
    assert split_batch([1.0], 8) == [8]
    assert split_batch([0.3, 0.7], 10) == [3, 7]
    counts = split_batch([0.1, 0.3, 0.3, 0.3], 8)
    assert sum(counts) == 8 and min(counts) >= 1
    with pytest.raises(ValueError, match="must be >= the number of scenarios"):
        split_batch([1, 1, 1], 2)


def test_mixture_env_specs_and_overrides():
    env = ScenarioMixEnv(
        {"paper_easy": 0.5, "paper_s2": 0.5},
        num_envs=4,
        overrides={"paper_easy": ["commander.spawn.0.count=60"]},
    )
    assert env.parts[0].engine.num_commander_units == 60
    check_env_specs(env, seed=0)
    rollout = env.rollout(12, break_when_any_done=False)
    assert rollout.batch_size == (4, 12)
