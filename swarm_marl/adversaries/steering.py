"""Steering helpers shared by scripted strategies (and heuristic commanders)."""

from __future__ import annotations

import torch

from swarm_marl.config import DynamicsConfig
from swarm_marl.core.dynamics import OMEGA, THETA, V, wrap_angle


def heading_towards(positions: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """Heading (..., ) from (..., 2) positions to (..., 2) targets (broadcasting)."""
    return heading_of(targets - positions)


def heading_of(vectors: torch.Tensor) -> torch.Tensor:
    """Heading of (..., 2) direction vectors."""
    return torch.atan2(vectors[..., 1], vectors[..., 0])


def unit_vectors(vectors: torch.Tensor) -> torch.Tensor:
    """(..., 2) vectors scaled to unit length (zero vectors stay zero)."""
    return vectors / vectors.norm(dim=-1, keepdim=True).clamp_min(1e-9)


def steer(
    state: torch.Tensor,
    heading: torch.Tensor,
    speed: torch.Tensor | float,
    limits: DynamicsConfig,
    turn_gain: float = 1.0,
) -> torch.Tensor:
    """Controls that bring units toward a desired heading and speed within one decision step.

    state (B, N, 5); heading (B, N); speed scalar or (B, N). The turn rate aimed for is
    `turn_gain · heading error` (clipped to ω_max); the accelerations reach the aimed
    speed and turn rate at the end of the decision step where the bounds allow.
    Returns (B, N, 2) `[u_v, u_ω]` within the control bounds.
    """
    horizon = limits.decision_dt
    error = wrap_angle(heading - state[..., THETA])
    omega_target = (turn_gain * error).clamp(-limits.omega_max, limits.omega_max)
    u_omega = ((omega_target - state[..., OMEGA]) / horizon).clamp(
        -limits.u_omega_max, limits.u_omega_max
    )
    speed_target = torch.as_tensor(speed, dtype=state.dtype, device=state.device)
    speed_target = speed_target.clamp(limits.v_min, limits.v_max)
    u_v = ((speed_target - state[..., V]) / horizon).clamp(-limits.u_v_max, limits.u_v_max)
    return torch.stack([u_v, u_omega], dim=-1)
