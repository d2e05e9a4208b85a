"""Both sides' observation vectors of one environment in one call (`observation.py`).

Per environment and side: normalise positions, fit the mixture (cold: seeded
k-means++ then EM; warm: one M-step from the previous responsibilities then EM; or
keep the previous fit), the responsibility-weighted motion per component, and the
vector in `observation.py`'s layout, clipped to `observation_bounds`.

Randomness: a cold fit draws its k-means++ seeds at the stats stream's counter
(commander) and counter + 1 (adversary), as the torch observer's two calls do; the
caller advances cold environments' counters by `COLD_DRAWS`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from swarm_marl.kernels.parallel import batch_driver
from swarm_marl.kernels.stats import START_COLD, START_RESPONSIBILITIES, fit_gmm_env

KEEP, COLD, WARM = 0, 1, 2
"""Per-environment fit modes: keep the previous fit, cold start, warm start."""
COLD_DRAWS = 2  # counter steps of a cold environment: one k-means++ per side
# Packed observation settings: the order of `observation_params`.
SCALE_X, SCALE_Y, V_MAX, OMEGA_MAX, TOL, MAX_ITER, WARM_MAX_ITER, REG_COVAR, EXTENDED = range(9)


def observation_params(config, reg_covar: float) -> np.ndarray:
    """float64 (9,) settings of `config` (`reg_covar` in normalised units)."""
    obs = config.observation
    return np.array(
        [
            config.map.width,
            config.map.height,
            config.dynamics.v_max,
            config.dynamics.omega_max,
            obs.tol,
            obs.max_iter,
            obs.warm_max_iter,
            reg_covar,
            float(obs.layout == "extended"),
        ],
        dtype=np.float64,
    )


@njit(cache=True)
def _fit_side(
    state, alive, mode, prev_resp, key, counter, params, weights, means, cov, resp, motion
):
    """Fit one side and fill its motion; returns (mean_ll, converged, alive). KEEP: the
    caller copied in the previous fit and motion (the state has not changed), so only
    the alive count is new."""
    n = state.shape[0]
    if mode == KEEP:
        count = 0
        for i in range(n):
            if alive[i]:
                count += 1
        return 0.0, True, count
    scale_x, scale_y = np.float32(params[SCALE_X]), np.float32(params[SCALE_Y])
    points = np.empty((n, 2), np.float32)
    count = 0
    for i in range(n):
        points[i, 0] = state[i, 0] / scale_x
        points[i, 1] = state[i, 1] / scale_y
        if alive[i]:
            count += 1
    start = START_COLD if mode == COLD else START_RESPONSIBILITIES
    max_iter = int(params[MAX_ITER] if mode == COLD else params[WARM_MAX_ITER])
    _, mean_ll, converged = fit_gmm_env(
        points, alive, params[TOL], max_iter, params[REG_COVAR], start, prev_resp,
        np.empty((0, 6)), key, counter, weights, means, cov, resp,
    )  # fmt: skip
    k = weights.shape[0]
    v_max, omega_max = np.float32(params[V_MAX]), params[OMEGA_MAX]
    unit = np.zeros((n, 3))  # [v cos θ / v_max, v sin θ / v_max, ω / ω_max] per unit
    for i in range(n):
        if alive[i]:
            speed = float(state[i, 3] / v_max)
            unit[i, 0] = speed * math.cos(state[i, 2])
            unit[i, 1] = speed * math.sin(state[i, 2])
            unit[i, 2] = state[i, 4] / omega_max
    for j in range(k):
        mass = vx = vy = w = 0.0
        for i in range(n):
            r = resp[i, j]
            if r != 0.0:
                mass += r
                vx += r * unit[i, 0]
                vy += r * unit[i, 1]
                w += r * unit[i, 2]
        if mass > 0.0:
            motion[j, 0], motion[j, 1], motion[j, 2] = vx / mass, vy / mass, w / mass
        else:
            motion[j, 0] = motion[j, 1] = motion[j, 2] = 0.0
    return mean_ll, converged, count


@njit(cache=True, inline="always")
def _put(out, i, value, low, high):
    v = np.float32(value)
    if v != v:  # NaN: defensive, the fit is finite by design
        v = np.float32(0.0)
    out[i] = min(max(v, low[i]), high[i])
    return i + 1


@njit(cache=True)
def _vector(own, other, time_left, extended, low, high, out):
    """One side's vector from (weights, means, cov, alive fraction, motion) pairs."""
    i = 0
    for weights, means, cov, _, _ in (own, other):
        for j in range(weights.shape[0]):
            i = _put(out, i, means[j, 0], low, high)
            i = _put(out, i, means[j, 1], low, high)
            for a in range(2):
                for b in range(2):
                    i = _put(out, i, cov[j, a, b], low, high)
    if extended:
        for weights, _, _, _, _ in (own, other):
            for j in range(weights.shape[0]):
                i = _put(out, i, weights[j], low, high)
        i = _put(out, i, own[3], low, high)
        i = _put(out, i, other[3], low, high)
        i = _put(out, i, time_left, low, high)
        for _, _, _, _, motion in (own, other):
            for j in range(motion.shape[0]):
                for f in range(3):
                    i = _put(out, i, motion[j, f], low, high)


@njit(cache=True)
def _observe_env(
    b,
    c_state,
    c_alive,
    a_state,
    a_alive,
    modes,
    c_prev,
    a_prev,
    keys,
    counters,
    time_left,
    params,
    low,
    high,
    fits_c,
    fits_a,
    obs_c,
    obs_a,
    ll,
    converged,
    fractions_out,
):
    mode = modes[b]
    sides = ((c_state, c_alive, c_prev, fits_c, 0), (a_state, a_alive, a_prev, fits_a, 1))
    fractions = fractions_out[b]
    for state, alive, prev, fits, s in sides:
        weights, means, cov, resp, motion = fits
        mean_ll, done, count = _fit_side(
            state[b], alive[b], mode, prev[b], keys[b], counters[b] + s, params,
            weights[b], means[b], cov[b], resp[b], motion[b],
        )  # fmt: skip
        if mode != KEEP:
            ll[b, s], converged[b, s] = mean_ll, done
        fractions[s] = np.float32(count) / np.float32(state.shape[1])
    own = (fits_c[0][b], fits_c[1][b], fits_c[2][b], fractions[0], fits_c[4][b])
    other = (fits_a[0][b], fits_a[1][b], fits_a[2][b], fractions[1], fits_a[4][b])
    extended = params[EXTENDED] > 0.5
    _vector(own, other, time_left[b], extended, low, high, obs_c[b])
    _vector(other, own, time_left[b], extended, low, high, obs_a[b])


@batch_driver(cache=True)
def _observe_batch(
    c_state,
    c_alive,
    a_state,
    a_alive,
    modes,
    c_prev,
    a_prev,
    keys,
    counters,
    time_left,
    params,
    low,
    high,
    fits_c,
    fits_a,
    obs_c,
    obs_a,
    ll,
    converged,
    fractions,
):
    for b in prange(c_state.shape[0]):
        _observe_env(
            b, c_state, c_alive, a_state, a_alive, modes, c_prev, a_prev, keys, counters,
            time_left, params, low, high, fits_c, fits_a, obs_c, obs_a, ll, converged, fractions,
        )  # fmt: skip


def observe(*args, parallel: bool) -> None:
    """Run `_observe_env` over the batch (arguments in its order; see `NumbaObserver`)."""
    _observe_batch(*args, parallel=parallel)
