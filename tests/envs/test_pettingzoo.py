"""PettingZoo API conformance over every shipped scenario and both adversary modes."""

import pickle

import numpy as np
import pytest
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    state_test,
)

import swarm_marl
from swarm_marl import swarm_engagement_v0
from swarm_marl.config import ConfigError
from tests.envs.cases import both_adversary_modes, every_scenario


@both_adversary_modes
@every_scenario
def test_parallel_api(scenario, adversary):
    parallel_api_test(
        swarm_engagement_v0.parallel_env(scenario=scenario, adversary=adversary), num_cycles=200
    )


@both_adversary_modes
@every_scenario
def test_parallel_seed(scenario, adversary):
    parallel_seed_test(
        lambda: swarm_engagement_v0.parallel_env(scenario=scenario, adversary=adversary),
        num_cycles=100,
    )


@both_adversary_modes
@every_scenario
def test_aec_api(scenario, adversary):
    api_test(swarm_engagement_v0.env(scenario=scenario, adversary=adversary), num_cycles=100)


def test_max_cycles():
    max_cycles_test(swarm_engagement_v0)


@every_scenario
def test_render(scenario):
    render_test(
        lambda render_mode=None: swarm_engagement_v0.env(scenario=scenario, render_mode=render_mode)
    )


@both_adversary_modes
@every_scenario
def test_state(scenario, adversary):
    state_test(
        swarm_engagement_v0.env(scenario=scenario, adversary=adversary),
        swarm_engagement_v0.parallel_env(scenario=scenario, adversary=adversary),
    )


def play_episode(env, seed, action_seed):
    """Every step's five dicts, under actions drawn from a seeded generator."""
    gen = np.random.default_rng(action_seed)
    obs, infos = env.reset(seed=seed)
    history = [(obs, infos)]
    while env.agents:
        actions = {
            a: gen.uniform(-1, 1, env.action_space(a).shape).astype(np.float32) for a in env.agents
        }
        history.append(env.step(actions))
    return history


def assert_same(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            assert_same(a[key], b[key])
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            assert_same(x, y)
    elif isinstance(a, np.ndarray):
        assert np.array_equal(a, b)
    else:
        assert a == b


@both_adversary_modes
@every_scenario
def test_whole_episode_is_identical_for_the_same_seed(scenario, adversary):
    make = lambda: swarm_engagement_v0.parallel_env(scenario=scenario, adversary=adversary)  # noqa: E731
    first, second = play_episode(make(), 11, 5), play_episode(make(), 11, 5)
    assert len(first) > 2
    assert_same(first, second)
    other = play_episode(make(), 12, 5)
    assert not np.array_equal(first[0][0]["commander_0"], other[0][0]["commander_0"])


@both_adversary_modes
@every_scenario
def test_observations_inside_their_spaces_at_every_step(scenario, adversary):
    env = swarm_engagement_v0.parallel_env(scenario=scenario, adversary=adversary)
    for step in play_episode(env, 3, 3):
        observations = step[0]
        for agent, obs in observations.items():
            assert env.observation_space(agent).contains(obs), (agent, obs)


def test_infos_are_numeric_with_fixed_keys():
    env = swarm_engagement_v0.parallel_env(adversary="external")
    _, infos = env.reset(seed=0)
    keys = set(infos["commander_0"])
    assert keys == {
        "eliminated",
        "leaked",
        "lost",
        "commander_alive",
        "adversary_alive",
        "groups",
        "step",
    }
    for *_, infos in play_episode(env, 0, 0)[1:]:
        for info in infos.values():
            assert set(info) == keys and all(isinstance(v, int) for v in info.values())


def test_done_flags_are_python_bools_and_agents_leave_at_the_end():
    env = swarm_engagement_v0.parallel_env()
    history = play_episode(env, 0, 0)
    _, rewards, terminations, truncations, _ = history[-1]
    assert all(type(v) is bool for v in [*terminations.values(), *truncations.values()])
    assert all(type(v) is float for v in rewards.values())
    assert env.agents == []


def test_agents_by_adversary_mode():
    assert swarm_engagement_v0.parallel_env().possible_agents == ["commander_0"]
    assert swarm_engagement_v0.parallel_env(adversary="external").possible_agents == [
        "commander_0",
        "adversary_0",
    ]
    env = swarm_engagement_v0.parallel_env(adversary="scripted:evasive")
    assert env.engine.strategy.name == "evasive"


def test_package_re_exports_the_entry_points():
    for name in ("parallel_env", "env", "raw_env"):
        assert getattr(swarm_marl, name) is getattr(swarm_engagement_v0, name)
    assert "Observations" in swarm_engagement_v0.__doc__


def test_spaces_are_memoised_float32_boxes():
    env = swarm_engagement_v0.parallel_env(adversary="external")
    for agent in env.possible_agents:
        assert env.observation_space(agent) is env.observation_space(agent)
        assert env.action_space(agent) is env.action_space(agent)
        assert env.action_space(agent).dtype == np.float32
        assert env.observation_space(agent).shape == (63,)
    with pytest.raises(KeyError, match="unknown agent 'commander_1'"):
        env.action_space("commander_1")


def test_picklable_mid_episode():
    env = swarm_engagement_v0.parallel_env(render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    clone = pickle.loads(pickle.dumps(env))
    action = {"commander_0": np.zeros(21, np.float32)}
    a, b = env.step(action), clone.step(action)
    assert_same(a, b)


def test_kwargs_are_checked():
    with pytest.raises(TypeError, match="got an unexpected keyword argument 'colour'"):
        swarm_engagement_v0.parallel_env(colour="red")
    with pytest.raises(ValueError, match="render_mode must be one of"):
        swarm_engagement_v0.parallel_env(render_mode="ansi")
    with pytest.raises(ConfigError, match="unknown strategy 'kamikaze'"):
        swarm_engagement_v0.parallel_env(adversary="scripted:kamikaze")
    with pytest.raises(ConfigError, match="is not a driver spec"):
        swarm_engagement_v0.parallel_env(adversary="learned")
    with pytest.raises(ConfigError, match="unknown scenario"):
        swarm_engagement_v0.parallel_env(scenario="paper_s9")
    env = swarm_engagement_v0.parallel_env(
        max_cycles=5, engagement__kill_probability=0.5, overrides={"stats_backend": "sklearn"}
    )
    assert env.engine.config.max_cycles == 5
    assert env.engine.config.engagement.kill_probability == 0.5
    assert env.engine.config.stats_backend == "sklearn"


class TestBadInput:
    def fresh(self, **kwargs):
        env = swarm_engagement_v0.parallel_env(**kwargs)
        env.reset(seed=0)
        return env

    def test_step_before_reset(self):
        env = swarm_engagement_v0.parallel_env()
        with pytest.raises(RuntimeError, match="before reset"):
            env.step({"commander_0": np.zeros(21, np.float32)})

    def test_step_after_the_end(self):
        env = self.fresh(max_cycles=2)
        for _ in range(2):
            env.step({"commander_0": np.zeros(21, np.float32)})
        with pytest.raises(RuntimeError, match="after the episode ended"):
            env.step({"commander_0": np.zeros(21, np.float32)})
        env.reset()
        env.step({"commander_0": np.zeros(21, np.float32)})

    @pytest.mark.parametrize(
        ("actions", "error", "message"),
        [
            (
                {"commander_0": np.zeros(20, np.float32)},
                ValueError,
                r"commander_0: action must have shape \(21,\)",
            ),
            (
                {"commander_0": np.full(21, np.nan, np.float32)},
                ValueError,
                "commander_0: action contains NaN",
            ),
            ({"commander_0": np.full(21, np.inf, np.float32)}, ValueError, "contains inf"),
            ({"commander_0": np.array(["a"] * 21)}, TypeError, "dtype must be floating point"),
            ({"commander_0": np.zeros(21, np.int64)}, TypeError, "dtype must be floating point"),
            ({"commander_0": np.zeros(21, np.uint8)}, TypeError, "float16, float32 or float64"),
            (
                {"commander_0": np.zeros(21), "commander_1": np.zeros(21)},
                ValueError,
                r"unknown agents \['commander_1'\]",
            ),
            ({}, ValueError, r"missing actions for agents \['commander_0'\]"),
            ([np.zeros(21)], TypeError, "actions must be a dict"),
        ],
    )
    def test_malformed_actions_raise_and_leave_the_env_usable(self, actions, error, message):
        env = self.fresh()
        before = env.state()
        with pytest.raises(error, match=message):
            env.step(actions)
        np.testing.assert_array_equal(env.state(), before)
        obs, *_ = env.step({"commander_0": np.zeros(21, np.float32)})
        assert obs["commander_0"].shape == (63,)

    def test_adversary_errors_name_the_adversary(self):
        env = self.fresh(adversary="external")
        with pytest.raises(ValueError, match="adversary_0: action must have shape"):
            env.step({"commander_0": np.zeros(21), "adversary_0": np.zeros(3)})

    def test_finite_out_of_range_actions_are_clipped(self):
        a, b = self.fresh(), self.fresh()
        big = np.full(21, 50.0, np.float32)
        one = np.ones(21, np.float32)
        assert_same(a.step({"commander_0": big}), b.step({"commander_0": one}))

    def test_float64_and_list_actions_are_accepted(self):
        env = self.fresh()
        env.step({"commander_0": [0.0] * 21})
        env.step({"commander_0": np.zeros(21, np.float64)})


def test_unseeded_episodes_differ_seeded_ones_repeat():
    a, b = swarm_engagement_v0.parallel_env(), swarm_engagement_v0.parallel_env()
    first_a, first_b = a.reset()[0]["commander_0"], b.reset()[0]["commander_0"]
    assert not np.array_equal(first_a, first_b)
    assert np.array_equal(a.reset(seed=3)[0]["commander_0"], b.reset(seed=3)[0]["commander_0"])
