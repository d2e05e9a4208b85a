"""One seed rule for every view: integers in [0, 2**64) of any integral type, no wrapping."""

import gymnasium
import numpy as np
import pytest
import torch

import swarm_marl
from swarm_marl import SwarmEngagement, make_torchrl_env, swarm_engagement_v0

SCENARIO = "paper_s2"


def first_observation_parallel(seed):
    return swarm_engagement_v0.parallel_env(scenario=SCENARIO).reset(seed=seed)[0]["commander_0"]


def first_observation_aec(seed):
    env = swarm_engagement_v0.env(scenario=SCENARIO)
    env.reset(seed=seed)
    return env.observe("commander_0")


def first_observation_gymnasium(seed):
    return gymnasium.make(swarm_marl.views.gymnasium_env.ENV_ID, scenario=SCENARIO).reset(
        seed=seed
    )[0]


def first_observation_torchrl_set_seed(seed):
    env = make_torchrl_env(SCENARIO, num_envs=2)
    env.set_seed(seed)
    return env.reset()["commander", "observation"][0, 0].numpy()


def first_observation_torchrl_reset(seed):
    env = make_torchrl_env(SCENARIO, num_envs=2)
    return env.reset(seed=seed)["commander", "observation"][0, 0].numpy()


def first_observation_torchrl_constructor(seed):
    env = make_torchrl_env(SCENARIO, num_envs=2, seed=seed)
    return env.reset()["commander", "observation"][0, 0].numpy()


def first_observation_engine(seed):
    engine = SwarmEngagement(SCENARIO)
    engine.reset(seed=seed)
    return engine.observe()["commander"][0].numpy()


VIEWS = {
    "parallel": first_observation_parallel,
    "aec": first_observation_aec,
    "gymnasium": first_observation_gymnasium,
    "torchrl_set_seed": first_observation_torchrl_set_seed,
    "torchrl_reset": first_observation_torchrl_reset,
    "torchrl_constructor": first_observation_torchrl_constructor,
    "engine": first_observation_engine,
}
every_view = pytest.mark.parametrize("first_observation", VIEWS.values(), ids=VIEWS.keys())


@every_view
@pytest.mark.parametrize(
    "seed",
    [np.int64(3), np.uint32(3), np.array(3), torch.tensor(3)],
    ids=["np.int64", "np.uint32", "0-d array", "0-d tensor"],
)
def test_integral_seeds_of_any_type_mean_the_same_seed(first_observation, seed):
    np.testing.assert_allclose(first_observation(seed), first_observation(3), atol=1e-5)


@every_view
def test_the_whole_range_is_accepted_and_nothing_wraps(first_observation):
    top = first_observation(2**64 - 1)
    assert top.shape == first_observation(0).shape
    assert not np.array_equal(first_observation(2**32 + 3), first_observation(3))


@every_view
@pytest.mark.parametrize(
    ("seed", "error", "message"),
    [
        (-1, ValueError, r"seed must lie in \[0, 2\*\*64\), got -1"),
        (2**64, ValueError, r"seed must lie in \[0, 2\*\*64\)"),
        (2**64 + 3, ValueError, r"seed must lie in \[0, 2\*\*64\)"),
        (True, TypeError, "seed must be an integer"),
        (np.True_, TypeError, "seed must be an integer"),
        (torch.tensor(True), TypeError, "seed must be an integer"),
        (1.0, TypeError, "seed must be an integer"),
        ("3", TypeError, "seed must be an integer"),
        (torch.tensor([[3]]), TypeError, "seed must be an integer"),
    ],
    ids=["-1", "2**64", "2**64+3", "True", "np.True_", "bool tensor", "float", "str", "2-d tensor"],
)
def test_bad_seeds_are_clear_errors(first_observation, seed, error, message):
    with pytest.raises(error, match=message):
        first_observation(seed)


def test_same_seed_same_first_observation_in_every_view():
    reference = first_observation_parallel(7)
    for name, first_observation in VIEWS.items():
        np.testing.assert_allclose(first_observation(7), reference, atol=1e-5, err_msg=name)


def test_a_bad_seed_leaves_the_env_as_it_was():
    env = swarm_engagement_v0.parallel_env(scenario=SCENARIO)
    env.reset(seed=0)
    before = env.state()
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    np.testing.assert_array_equal(env.state(), before)
    engine = SwarmEngagement(SCENARIO, num_envs=2, seed=0)
    keys = engine.spawn_rng.keys.clone()
    with pytest.raises(ValueError, match=r"seed\[1\]"):
        engine.reset(seed=[1, -1])
    assert torch.equal(engine.spawn_rng.keys, keys)


def test_torchrl_set_seed_returns_the_next_seed_of_the_chain():
    env = make_torchrl_env(SCENARIO, num_envs=2)
    next_seed = env.set_seed(np.int64(3))
    assert isinstance(next_seed, int) and next_seed == env.set_seed(3)
    assert env.set_seed(torch.tensor(3)) == next_seed
    with pytest.raises(ValueError, match="seed must lie"):
        env.set_seed(-1)


def test_torchrl_env_starts_from_os_entropy_by_default():
    a, b = make_torchrl_env(SCENARIO, num_envs=2), make_torchrl_env(SCENARIO, num_envs=2)
    obs_a, obs_b = (env.reset()["commander", "observation"] for env in (a, b))
    assert not torch.equal(obs_a, obs_b)
    c, d = (make_torchrl_env(SCENARIO, num_envs=2, seed=5) for _ in range(2))
    assert torch.equal(c.reset()["commander", "observation"], d.reset()["commander", "observation"])


def test_torchrl_reset_rejects_unknown_keywords():
    env = make_torchrl_env(SCENARIO, num_envs=2)
    with pytest.raises(TypeError, match="unexpected keyword arguments"):
        env.reset(sed=3)
