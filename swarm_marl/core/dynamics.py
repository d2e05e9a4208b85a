"""Unicycle velocity motion model (paper Eq. transition), batched, all substeps at once.

Per substep of length dt, with a control `[u_v, u_ω]` held over the decision step:

    v_k = clip(v_{k-1} + u_v dt, v_min, v_max),  ω_k = clip(ω_{k-1} + u_ω dt, ±ω_max)
    θ_k = θ_{k-1} + ω_k dt
    x_k = x_{k-1} - v_k/ω_k sin θ_{k-1} + v_k/ω_k sin(θ_{k-1} + ω_k dt)   (and y alike)

The arc is evaluated in the algebraically equal form
`Δx = v dt cos(θ + ω dt/2) · sinc(ω dt/2)`, which has no division and tends to the
straight line `v dt cos θ` as ω → 0, so tiny |ω| needs no special case.

Because the control is constant over the decision step and the clip is monotone,
`clip(v_0 + k u dt)` equals the k-times iterated clip (when v_0 is within limits), so
all substeps are computed in a handful of tensor ops over a substep axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from swarm_marl.config import DynamicsConfig

X, Y, THETA, V, OMEGA = range(5)


def clip_controls(controls: torch.Tensor, limits: DynamicsConfig) -> torch.Tensor:
    """Clip `(..., 2)` controls `[u_v, u_ω]` to the configured bounds."""
    bound = controls.new_tensor([limits.u_v_max, limits.u_omega_max])
    return torch.maximum(torch.minimum(controls, bound), -bound)


def wrap_angle(theta: torch.Tensor) -> torch.Tensor:
    """Wrap angles to [-π, π)."""
    return torch.remainder(theta + math.pi, 2 * math.pi) - math.pi


@dataclass
class Trajectory:
    """Positions through one decision step plus the final state.

    x, y: (B, N, K+1) with index 0 the start and K the end; final: (B, N, 5).
    Positions are kept per component (contiguous rows) because the engagement code
    gathers them per unit pair.
    """

    x: torch.Tensor
    y: torch.Tensor
    final: torch.Tensor
    max_speed: torch.Tensor  # (B, N) fastest speed reached during the step
    dt: float  # substep length (s)
    deviation: torch.Tensor  # (B, N) bound on the distance from straight, uniform motion


_SERIES_LIMIT = 0.05  # |half turn| below which sinc's 3-term series is exact in float32


def half_turn_sinc(turn: torch.Tensor, max_turn: float) -> torch.Tensor:
    """sin(turn/2) / (turn/2), for |turn| <= max_turn.

    Small turns (the paper's |ω dt| <= π/50) use 1 - h²/6 + h⁴/120 with h = turn/2:
    the first omitted term is below 2e-12, and it costs a third of `torch.sinc`.
    """
    if max_turn * 0.5 > _SERIES_LIMIT:
        return torch.sinc(turn * (0.5 / math.pi))
    h2 = (turn * 0.5).square_()
    return (1.0 - h2 / 20.0).mul_(h2).mul_(-1.0 / 6.0).add_(1.0)


def rollout(state: torch.Tensor, controls: torch.Tensor, limits: DynamicsConfig) -> Trajectory:
    """Roll `(B, N, 5)` states through `limits.substeps` substeps under `(B, N, 2)` controls."""
    dt, steps = limits.dt, limits.substeps
    u = clip_controls(controls, limits)
    k = torch.arange(1, steps + 1, device=state.device, dtype=state.dtype) * dt  # (K,)
    v0 = state[..., V].clamp(limits.v_min, limits.v_max)
    w0 = state[..., OMEGA].clamp(-limits.omega_max, limits.omega_max)
    v = torch.addcmul(v0[..., None], u[..., 0, None], k).clamp_(limits.v_min, limits.v_max)
    w = torch.addcmul(w0[..., None], u[..., 1, None], k).clamp_(-limits.omega_max, limits.omega_max)
    turn = w * dt  # (B, N, K) heading change within each substep
    theta_end = torch.cumsum(turn, dim=-1).add_(state[..., THETA, None])
    mid = theta_end - 0.5 * turn
    chord = half_turn_sinc(turn, limits.omega_max * dt).mul_(v).mul_(dt)
    x = torch.cat([state[..., X, None], torch.cos(mid).mul_(chord)], dim=-1).cumsum_(dim=-1)
    y = torch.cat([state[..., Y, None], torch.sin(mid).mul_(chord)], dim=-1).cumsum_(dim=-1)
    final = torch.stack(
        [x[..., -1], y[..., -1], wrap_angle(theta_end[..., -1]), v[..., -1], w[..., -1]], dim=-1
    )
    max_speed = torch.maximum(v0, v[..., -1])
    max_turn_rate = torch.maximum(w0.abs(), w[..., -1].abs())  # ω_k is monotone in k
    deviation = line_deviation_bound(u[..., 0].abs(), max_speed, max_turn_rate, dt, steps)
    return Trajectory(x=x, y=y, final=final, max_speed=max_speed, dt=dt, deviation=deviation)


def line_deviation_bound(
    accel: torch.Tensor, speed: torch.Tensor, turn_rate: torch.Tensor, dt: float, steps: int
) -> torch.Tensor:
    """Bound on how far substep positions stray from straight, uniform start→end motion.

    With chords c_k (substep displacements), f_k = p_k - lerp_k has f_0 = f_K = 0 and
    second differences c_{k+1} - c_k, whose norm is at most
    D = dt² (|u_v| + v ω) + dt v (ω dt / 2)² / 6 (speed change, heading change, and the
    change of sinc in the chord length), with v, ω the unit's largest speed and turn rate.
    The discrete maximum principle then gives |f_k| <= D k (K - k) / 2 <= D K² / 8;
    points on the chords between substeps are convex combinations, so they obey it too.
    """
    half_turn = turn_rate * (0.5 * dt)
    second_difference = (accel + speed * turn_rate) * dt**2 + speed * half_turn.square() * (
        dt / 6.0
    )
    return second_difference * (steps * steps / 8.0)
