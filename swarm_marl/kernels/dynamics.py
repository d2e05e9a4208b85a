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


_PERIOD = 2.0 * math.pi


@njit(cache=True, inline="always")
def wrap_angle(theta: float) -> float:
    """Wrap to [-π, π) (Python float modulo, as `torch.remainder`).

    Within one period of the range (every heading a step or a steering error can
    give) without the modulo's libm call, and to the same bits: for s = θ + π in
    [2π, 4π), s - 2π is exact (Sterbenz) and equals fmod(s, 2π); in [-2π, 0) the
    modulo itself adds 2π to s.
    """
    shifted = theta + math.pi
    if 0.0 <= shifted < _PERIOD:
        return shifted - math.pi
    if _PERIOD <= shifted < 2.0 * _PERIOD:
        return (shifted - _PERIOD) - math.pi
    if -_PERIOD <= shifted < 0.0:
        return (shifted + _PERIOD) - math.pi
    return shifted % _PERIOD - math.pi


@njit(cache=True)
def rollout_unit(state, control, params, xs, ys, final) -> tuple[float, float]:
    """Roll one unit's `[x, y, θ, v, ω]` through the substeps under `[u_v, u_ω]`.

    Writes substep positions into xs, ys (float64, K+1 each, index 0 the start) and
    the end state into `final` (5,). Returns (max speed, deviation bound from straight,
    uniform motion: `core.dynamics.line_deviation_bound`). `rollout_side` for one unit.
    """
    speed, dev = np.empty(1), np.empty(1)
    rollout_side(
        state.reshape(1, 5), np.ones(1, np.bool_), control.reshape(1, 2), params,
        xs.reshape(-1, 1), ys.reshape(-1, 1), final.reshape(1, 5), speed, dev, np.empty((9, 1)),
    )  # fmt: skip
    return speed[0], dev[0]


@njit(cache=True, inline="always")
def _half_turn(half: float, small: bool) -> tuple[float, float, float]:
    """(sinc, cos, sin) of a half-turn; from their series when `small` (|half| <= 0.05)."""
    if small:  # series: exact to float64 rounding for |half| <= 0.05
        h2 = half * half
        sinc = 1.0 - h2 * (1.0 / 6.0) * (1.0 - h2 * (1.0 / 20.0) * (1.0 - h2 * (1.0 / 42.0)))
        cos_h = 1.0 - h2 * 0.5 * (1.0 - h2 * (1.0 / 12.0) * (1.0 - h2 * (1.0 / 30.0)))
        return sinc, cos_h, half * sinc
    sin_h, cos_h = math.sin(half), math.cos(half)
    return (sin_h / half if half != 0.0 else 1.0), cos_h, sin_h


@njit(cache=True, inline="always")
def _substeps(xs, ys, work, params, small) -> None:
    """Substeps 1..K of `rollout_side` for all units (its `work` rows), in place."""
    dt, steps = params[DT], int(params[SUBSTEPS])
    v_min, v_max, omega_max = params[V_MIN], params[V_MAX], params[OMEGA_MAX]
    x, y, cos_t, sin_t, theta = work[0], work[1], work[2], work[3], work[4]
    v0, w0, u_v, u_w = work[5], work[6], work[7], work[8]
    for k in range(1, steps + 1):
        elapsed = k * dt
        xk, yk = xs[k], ys[k]
        for i in range(x.shape[0]):
            v = _clip(v0[i] + u_v[i] * elapsed, v_min, v_max)
            w = _clip(w0[i] + u_w[i] * elapsed, -omega_max, omega_max)
            half = 0.5 * w * dt
            sinc, cos_h, sin_h = _half_turn(half, small)
            # mid-substep heading θ + ω dt / 2, then the end heading θ + ω dt
            cos_m = cos_t[i] * cos_h - sin_t[i] * sin_h
            sin_m = sin_t[i] * cos_h + cos_t[i] * sin_h
            chord = sinc * v * dt
            x[i] += cos_m * chord
            y[i] += sin_m * chord
            cos_t[i], sin_t[i] = cos_m * cos_h - sin_m * sin_h, sin_m * cos_h + cos_m * sin_h
            theta[i] += 2.0 * half
            xk[i], yk[i] = x[i], y[i]


@njit(cache=True, inline="always")
def _bounds(v0, v, w0, w, u_v, dt, steps) -> tuple[float, float]:
    """(max speed, deviation bound from straight uniform motion) of a rolled-out unit."""
    max_speed = max(v0, v)
    max_turn_rate = max(abs(w0), abs(w))  # ω_k is monotone in k
    half_turn = max_turn_rate * 0.5 * dt
    second_difference = (abs(u_v) + max_speed * max_turn_rate) * dt * dt + max_speed * (
        half_turn * half_turn
    ) * dt * (1.0 / 6.0)
    return max_speed, second_difference * (steps * steps * 0.125)


@njit(cache=True)
def rollout_side(state, alive, control, params, xs, ys, out, speed, dev, work) -> None:
    """Roll every alive unit of one side through the substeps (see the module docs).

    state (N, 5), control (N, 2) `[u_v, u_ω]`. Writes substep positions into xs, ys
    (float64 (K+1, N), time-major, row 0 the start) and speed, dev (N,): each unit's
    max speed and deviation bound from straight uniform motion (`core.dynamics.
    line_deviation_bound`), 0 for the dead (whose paths are meaningless). out (N, 5)
    gets every unit's end state (the dead keep theirs; `out` may be `state`). work
    (9, N) float64 is scratch. The unit loop is innermost and runs over contiguous
    arrays, so the compiler vectorises it (several units per instruction).
    """
    n = state.shape[0]
    dt = params[DT]
    steps = int(params[SUBSTEPS])
    v_min, v_max, omega_max = params[V_MIN], params[V_MAX], params[OMEGA_MAX]
    u_v_max, u_w_max = params[U_V_MAX], params[U_OMEGA_MAX]
    small = omega_max * dt * 0.5 <= _SERIES_LIMIT
    x, y, cos_t, sin_t, theta = work[0], work[1], work[2], work[3], work[4]
    v0, w0, u_v, u_w = work[5], work[6], work[7], work[8]
    for i in range(n):
        if alive[i]:
            u_v[i] = _clip(float(control[i, 0]), -u_v_max, u_v_max)
            u_w[i] = _clip(float(control[i, 1]), -u_w_max, u_w_max)
            x[i], y[i], theta[i] = float(state[i, 0]), float(state[i, 1]), float(state[i, 2])
            v0[i] = _clip(float(state[i, 3]), v_min, v_max)
            w0[i] = _clip(float(state[i, 4]), -omega_max, omega_max)
            cos_t[i], sin_t[i] = math.cos(theta[i]), math.sin(theta[i])
        else:  # rolled out too (one vector loop for all), from a harmless start
            u_v[i] = u_w[i] = x[i] = y[i] = theta[i] = w0[i] = sin_t[i] = 0.0
            v0[i] = v_min
            cos_t[i] = 1.0
        xs[0, i], ys[0, i] = x[i], y[i]
    if small:  # a constant inside each copy: the compiler vectorises the series one
        _substeps(xs, ys, work, params, True)
    else:
        _substeps(xs, ys, work, params, False)
    elapsed = steps * dt
    for i in range(n):
        if alive[i]:
            v = _clip(v0[i] + u_v[i] * elapsed, v_min, v_max)
            w = _clip(w0[i] + u_w[i] * elapsed, -omega_max, omega_max)
            out[i, 0], out[i, 1], out[i, 2] = x[i], y[i], wrap_angle(theta[i])
            out[i, 3], out[i, 4] = v, w
            speed[i], dev[i] = _bounds(v0[i], v, w0[i], w, u_v[i], dt, steps)
        else:
            speed[i], dev[i] = 0.0, 0.0
            for f in range(5):
                out[i, f] = state[i, f]
