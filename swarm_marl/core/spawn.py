"""Initial unit states drawn from a side's spawn groups."""

from __future__ import annotations

import torch

from swarm_marl.config import DynamicsConfig, MapConfig, SideConfig
from swarm_marl.core.dynamics import OMEGA, THETA, V, X, Y, wrap_angle
from swarm_marl.core.rng import BatchRandom


class SpawnDistribution:
    """Per-unit normal distribution over `[x, y, θ, v, ω]` for one side, tensors on device."""

    def __init__(
        self, side: SideConfig, limits: DynamicsConfig, area: MapConfig, device: torch.device
    ) -> None:
        self.limits = limits
        self.half_width, self.half_height = area.half_extent
        counts = torch.tensor([group.count for group in side.spawn], device=device)
        self.group_id = torch.repeat_interleave(
            torch.arange(len(side.spawn), device=device), counts
        )
        means = torch.tensor([group.mean for group in side.spawn], device=device)
        stds = torch.tensor([group.std for group in side.spawn], device=device)
        self.mean = means[self.group_id]  # (N, 5)
        self.std = stds[self.group_id]  # (N, 5)

    @property
    def num_units(self) -> int:
        return int(self.group_id.numel())

    def sample(self, rng: BatchRandom, env_ids: torch.Tensor) -> torch.Tensor:
        """(len(env_ids), N, 5) states; positions clipped to the map, θ wrapped, v and ω
        clipped to the dynamics limits."""
        noise = rng.normal((self.num_units, 5), env_ids)
        state = self.mean + self.std * noise
        state[..., X] = state[..., X].clamp(-self.half_width, self.half_width)
        state[..., Y] = state[..., Y].clamp(-self.half_height, self.half_height)
        state[..., THETA] = wrap_angle(state[..., THETA])
        state[..., V] = state[..., V].clamp(self.limits.v_min, self.limits.v_max)
        state[..., OMEGA] = state[..., OMEGA].clamp(-self.limits.omega_max, self.limits.omega_max)
        return state
