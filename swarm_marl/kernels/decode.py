"""One side's high-level action → per-unit controls, per environment (`control.py`).

Per environment: the group count from a[0], per-slot control means and standard
deviations, k-means on the units' features (warm from the previous decode's groups
when the group count is unchanged, else seeded k-means++), slots by centroid x, and
one normal draw per unit and control.

Randomness, as the torch controller: a cold k-means draws its seeds at the side's
counter and the unit noise comes from the next counter; a warm one draws only the
noise, at the counter. The caller advances counters by 1 + cold.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from swarm_marl.kernels.parallel import batch_driver
from swarm_marl.kernels.rng import normal_fill
from swarm_marl.kernels.stats import kmeans_env

VELOCITY_WEIGHT = np.float32(0.1)  # as control.VELOCITY_WEIGHT
# Packed decoding settings: the order of `decode_params`.
GROUPS, U_V, U_OMEGA, VAR_V, VAR_OMEGA, SCALE_X, SCALE_Y, V_MAX, TOL, MAX_ITER, VELOCITY = range(11)


def decode_params(config) -> np.ndarray:
    """float64 (11,) settings of `config` for `decode`."""
    limits, action = config.dynamics, config.action
    return np.array(
        [
            action.max_groups,
            limits.u_v_max,
            limits.u_omega_max,
            np.float32(action.std_max[0]) ** 2,
            np.float32(action.std_max[1]) ** 2,
            config.map.width,
            config.map.height,
            limits.v_max,
            action.tol,
            action.max_iter,
            float(action.group_features != "positions"),
        ],
        dtype=np.float64,
    )


@njit(cache=True)
def _features(state, params, out):
    """(N, D) k-means features: normalised positions (plus scaled velocity vectors)."""
    scale_x, scale_y = np.float32(params[SCALE_X]), np.float32(params[SCALE_Y])
    v_max = np.float32(params[V_MAX])
    for i in range(state.shape[0]):
        out[i, 0] = state[i, 0] / scale_x
        out[i, 1] = state[i, 1] / scale_y
        if out.shape[1] == 4:
            speed = state[i, 3] / v_max
            out[i, 2] = np.float32(np.cos(state[i, 2])) * speed * VELOCITY_WEIGHT
            out[i, 3] = np.float32(np.sin(state[i, 2])) * speed * VELOCITY_WEIGHT


@njit(cache=True)
def _decode_env(
    action,
    state,
    alive,
    memory,
    labels_memory,
    count_memory,
    key,
    counter,
    params,
    controls,
    slots,
    means,
    stds,
    cold,
):
    """Decode one environment in place; returns (group count formed, requested)."""
    n, groups = state.shape[0], int(params[GROUPS])
    requested = int(np.floor((action[0] + np.float32(1.0)) * np.float32(0.5) * np.float32(groups)))
    requested = min(max(requested + 1, 1), groups)
    alive_count = 0
    for i in range(n):
        if alive[i]:
            alive_count += 1
    k = min(requested, max(alive_count, 1))
    bound = (np.float32(params[U_V]), np.float32(params[U_OMEGA]))
    variance = (np.float32(params[VAR_V]), np.float32(params[VAR_OMEGA]))
    for g in range(groups):
        for d in range(2):
            means[g, d] = action[1 + 4 * g + d] * bound[d]
            spread = (action[3 + 4 * g + d] + np.float32(1.0)) * np.float32(0.5) * variance[d]
            stds[g, d] = np.sqrt(spread)

    dim = memory.shape[1]
    features = np.empty((n, dim), np.float32)
    _features(state, params, features)
    warm = count_memory[0] == k
    init = np.zeros((groups, dim), np.float32)
    if warm:  # each previous group starts at its alive units' current centroid
        sizes = np.zeros(groups, np.float32)
        sums = np.zeros((groups, dim), np.float32)
        for i in range(n):
            if alive[i]:
                sizes[labels_memory[i]] += 1.0
                for d in range(dim):
                    sums[labels_memory[i], d] += features[i, d]
        for j in range(k):
            for d in range(dim):
                init[j, d] = sums[j, d] / sizes[j] if sizes[j] > 0 else memory[j, d]
    labels = np.empty(n, np.int64)
    centroids = np.empty((groups, dim), np.float32)
    kmeans_env(features, k, alive, init, warm, key, counter, params[TOL], int(params[MAX_ITER]),
               labels, centroids)  # fmt: skip
    cold[0] = not warm
    memory[:, :] = centroids
    labels_memory[:] = labels
    count_memory[0] = k
    # Slot of a cluster = rank of its centroid x among the k clusters (stable).
    rank = np.empty(k, np.int64)
    for j in range(k):
        r = 0
        for m in range(k):
            if centroids[m, 0] < centroids[j, 0] or (centroids[m, 0] == centroids[j, 0] and m < j):
                r += 1
        rank[j] = r
    noise = np.empty(2 * n, np.float32)
    normal_fill(key, counter + (0 if warm else 1), noise)
    for i in range(n):
        if alive[i]:
            slot = rank[labels[i]]
            slots[i] = slot
            for d in range(2):
                controls[i, d] = means[slot, d] + stds[slot, d] * noise[2 * i + d]
        else:
            slots[i] = -1
            controls[i, 0] = controls[i, 1] = 0.0
    return (k if alive_count > 0 else 0), requested


@batch_driver(cache=True)
def _decode_batch(
    action,
    state,
    alive,
    memory,
    labels_memory,
    count_memory,
    keys,
    counters,
    params,
    controls,
    slots,
    means,
    stds,
    cold,
    formed,
    requested,
):
    for b in prange(state.shape[0]):
        formed[b], requested[b] = _decode_env(
            action[b], state[b], alive[b], memory[b], labels_memory[b], count_memory[b:b + 1],
            keys[b], counters[b], params, controls[b], slots[b], means[b], stds[b], cold[b:b + 1],
        )  # fmt: skip


def decode(*args, parallel: bool) -> None:
    """Run `_decode_env` over the batch (arguments in `_decode_batch`'s order)."""
    _decode_batch(*args, parallel=parallel)
