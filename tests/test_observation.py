"""Observations: layout, bounds, degenerate swarms, permutation invariance, mirror view."""

import numpy as np
import pytest
import torch

from swarm_marl import SwarmEngagement
from swarm_marl.core.observation_layout import observation_bounds, observation_size
from swarm_marl.paths import available_names

SCENARIOS = available_names("envs")


def random_action(engine, gen):
    return torch.rand(engine.num_envs, engine.action_size, generator=gen) * 2 - 1


def assert_in_bounds(engine, observations):
    low, high = (torch.as_tensor(b) for b in observation_bounds(engine.config))
    for side, obs in observations.items():
        assert obs.dtype == torch.float32, side
        assert obs.shape == (engine.num_envs, engine.observation_size), side
        assert torch.isfinite(obs).all(), side
        assert (obs >= low).all() and (obs <= high).all(), side


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_observations_stay_finite_and_in_bounds_over_episodes(scenario):
    engine = SwarmEngagement(scenario, num_envs=4, seed=0)
    gen = torch.Generator().manual_seed(0)
    assert_in_bounds(engine, engine.observe())
    for _ in range(engine.config.max_cycles):
        out = engine.step(random_action(engine, gen))
        assert_in_bounds(engine, out.observations)
        done = out.terminated | out.truncated
        if done.any():
            engine.reset(env_ids=done)


def test_sizes_of_both_layouts():
    extended = SwarmEngagement("paper_s1", seed=0)
    paper = SwarmEngagement("paper_s1", seed=0, overrides=["observation.layout=paper"])
    assert extended.observation_size == 63 == observation_size(extended.config)
    assert paper.observation_size == 36
    torch.testing.assert_close(
        paper.observe()["commander"], extended.observe()["commander"][:, :36]
    )


def test_paper_layout_is_own_swarm_then_other():
    engine = SwarmEngagement("paper_s1", seed=0)
    obs = engine.observe()
    commander, adversary = obs["commander"][0], obs["adversary"][0]
    torch.testing.assert_close(commander[:18], adversary[18:36])
    torch.testing.assert_close(commander[18:36], adversary[:18])
    # the controlled swarm starts west of the attackers (normalised x)
    assert commander[0] < 0 < commander[18]
    # extended: weights sum to one, alive fractions, full time left
    assert commander[36:39].sum().item() == pytest.approx(1.0, abs=1e-5)
    assert commander[42:45].tolist() == pytest.approx([1.0, 1.0, 1.0])
    # motion: own components then the other's, mirrored for the adversary
    torch.testing.assert_close(commander[45:54], adversary[54:63])
    torch.testing.assert_close(commander[54:63], adversary[45:54])


def test_motion_is_the_responsibility_weighted_velocity():
    engine = SwarmEngagement("paper_s1", seed=0, overrides=["observation.n_components=1"])
    engine.commander_state[..., 4] = 0.3  # turning
    obs = engine.observe()["commander"][0]
    state = engine.commander_state[0]
    speed = state[:, 3] / engine.config.dynamics.v_max
    expected = torch.stack(
        [
            (speed * torch.cos(state[:, 2])).mean(),
            (speed * torch.sin(state[:, 2])).mean(),
            torch.tensor(0.3 / engine.config.dynamics.omega_max),
        ]
    )
    # one component holds every unit: the motion is the swarm's mean velocity
    motion = obs[2 * 6 + 2 + 3 :][:3]
    torch.testing.assert_close(motion, expected, atol=1e-5, rtol=0)
    # attackers fly west at about 150 m/s
    assert obs[2 * 6 + 2 + 3 + 3].item() == pytest.approx(-0.5, abs=0.05)


def test_motion_ignores_dead_units():
    engine = SwarmEngagement("paper_s1", seed=0)
    before = engine.observe()["commander"][0]
    engine = SwarmEngagement("paper_s1", seed=0)
    engine.commander_alive[0, -1] = False
    engine.commander_state[0, -1, 2:] = torch.tensor([1.0, 300.0, 0.6])
    moved = engine.observe()["commander"][0]
    engine = SwarmEngagement("paper_s1", seed=0)
    engine.commander_alive[0, -1] = False
    still = engine.observe()["commander"][0]
    torch.testing.assert_close(moved, still)
    assert not torch.equal(before, still)


def test_means_are_normalised_positions():
    engine = SwarmEngagement("paper_s1", seed=0, overrides=["observation.n_components=1"])
    obs = engine.observe()["commander"][0]
    centroid = engine.commander_state[0, :, :2].mean(0) / torch.tensor([5000.0, 5000.0])
    torch.testing.assert_close(obs[:2], centroid, atol=1e-5, rtol=0)
    variance = engine.commander_state[0, :, 0].var(unbiased=False) / 5000.0**2
    assert obs[2].item() == pytest.approx(variance.item(), rel=0.05)


@pytest.mark.parametrize("alive", [0, 1, 2], ids=["none", "one", "two"])
def test_degenerate_swarms_observe_finitely(alive):
    engine = SwarmEngagement("paper_s1", num_envs=2, seed=0)
    engine.commander_alive[:, alive:] = False
    engine.adversary_state[:, :] = engine.adversary_state[:, :1]  # all attackers coincide
    assert_in_bounds(engine, engine.observe())
    out = engine.step(torch.zeros(2, engine.action_size))
    assert_in_bounds(engine, out.observations)


def test_observations_do_not_depend_on_unit_order():
    a = SwarmEngagement("paper_s2", num_envs=2, seed=3)
    b = SwarmEngagement("paper_s2", num_envs=2, seed=3)
    perm = torch.randperm(a.num_commander_units, generator=torch.Generator().manual_seed(1))
    b.commander_state = b.commander_state[:, perm].clone()
    torch.testing.assert_close(
        a.observe()["commander"], b.observe()["commander"], atol=1e-5, rtol=0
    )


def test_warm_start_keeps_consecutive_observations_consistent():
    engine = SwarmEngagement("paper_s2", num_envs=8, seed=0)
    first = engine.observe()["adversary"]
    cold_fit = engine.observer.latest["adversary"].fit
    again = engine.observe()["adversary"]  # same state: EM continues from the last fit
    warm_fit = engine.observer.latest["adversary"].fit
    # EM stopped at tol=0.01 nats; continuing may move it a little, never to a worse fit
    assert (warm_fit.mean_log_likelihood >= cold_fit.mean_log_likelihood - 1e-3).all()
    assert warm_fit.n_iter <= 10
    # the components barely move (compared up to order: near-equal mean x may swap them)
    gap = (warm_fit.means[:, :, None] - cold_fit.means[:, None, :]).norm(dim=-1)  # (B, K, K)
    assert (gap.amin(2) < 0.01).all() and (gap.amin(1) < 0.01).all()
    weights = [w[:, 36:39].sort(dim=1).values.numpy() for w in (first, again)]
    np.testing.assert_allclose(*weights, atol=0.05)


def test_sklearn_backend_gives_the_same_layout_and_close_values():
    torch_engine = SwarmEngagement("paper_s1", num_envs=3, seed=0)
    sk_engine = SwarmEngagement("paper_s1", num_envs=3, seed=0, overrides=["stats_backend=sklearn"])
    a, b = torch_engine.observe()["commander"], sk_engine.observe()["commander"]
    assert a.shape == b.shape
    # same swarm summary: the alive fractions and the overall centre of mass agree
    torch.testing.assert_close(a[:, 42:45], b[:, 42:45])
    # ... so does the weighted sum of the per-component motion (the swarm's mean velocity)
    motion_a = (a[:, 36:39, None] * a[:, 45:54].view(3, 3, 3)).sum(1)
    motion_b = (b[:, 36:39, None] * b[:, 45:54].view(3, 3, 3)).sum(1)
    torch.testing.assert_close(motion_a, motion_b, atol=1e-4, rtol=0)
    centre_a = (a[:, 36:39, None] * a[:, :18].view(3, 3, 6)[..., :2]).sum(1)
    centre_b = (b[:, 36:39, None] * b[:, :18].view(3, 3, 6)[..., :2]).sum(1)
    torch.testing.assert_close(centre_a, centre_b, atol=1e-4, rtol=0)


def test_partial_reset_refits_only_the_reset_environments():
    def stepped():
        engine = SwarmEngagement("paper_s1", num_envs=3, seed=4)
        engine.observe()
        engine.step(torch.zeros(3, engine.action_size))
        engine.reset(env_ids=[1])
        return engine

    full, partial = stepped(), stepped()
    before = partial.last_observations["commander"].clone()
    everything = full.observe()["commander"]
    some = partial.observe(env_ids=[1])["commander"]
    torch.testing.assert_close(some[1], everything[1])  # the reset env: same cold fit
    torch.testing.assert_close(some[[0, 2]], before[[0, 2]])  # the others: reused as they were
    assert_in_bounds(partial, partial.last_observations)
