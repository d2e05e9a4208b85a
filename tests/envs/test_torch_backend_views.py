"""Every view's checkers and seed rules on the torch backend (the suite's default is numba)."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test
from torchrl.envs.utils import check_env_specs

from swarm_marl import make_torchrl_env, swarm_engagement_v0
from swarm_marl.core.rng import BatchRandom
from swarm_marl.kernels.rng import draw_bits, normal_fill, uniform_at

pytestmark = pytest.mark.slow  # every checker again on the torch backend

SCENARIOS = ("paper_s1", "paper_s2")


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("adversary", [None, "external"])
def test_pettingzoo_checkers_on_the_torch_backend(scenario, adversary):
    make = lambda: swarm_engagement_v0.parallel_env(  # noqa: E731
        scenario=scenario, adversary=adversary, backend="torch"
    )
    assert make().unwrapped.engine.backend == "torch"
    parallel_api_test(make(), num_cycles=60)
    parallel_seed_test(make, num_cycles=40)
    api_test(
        swarm_engagement_v0.env(scenario=scenario, adversary=adversary, backend="torch"),
        num_cycles=40,
    )


def test_gymnasium_and_torchrl_checkers_on_the_torch_backend():
    env = gymnasium.make("swarm_marl/Commander-v0", scenario="paper_s1", backend="torch")
    assert env.unwrapped.engine.backend == "torch"
    check_env(env.unwrapped, skip_render_check=True)
    batched = make_torchrl_env("paper_s1", num_envs=4, seed=0, backend="torch")
    assert batched.engine.backend == "torch"
    check_env_specs(batched)


@pytest.mark.parametrize("backend", ["numba", "torch"])
def test_same_seed_same_trajectory_in_every_view(backend):
    def pettingzoo_run():
        env = swarm_engagement_v0.parallel_env(scenario="paper_s1", backend=backend)
        observations, _ = env.reset(seed=7)
        trace = [observations["commander_0"]]
        gen = np.random.default_rng(0)
        for _ in range(6):
            action = gen.uniform(-1, 1, 21).astype(np.float32)
            observations, rewards, *_ = env.step({"commander_0": action})
            trace += [observations["commander_0"], np.array([rewards["commander_0"]])]
        return np.concatenate(trace)

    np.testing.assert_array_equal(pettingzoo_run(), pettingzoo_run())

    def torchrl_run():
        env = make_torchrl_env("paper_s1", num_envs=3, backend=backend)
        env.set_seed(7)
        torch.manual_seed(0)  # rollout's random actions come from torch's global generator
        return env.rollout(6, break_when_any_done=False)["next", "commander", "observation"]

    assert torch.equal(torchrl_run(), torchrl_run())


def test_kernel_streams_draw_the_batch_random_bits_uniforms_and_normals():
    rng = BatchRandom(5, seed=2**63 + 11, salt=37)
    rng.counters += torch.arange(5) * 7
    keys, counters = rng.keys.numpy().copy(), rng.counters.numpy().copy()
    bits = rng.bits((9,)).numpy()
    uniforms = rng.uniform((9,)).numpy()
    normals = rng.normal((9,)).numpy()
    out = np.empty(9, np.float32)
    for b in range(5):
        assert [int(draw_bits(keys[b], counters[b], e)) for e in range(9)] == bits[b].tolist()
        assert [uniform_at(keys[b], counters[b] + 1, e) for e in range(9)] == uniforms[b].tolist()
        normal_fill(keys[b], counters[b] + 2, out)
        np.testing.assert_allclose(out, normals[b], rtol=0, atol=1e-6)  # float32 libm vs SLEEF
