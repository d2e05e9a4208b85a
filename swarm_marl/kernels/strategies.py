"""Kernels of the built-in `direct` and `spread` attackers (`adversaries.strategies`).

Used by those strategies when the engine runs the numba backend: at B = 1 their ~30
torch ops cost more than the whole simulated step. Same rules as the torch code
(`steering.steer`, `Spread.controls`), computed in float64.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from swarm_marl.kernels.dynamics import wrap_angle
from swarm_marl.kernels.parallel import batch_driver

# Packed steering settings: the order of `steering_params`.
HORIZON, V_MIN, V_MAX, OMEGA_MAX, U_V_MAX, U_OMEGA_MAX = range(6)
DIRECT, SPREAD = 0, 1
"""Kinds of the built-in strategies with a kernel (`adversaries.strategies.strategy_kernel`)."""


def steering_params(limits) -> np.ndarray:
    """float64 (6,) dynamics numbers `steer` needs."""
    return np.array(
        [
            limits.decision_dt,
            limits.v_min,
            limits.v_max,
            limits.omega_max,
            limits.u_v_max,
            limits.u_omega_max,
        ],
        dtype=np.float64,
    )


@njit(cache=True, inline="always")
def _steer(unit, heading, speed, gain, limits, out) -> None:
    """`steering.steer` for one unit: controls towards `heading` at `speed`."""
    horizon, omega_max = limits[HORIZON], limits[OMEGA_MAX]
    error = wrap_angle(heading - unit[2])
    omega_target = min(max(gain * error, -omega_max), omega_max)
    u_omega = (omega_target - unit[4]) / horizon
    out[1] = min(max(u_omega, -limits[U_OMEGA_MAX]), limits[U_OMEGA_MAX])
    target = min(max(speed, limits[V_MIN]), limits[V_MAX])
    out[0] = min(max((target - unit[3]) / horizon, -limits[U_V_MAX]), limits[U_V_MAX])


@njit(cache=True)
def _direct_env(own, asset, speed, gain, limits, out) -> None:
    for i in range(own.shape[0]):
        heading = math.atan2(asset[1] - own[i, 1], asset[0] - own[i, 0])
        _steer(own[i], heading, speed, gain, limits, out[i])


@njit(cache=True)
def _spread_env(own, alive, asset, speed, gain, front, converge, limits, out) -> None:
    n = own.shape[0]
    count, cx, cy = 0, 0.0, 0.0
    for i in range(n):
        if alive[i]:
            count += 1
            cx += own[i, 0]
            cy += own[i, 1]
    cx, cy = cx / max(count, 1), cy / max(count, 1)
    ax, ay = asset[0] - cx, asset[1] - cy
    norm = max(math.sqrt(ax * ax + ay * ay), 1e-9)
    ax, ay = ax / norm, ay / norm
    lx, ly = -ay, ax  # lateral axis
    lateral = np.empty(n)
    for i in range(n):
        lateral[i] = (own[i, 0] - cx) * lx + (own[i, 1] - cy) * ly if alive[i] else np.inf
    rank = np.empty(n)
    rank[np.argsort(lateral, kind="mergesort")] = np.arange(n)
    spacing = max(count, 2) - 1
    for i in range(n):
        slot = min(max(rank[i] / spacing - 0.5, -0.5), 0.5) * front
        tx, ty = asset[0] + slot * lx, asset[1] + slot * ly
        dx, dy = asset[0] - own[i, 0], asset[1] - own[i, 1]
        if math.sqrt(dx * dx + dy * dy) < converge:
            tx, ty = asset[0], asset[1]
        heading = math.atan2(ty - own[i, 1], tx - own[i, 0])
        _steer(own[i], heading, speed, gain, limits, out[i])


@batch_driver(cache=True)
def _direct_batch(own, asset, speed, gain, limits, out) -> None:
    for b in prange(own.shape[0]):
        _direct_env(own[b], asset, speed, gain, limits, out[b])


@batch_driver(cache=True)
def _spread_batch(own, alive, asset, speed, gain, front, converge, limits, out) -> None:
    for b in prange(own.shape[0]):
        _spread_env(own[b], alive[b], asset, speed, gain, front, converge, limits, out[b])


def direct(own, asset, speed, gain, limits, parallel: bool) -> np.ndarray:
    """(B, Na, 2) float32 controls of the `direct` strategy."""
    out = np.empty((*own.shape[:2], 2), np.float32)
    _direct_batch(own, asset, speed, gain, limits, out, parallel=parallel)
    return out


def spread(own, alive, asset, speed, gain, front, converge, limits, parallel: bool) -> np.ndarray:
    """(B, Na, 2) float32 controls of the `spread` strategy."""
    out = np.empty((*own.shape[:2], 2), np.float32)
    _spread_batch(own, alive, asset, speed, gain, front, converge, limits, out, parallel=parallel)
    return out
