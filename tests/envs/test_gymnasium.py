"""Gymnasium single-agent view: registration, env_checker, bad input."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import swarm_marl  # noqa: F401  (registers the ids)
from swarm_marl.config import ConfigError
from swarm_marl.paths import available_names
from swarm_marl.views.gymnasium_env import ENV_ID

SCENARIOS = available_names("envs")


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_check_env(scenario):
    env = gymnasium.make(ENV_ID, scenario=scenario, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)


def test_registered_id_and_an_episode():
    env = gymnasium.make("swarm_marl/Commander-v0", scenario="paper_s2", max_cycles=6)
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs) and info["step"] == 0
    done = False
    steps = 0
    while not done:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs) and isinstance(reward, float)
        done = terminated or truncated
        steps += 1
    assert steps <= 6 and info["step"] == steps


def test_same_seed_same_episode():
    def run():
        env = gymnasium.make(ENV_ID, scenario="paper_s1")
        env.action_space.seed(3)
        obs, _ = env.reset(seed=4)
        trace = [obs]
        for _ in range(8):
            obs, reward, *_ = env.step(env.action_space.sample())
            trace += [obs, np.float32(reward)]
        return trace

    for a, b in zip(run(), run(), strict=True):
        np.testing.assert_array_equal(a, b)


def test_bad_input():
    env = gymnasium.make(ENV_ID).unwrapped
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(np.zeros(21, np.float32))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(21,\)"):
        env.step(np.zeros(3, np.float32))
    with pytest.raises(ValueError, match="commander: action contains NaN"):
        env.step(np.full(21, np.nan, np.float32))
    with pytest.raises(TypeError, match="commander: action dtype must be floating point"):
        env.step(np.zeros(21, np.int64))
    env.step(np.zeros(21, np.float32))
    with pytest.raises(ConfigError, match="needs a driven adversary"):
        gymnasium.make(ENV_ID, adversary="external")
