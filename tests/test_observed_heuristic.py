"""The heuristic held to the commander's observation: what it reads, and its ablations."""

import pytest
import torch

from swarm_marl import SwarmEngagement
from swarm_marl.sides.baselines import HeuristicCommander
from swarm_marl.sides.observed_heuristic import (
    EXACT_FIELDS,
    ObservedHeuristicCommander,
    read_observation,
    weighted_kmeans,
)


def test_weighted_kmeans_splits_two_clumps_and_ignores_empty_points():
    points = torch.tensor([[[0.0, 0.0], [1.0, 0.0], [10.0, 0.0], [50.0, 50.0]]])
    weights = torch.tensor([[0.25, 0.25, 0.5, 0.0]])
    labels, centroids = weighted_kmeans(points, weights, torch.tensor([2]))
    assert labels[0, 0] == labels[0, 1] != labels[0, 2]
    used = sorted(centroids[0, :2, 0].tolist())
    assert used == pytest.approx([0.5, 10.0])
    labels, centroids = weighted_kmeans(points, weights, torch.tensor([1]))
    assert (labels[0, :3] == 0).all()
    assert centroids[0, 0].tolist() == pytest.approx([5.25, 0.0])  # weighted mean


def test_it_reads_only_the_observation():
    """Two engines whose observations match but whose units differ act alike."""
    one = SwarmEngagement("paper_s1", num_envs=3, seed=0)
    two = SwarmEngagement("paper_s1", num_envs=3, seed=0)
    one.observe(), two.observe()
    two.sides["commander"].state[..., :2] += 500.0  # the engine moved, the observation not
    commander = ObservedHeuristicCommander()
    assert torch.equal(commander(one), commander(two))
    assert not torch.equal(HeuristicCommander(chase_stragglers=False)(one), commander(one))


def test_with_every_field_exact_it_acts_as_the_mixture_only_heuristic():
    engine = SwarmEngagement("paper_s1", num_envs=4, seed=3, adversary="scripted:spread")
    engine.observe()
    observed = ObservedHeuristicCommander(exact=EXACT_FIELDS)
    reference = HeuristicCommander(chase_stragglers=False)
    for _ in range(6):
        action = observed(engine)
        torch.testing.assert_close(action, reference(engine), rtol=1e-5, atol=1e-5)
        engine.step(action)


def test_its_estimates_are_the_observed_groups_moments():
    engine = SwarmEngagement("paper_s1", num_envs=2, seed=1)
    observation = engine.observe()["commander"]
    seen = read_observation(observation, engine.config)
    fit = engine.latest_fit("commander")
    scale = torch.tensor([engine.config.map.width, engine.config.map.height])
    torch.testing.assert_close(seen["own_means"], (fit.means * scale).float())
    torch.testing.assert_close(seen["own_weights"], fit.weights.float())
    assert seen["own_velocity"].norm(dim=-1).max() <= engine.config.dynamics.v_max + 1e-3


def test_bad_settings_name_the_field():
    with pytest.raises(ValueError, match=r"exact: unknown field\(s\) \['speeed'\]; allowed"):
        ObservedHeuristicCommander(exact=["speeed"])
    engine = SwarmEngagement("paper_s1", num_envs=1, seed=0, overrides=["observation.layout=paper"])
    with pytest.raises(ValueError, match=r"observation\.layout: .* allowed: extended"):
        ObservedHeuristicCommander()(engine)
