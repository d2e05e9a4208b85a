"""Unicycle rollout of one unit through the substeps (semantics of `core.dynamics.rollout`).

Computed in float64: the closed form of `swarm_marl.core.dynamics` (chord
`v dt cos(θ + ω dt/2) sinc(ω dt/2)` per substep, speed and turn rate clipped each
substep), so it agrees with the float32 torch rollout to float32 rounding.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Packed dynamics limits: the order of `dynamics_params`.
DT, SUBSTEPS, V_MIN, V_MAX, OMEGA_MAX, U_V_MAX, U_OMEGA_MAX = range(7)


def dynamics_params(limits) -> np.ndarray:
    """float64 (7,) `[dt, substeps, v_min, v_max, omega_max, u_v_max, u_omega_max]`."""
    return np.array(
        [
            limits.dt,
            limits.substeps,
            limits.v_min,
            limits.v_max,
            limits.omega_max,
            limits.u_v_max,
            limits.u_omega_max,
        ],
        dtype=np.float64,
    )


@njit(cache=True, inline="always")
def _clip(value: float, low: float, high: float) -> float:
    return min(max(value, low), high)


@njit(cache=True, inline="always")
def wrap_angle(theta: float) -> float:
    """Wrap to [-π, π) (Python float modulo, as `torch.remainder`)."""
    return (theta + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def rollout_unit(state, control, params, xs, ys, final) -> tuple[float, float]:
    """Roll one unit's `[x, y, θ, v, ω]` through the substeps under `[u_v, u_ω]`.

    Writes substep positions into xs, ys (float64, K+1 each, index 0 the start) and
    the end state into `final` (5,). Returns (max speed, deviation bound from straight,
    uniform motion: `core.dynamics.line_deviation_bound`).
    """
    dt = params[DT]
    steps = int(params[SUBSTEPS])
    v_min, v_max, omega_max = params[V_MIN], params[V_MAX], params[OMEGA_MAX]
    u_v = _clip(float(control[0]), -params[U_V_MAX], params[U_V_MAX])
    u_w = _clip(float(control[1]), -params[U_OMEGA_MAX], params[U_OMEGA_MAX])
    x, y, theta = float(state[0]), float(state[1]), float(state[2])
    v0 = _clip(float(state[3]), v_min, v_max)
    w0 = _clip(float(state[4]), -omega_max, omega_max)
    xs[0], ys[0] = x, y
    v, w = v0, w0
    for k in range(1, steps + 1):
        v = _clip(v0 + u_v * (k * dt), v_min, v_max)
        w = _clip(w0 + u_w * (k * dt), -omega_max, omega_max)
        turn = w * dt
        half = 0.5 * turn
        sinc = math.sin(half) / half if half != 0.0 else 1.0
        chord = sinc * v * dt
        mid = theta + half
        x += math.cos(mid) * chord
        y += math.sin(mid) * chord
        theta += turn
        xs[k], ys[k] = x, y
    final[0], final[1], final[2], final[3], final[4] = x, y, wrap_angle(theta), v, w
    max_speed = max(v0, v)
    max_turn_rate = max(abs(w0), abs(w))  # ω_k is monotone in k
    half_turn = max_turn_rate * 0.5 * dt
    second_difference = (abs(u_v) + max_speed * max_turn_rate) * dt * dt + max_speed * (
        half_turn * half_turn
    ) * (dt / 6.0)
    return max_speed, second_difference * (steps * steps / 8.0)
