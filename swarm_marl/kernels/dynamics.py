"""Unicycle rollout of one unit through the substeps (semantics of `core.dynamics.rollout`).

Computed in float64: the closed form of `swarm_marl.core.dynamics` (chord
`v dt cos(θ + ω dt/2) sinc(ω dt/2)` per substep, speed and turn rate clipped each
substep), so it agrees with the float32 torch rollout to float32 rounding. The heading's
cosine and sine are rotated by each half-turn (angle addition) rather than recomputed,
and for the small half-turns of the paper's limits (|ω dt/2| <= 0.05) sin, cos and sinc
come from their Taylor series (first omitted terms below 1e-16): one cos and one sin
per unit and step instead of three transcendentals per substep.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_SERIES_LIMIT = 0.05  # |ω dt / 2| up to which sin, cos and sinc come from their series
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
    small = omega_max * dt * 0.5 <= _SERIES_LIMIT
    cos_t, sin_t = math.cos(theta), math.sin(theta)  # heading, rotated substep by substep
    for k in range(1, steps + 1):
        v = _clip(v0 + u_v * (k * dt), v_min, v_max)
        w = _clip(w0 + u_w * (k * dt), -omega_max, omega_max)
        half = 0.5 * w * dt
        if small:  # series: exact to float64 rounding for |half| <= 0.05
            h2 = half * half
            sinc = 1.0 - h2 * (1.0 / 6.0) * (1.0 - h2 * (1.0 / 20.0) * (1.0 - h2 * (1.0 / 42.0)))
            cos_h = 1.0 - h2 * 0.5 * (1.0 - h2 * (1.0 / 12.0) * (1.0 - h2 * (1.0 / 30.0)))
            sin_h = half * sinc
        else:
            sin_h, cos_h = math.sin(half), math.cos(half)
            sinc = sin_h / half if half != 0.0 else 1.0
        # mid-substep heading θ + ω dt / 2, then the end heading θ + ω dt
        cos_m = cos_t * cos_h - sin_t * sin_h
        sin_m = sin_t * cos_h + cos_t * sin_h
        chord = sinc * v * dt
        x += cos_m * chord
        y += sin_m * chord
        cos_t, sin_t = cos_m * cos_h - sin_m * sin_h, sin_m * cos_h + cos_m * sin_h
        theta += 2.0 * half
        xs[k], ys[k] = x, y
    final[0], final[1], final[2], final[3], final[4] = x, y, wrap_angle(theta), v, w
    max_speed = max(v0, v)
    max_turn_rate = max(abs(w0), abs(w))  # ω_k is monotone in k
    half_turn = max_turn_rate * 0.5 * dt
    second_difference = (abs(u_v) + max_speed * max_turn_rate) * dt * dt + max_speed * (
        half_turn * half_turn
    ) * dt * (1.0 / 6.0)
    return max_speed, second_difference * (steps * steps * 0.125)
