"""Reference controllers at the per-unit control level (no learning).

These steer every controlled unit directly; they are what the engine benchmark and
`swarm-marl play` drive the controlled swarm with until a commander policy is used.
"""

from __future__ import annotations

import torch

from swarm_marl.adversaries import heading_towards, steer
from swarm_marl.engine import SwarmEngagement


def pursuit_controls(engine: SwarmEngagement, speed: float | None = None) -> torch.Tensor:
    """(B, Nc, 2) controls steering each controlled unit at its nearest alive adversary.

    Units with no adversary left hold their heading. `speed` defaults to v_max.
    """
    limits = engine.config.dynamics
    own, other = engine.commander_state[..., :2], engine.adversary_state[..., :2]
    distance = torch.cdist(own, other).masked_fill_(~engine.adversary_alive[:, None, :], torch.inf)
    nearest = distance.argmin(dim=-1)  # (B, Nc)
    target = torch.gather(other, 1, nearest[..., None].expand(-1, -1, 2))
    heading = heading_towards(own, target)
    none_left = ~engine.adversary_alive.any(dim=1, keepdim=True)
    heading = torch.where(none_left, engine.commander_state[..., 2], heading)
    return steer(engine.commander_state, heading, limits.v_max if speed is None else speed, limits)


def idle_controls(engine: SwarmEngagement) -> torch.Tensor:
    """(B, Nc, 2) zero controls: units keep their speed and turn rate."""
    return engine.zero_controls("commander")


PER_UNIT_CONTROLLERS = {"pursuit": pursuit_controls, "idle": idle_controls}
