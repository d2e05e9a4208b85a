"""What a driver, a policy or a reference commander sees of the engine: the
`DriverView` and `CommanderView` protocols."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Protocol

import torch

from swarm_marl.adversaries import EngagementView
from swarm_marl.config import ScenarioConfig
from swarm_marl.core.sides import Side
from swarm_marl.stats import GaussianMixtureFit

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


class CommanderView(DriverView, Protocol):
    """What the reference commanders (`baselines`) read of the engine besides a driver's
    view: the latest mixture fits, the decoder's k-means warm start, zero controls."""

    def latest_fit(self, side: str) -> GaussianMixtureFit | None: ...
    def group_warm_start(
        self, side: str, k: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor | None]: ...
    def zero_controls(self, side: str = "commander") -> torch.Tensor: ...


__all__ = ["CommanderView", "DriverView"]
