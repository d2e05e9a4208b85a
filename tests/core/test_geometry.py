"""Shared geometry helpers against plain loops."""

import math

import numpy as np
import torch

from swarm_marl.core.dynamics import THETA, X, Y
from swarm_marl.core.geometry import POSITION, heading_vectors, masked_centroid
from swarm_marl.stats.clustering import masked_centre


def test_masked_centroid_is_the_mean_of_the_alive_points():
    gen = torch.Generator().manual_seed(0)
    points = torch.randn(4, 7, 3, generator=gen)
    alive = torch.rand(4, 7, generator=gen) < 0.5
    alive[0] = True
    alive[1] = False  # none alive: the origin
    alive[2] = False
    alive[2, 3] = True
    got = masked_centroid(points, alive)
    assert got.shape == (4, 3)
    for env in range(4):
        chosen = points[env].numpy()[alive[env].numpy()]
        expected = chosen.mean(0) if len(chosen) else np.zeros(3, np.float32)
        np.testing.assert_allclose(got[env].numpy(), expected, rtol=1e-6, atol=1e-7)
    assert torch.equal(masked_centre(points, alive), got[:, None])  # one implementation


def test_masked_centroid_ignores_what_dead_points_hold():
    points = torch.tensor([[[1.0, 2.0], [1e30, -1e30], [3.0, 4.0]]])
    alive = torch.tensor([[True, False, True]])
    assert masked_centroid(points, alive).tolist() == [[2.0, 3.0]]


def test_heading_vectors_are_cos_and_sin():
    theta = torch.tensor([[0.0, math.pi / 2], [-math.pi, 1.0]])
    vectors = heading_vectors(theta)
    assert vectors.shape == (2, 2, 2)
    assert torch.equal(vectors[..., 0], torch.cos(theta))
    assert torch.equal(vectors[..., 1], torch.sin(theta))
    torch.testing.assert_close(vectors.norm(dim=-1), torch.ones(2, 2))


def test_position_fields():
    state = torch.arange(10.0).view(2, 5)  # rows [x, y, θ, v, ω]
    assert torch.equal(state[..., POSITION], state[..., [X, Y]])
    assert state[0, THETA] == 2.0
