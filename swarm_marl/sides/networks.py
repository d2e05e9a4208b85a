"""The actor and critic networks (plain torch modules, no TorchRL), shared by training
and by frozen opponents.

Paper network: a feature extractor (1024) then hidden layers (500-300-100), for the
actor (tanh action in [-1, 1]) and the twin critics alike.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import torch
from torch import nn

from swarm_marl.config import ScenarioConfig
from swarm_marl.core.observation_layout import (
    COMPONENT_COVARIANCE,
    COMPONENT_MEAN,
    GMM_FIELDS,
    observation_layout,
    observation_size,
)


class ObservationEncoder(nn.Module):
    """Fixed rescaling of the observation so every feature is of order one.

    Means (normalised positions in about [-0.6, 0.6]) are doubled; covariance entries
    (variances of order 1e-4) become signed square roots (a standard-deviation scale)
    times 4; weights, fractions, time and motion (already in [-1, 1]) are kept. No
    learned statistics, so nothing to fit before training and nothing to get out of date
    between curriculum stages.
    """

    def __init__(self, config: ScenarioConfig) -> None:
        super().__init__()
        size = observation_size(config)
        is_cov = torch.zeros(size, dtype=torch.bool)
        scale = torch.ones(size)
        layout = observation_layout(config)
        for part in ("own_mixture", "other_mixture"):
            fields = len(GMM_FIELDS)
            components = scale[layout[part]].view(-1, fields)  # views into the buffers
            components[:, COMPONENT_MEAN] = 2.0
            components[:, COMPONENT_COVARIANCE] = 4.0
            is_cov[layout[part]].view(-1, fields)[:, COMPONENT_COVARIANCE] = True
        self.register_buffer("is_cov", is_cov)
        self.register_buffer("scale", scale)
        self.size = size

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        signed_root = torch.sign(observation) * torch.sqrt(observation.abs() + 1e-12)
        return torch.where(self.is_cov, signed_root, observation) * self.scale


def mlp(
    sizes: Sequence[int], out: int, activation=nn.ReLU, layer_norm: bool = False
) -> nn.Sequential:
    """Linear layers through `sizes` then to `out`; each hidden layer is followed by a
    LayerNorm (if `layer_norm`) and the activation."""
    layers: list[nn.Module] = []
    for a, b in itertools.pairwise(sizes):
        layers += [nn.Linear(a, b), *([nn.LayerNorm(b)] if layer_norm else []), activation()]
    layers.append(nn.Linear(sizes[-1], out))
    return nn.Sequential(*layers)


class ActorNetwork(nn.Module):
    """Observation → feature extractor → hidden layers → tanh action in [-1, 1]."""

    def __init__(
        self,
        encoder: ObservationEncoder,
        features: int,
        hidden: Sequence[int],
        action_size: int,
    ) -> None:
        super().__init__()
        self.encoder = encoder
        self.body = mlp([encoder.size, features, *hidden], action_size)
        with torch.no_grad():  # start near the centre of the action box
            self.body[-1].weight.mul_(0.1)
            self.body[-1].bias.zero_()

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.body(self.encoder(observation)))


class CriticNetwork(nn.Module):
    """Q(observation, action): observation features, then with the action, hidden layers.

    `layer_norm` puts a LayerNorm before every ReLU (the extractor's and the hidden
    layers'), which bounds the features the Q head sees and keeps the critic's scale from
    drifting (Ball et al. 2023; Bjorck et al. 2022 on seed-to-seed variance)."""

    def __init__(
        self,
        encoder: ObservationEncoder,
        features: int,
        hidden: Sequence[int],
        action_size: int,
        layer_norm: bool = False,
    ) -> None:
        super().__init__()
        self.encoder = encoder
        norm = [nn.LayerNorm(features)] if layer_norm else []
        self.features = nn.Sequential(nn.Linear(encoder.size, features), *norm, nn.ReLU())
        self.head = mlp([features + action_size, *hidden], 1, layer_norm=layer_norm)

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        features = self.features(self.encoder(observation))
        return self.head(torch.cat([features, action], dim=-1))


__all__ = ["ActorNetwork", "CriticNetwork", "ObservationEncoder", "mlp"]
