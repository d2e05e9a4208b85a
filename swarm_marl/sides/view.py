"""What a driver or a policy sees of the engine: the `DriverView` protocol."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Protocol

import torch

from swarm_marl.adversaries import EngagementView
from swarm_marl.config import ScenarioConfig
from swarm_marl.core.sides import Side

if TYPE_CHECKING:  # the engine's decoded-action type only annotates here
    from swarm_marl.engine.control import DecodedAction


class DriverView(Protocol):
    """What a driver sees of the engine (`SwarmEngagement` is one)."""

    config: ScenarioConfig
    num_envs: int
    device: torch.device
    action_size: int
    sides: Mapping[str, Side]
    last_observations: Mapping[str, torch.Tensor]

    def observe(self) -> dict[str, torch.Tensor]: ...
    def adversary_view(self) -> EngagementView: ...
    def decode(self, side: str, action: torch.Tensor) -> DecodedAction: ...


__all__ = ["DriverView"]
