"""One decision step of the simulation per environment: rollout, contacts, kills, leaks.

Same semantics as `swarm_marl.core.engagement` and the torch backend's `simulate`
(read their docstrings for the rules); what differs is how contacts are found. Per
environment, each unit's whole step lies in a disc (centre: midpoint of its start and
end; radius: half its longest possible path). Adversaries whose disc misses the box
around all commander discs are left out first (early in an episode, all of them); the
commander discs are sorted by x, and each remaining adversary disc is swept against
the commanders whose x lies within reach, so the cost grows with N log N plus the pairs
that really pass close, not with Na·Nc. Pairs whose
discs overlap go through the same conservative straight-line test as the torch code
and then the exact closest approach on each substep chord, which alone decides a
contact. Contacts are then ordered by (substep, adversary, commander), as in torch,
and resolved substep by substep with draws addressed by (environment, pair, substep)
from the same counter-based streams, so a contact gets the same kill and lethality
draw in both backends.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from swarm_marl.kernels.dynamics import DT, SUBSTEPS, rollout_side
from swarm_marl.kernels.parallel import batch_driver, parallel_chunks
from swarm_marl.kernels.rng import uniform_at

# Packed engagement parameters: the order of `engagement_params`.
IMPACT, KILL_P, LETHALITY, EXPEND, ASSET_X, ASSET_Y, ASSET_R, BOUND_X, BOUND_Y = range(9)
# Columns of the per-environment event counts.
COUNT_COLUMNS = (
    "eliminated",
    "superiority_kills",
    "leaked",
    "adversary_exited",
    "commander_destroyed",
    "commander_expended",
    "commander_exited",
)
_KILL_STREAM, _LETHALITY_STREAM = 0, 1  # as core.engagement
RANDOM_STREAMS = 2  # counter steps a decision step consumes (the caller advances them)


def engagement_params(config) -> np.ndarray:
    """float64 (9,) engagement, asset and map-bound numbers of a `ScenarioConfig`."""
    eng, asset, area = config.engagement, config.asset, config.map
    return np.array(
        [
            eng.impact_distance,
            eng.kill_probability,
            eng.adversary_lethality,
            float(eng.expend_interceptors),
            asset.position[0],
            asset.position[1],
            asset.radius,
            area.width / 2 + area.out_of_bounds_margin,
            area.height / 2 + area.out_of_bounds_margin,
        ],
        dtype=np.float64,
    )


@njit(cache=True, inline="always")
def _chord_closest_sq(x0: float, y0: float, x1: float, y1: float) -> float:
    """min over t in [0, 1] of |p0 + t (p1 - p0)|² (`core.engagement.segment_closest_sq`)."""
    dx, dy = x1 - x0, y1 - y0
    length_sq = dx * dx + dy * dy
    t = -(x0 * dx + y0 * dy) / max(length_sq, 1e-12)
    t = min(max(t, 0.0), 1.0)
    cx, cy = x0 + t * dx, y0 + t * dy
    return cx * cx + cy * cy


@njit(cache=True)
def _grow(array: np.ndarray, size: int) -> np.ndarray:
    bigger = np.empty(2 * array.shape[0], dtype=array.dtype)
    bigger[:size] = array[:size]
    return bigger


@njit(cache=True)
def find_contacts_env(ax, ay, a_speed, a_dev, a_alive, cx, cy, c_speed, c_dev, c_alive, dt, impact):
    """Contacts of one environment, sorted by (substep, adversary, commander).

    ax, ay (K+1, Na) / cx, cy (K+1, Nc): float64 substep positions (time-major); speeds and
    deviation bounds per unit. Returns (substep, adversary, commander, distance²) arrays.
    """
    steps, na = ax.shape[0] - 1, ax.shape[1]
    nc = cx.shape[1]
    half_length = 0.5 * steps * dt
    # Commander discs, sorted by centre x.
    c_index = np.empty(nc, dtype=np.int64)
    n_alive = 0
    for c in range(nc):
        if c_alive[c]:
            c_index[n_alive] = c
            n_alive += 1
    c_index = c_index[:n_alive]
    c_mid_x = np.empty(n_alive)
    c_mid_y = np.empty(n_alive)
    c_radius = np.empty(n_alive)
    widest = 0.0
    # the box around every commander disc
    low_x = low_y = np.inf
    high_x = high_y = -np.inf
    for j in range(n_alive):
        c = c_index[j]
        c_mid_x[j] = 0.5 * (cx[0, c] + cx[steps, c])
        c_mid_y[j] = 0.5 * (cy[0, c] + cy[steps, c])
        c_radius[j] = c_speed[c] * half_length
        widest = max(widest, c_radius[j])
        low_x, high_x = min(low_x, c_mid_x[j] - c_radius[j]), max(high_x, c_mid_x[j] + c_radius[j])
        low_y, high_y = min(low_y, c_mid_y[j] - c_radius[j]), max(high_y, c_mid_y[j] + c_radius[j])
    impact_sq = impact * impact
    slack = 1e-3  # metres: keeps the conservative tests conservative under rounding
    # Adversaries whose disc (grown by the impact distance) meets that box: only they
    # can pass the disc test below, so the others are left out before sorting.
    candidates = np.empty(na, dtype=np.int64)
    n_candidates = 0
    for a in range(na):
        if not a_alive[a] or n_alive == 0:
            continue
        a_mid_x = 0.5 * (ax[0, a] + ax[steps, a])
        a_mid_y = 0.5 * (ay[0, a] + ay[steps, a])
        grown = a_speed[a] * half_length + impact + slack
        if (
            a_mid_x + grown >= low_x
            and a_mid_x - grown <= high_x
            and a_mid_y + grown >= low_y
            and a_mid_y - grown <= high_y
        ):
            candidates[n_candidates] = a
            n_candidates += 1
    capacity = 64
    sub = np.empty(capacity, dtype=np.int64)
    adv = np.empty(capacity, dtype=np.int64)
    com = np.empty(capacity, dtype=np.int64)
    dist = np.empty(capacity)
    found = 0
    if n_candidates == 0:
        return sub[:0], adv[:0], com[:0], dist[:0]
    order = np.argsort(c_mid_x)
    sorted_x = c_mid_x[order]
    for i in range(n_candidates):
        a = candidates[i]
        a_mid_x = 0.5 * (ax[0, a] + ax[steps, a])
        a_mid_y = 0.5 * (ay[0, a] + ay[steps, a])
        a_radius = a_speed[a] * half_length
        reach = a_radius + widest + impact + slack
        start = np.searchsorted(sorted_x, a_mid_x - reach)
        for j in range(start, n_alive):
            if sorted_x[j] > a_mid_x + reach:
                break
            slot = order[j]
            gap_x = a_mid_x - c_mid_x[slot]
            gap_y = a_mid_y - c_mid_y[slot]
            disc_reach = a_radius + c_radius[slot] + impact + slack
            if gap_x * gap_x + gap_y * gap_y > disc_reach * disc_reach:
                continue
            c = c_index[slot]
            # Straight-line closest approach within impact + both deviation bounds.
            sx, sy = ax[0, a] - cx[0, c], ay[0, a] - cy[0, c]
            mx = (ax[steps, a] - ax[0, a]) - (cx[steps, c] - cx[0, c])
            my = (ay[steps, a] - ay[0, a]) - (cy[steps, c] - cy[0, c])
            limit = a_dev[a] + c_dev[c] + impact + 0.01 + slack
            if _chord_closest_sq(sx, sy, sx + mx, sy + my) > limit * limit:
                continue
            for k in range(steps):
                d_sq = _chord_closest_sq(
                    ax[k, a] - cx[k, c],
                    ay[k, a] - cy[k, c],
                    ax[k + 1, a] - cx[k + 1, c],
                    ay[k + 1, a] - cy[k + 1, c],
                )
                if d_sq <= impact_sq:
                    if found == capacity:
                        sub, adv = _grow(sub, found), _grow(adv, found)
                        com, dist = _grow(com, found), _grow(dist, found)
                        capacity *= 2
                    sub[found], adv[found], com[found], dist[found] = k, a, c, d_sq
                    found += 1
    sort_key = (sub[:found] * na + adv[:found]) * nc + com[:found]
    by_time = np.argsort(sort_key)
    return sub[:found][by_time], adv[:found][by_time], com[:found][by_time], dist[:found][by_time]


@njit(cache=True)
def first_leak_substep(ax, ay, a_speed, a_alive, dt, asset_x, asset_y, asset_r) -> np.ndarray:
    """(Na,) first substep whose chord passes within the asset; K if none (or dead)."""
    steps, na = ax.shape[0] - 1, ax.shape[1]
    first = np.full(na, steps, dtype=np.int64)
    radius_sq = asset_r * asset_r
    for a in range(na):
        if not a_alive[a]:
            continue
        mid_x = 0.5 * (ax[0, a] + ax[steps, a]) - asset_x
        mid_y = 0.5 * (ay[0, a] + ay[steps, a]) - asset_y
        reach = a_speed[a] * 0.5 * steps * dt + asset_r + 1e-3
        if mid_x * mid_x + mid_y * mid_y > reach * reach:
            continue
        for k in range(steps):
            d_sq = _chord_closest_sq(
                ax[k, a] - asset_x,
                ay[k, a] - asset_y,
                ax[k + 1, a] - asset_x,
                ay[k + 1, a] - asset_y,
            )
            if d_sq <= radius_sq:
                first[a] = k
                break
    return first


@njit(cache=True)
def _roll(chance: float, key: np.int64, counter: np.int64, element: np.int64) -> bool:
    """Bernoulli(chance) draw; certain outcomes skip the draw (same result)."""
    if chance >= 1.0:
        return True
    if chance <= 0.0:
        return False
    return uniform_at(key, counter, element) < np.float32(chance)


@njit(cache=True)
def resolve_env(sub, adv, com, dist, leak_at, a_alive, c_alive, eng, steps, key, counter, counts):
    """Apply one environment's sorted contacts and leaks substep by substep, in place.

    a_alive, c_alive: alive at the step's start, updated to alive after it. Fills
    counts[0:3] (eliminated, superiority kills, leaked) and counts[4:6] (destroyed,
    expended).
    """
    na, nc = a_alive.shape[0], c_alive.shape[0]
    kill_p, lethality, expend = eng[KILL_P], eng[LETHALITY], eng[EXPEND] > 0.5
    eliminated = np.zeros(na, dtype=np.bool_)
    superior = np.zeros(na, dtype=np.bool_)
    leaked = np.zeros(na, dtype=np.bool_)
    destroyed = np.zeros(nc, dtype=np.bool_)
    expended = np.zeros(nc, dtype=np.bool_)
    killed = np.zeros(na, dtype=np.bool_)
    per_adv = np.zeros(na, dtype=np.int64)
    lethal = np.zeros(nc, dtype=np.bool_)
    best = np.full(nc, -1, dtype=np.int64)  # per commander: its nearest successful contact
    n = sub.shape[0]
    active = np.zeros(n, dtype=np.bool_)
    success = np.zeros(n, dtype=np.bool_)
    begin = 0
    for step in range(steps):
        end = begin
        while end < n and sub[end] == step:
            end += 1
        if end > begin:
            for i in range(begin, end):
                a, c = adv[i], com[i]
                active[i] = a_alive[a] and c_alive[c]
                pair_id = (a * nc + c) * steps + step
                success[i] = active[i] and _roll(kill_p, key, counter + _KILL_STREAM, pair_id)
                if active[i] and _roll(lethality, key, counter + _LETHALITY_STREAM, pair_id):
                    lethal[c] = True
                if active[i]:
                    per_adv[a] += 1
            if expend:  # each commander keeps its nearest successful contact (first on ties)
                for i in range(begin, end):
                    if success[i]:
                        c = com[i]
                        if best[c] < 0 or dist[i] < dist[best[c]]:
                            best[c] = i
                for i in range(begin, end):
                    if success[i]:
                        c = com[i]
                        if best[c] != i:
                            success[i] = False
                        else:
                            expended[c] = True
            for i in range(begin, end):
                if success[i]:
                    killed[adv[i]] = True
            for i in range(begin, end):  # apply, then clear the per-substep scratch
                a, c = adv[i], com[i]
                if killed[a]:
                    eliminated[a] = True
                    if per_adv[a] >= 2:
                        superior[a] = True
                    a_alive[a] = False
                if lethal[c] and not expended[c]:
                    destroyed[c] = True
                if lethal[c] or expended[c]:
                    c_alive[c] = False
            for i in range(begin, end):
                killed[adv[i]] = False
                per_adv[adv[i]] = 0
                lethal[com[i]] = False
                best[com[i]] = -1
        for a in range(na):
            if leak_at[a] == step and a_alive[a]:
                leaked[a] = True
                a_alive[a] = False
        begin = end
    counts[0] = eliminated.sum()
    counts[1] = superior.sum()
    counts[2] = leaked.sum()
    counts[4] = destroyed.sum()
    counts[5] = expended.sum()


@njit(cache=True)
def _simulate_env(
    c_state, a_state, c_alive, a_alive, c_ctrl, a_ctrl, params, eng, key, counter, counts,
    c_out, a_out, c_alive_out, a_alive_out, c_scratch, a_scratch,
):  # fmt: skip
    """The whole simulated part of a decision step for one environment.

    Reads states and alive masks, writes the new ones into the `*_out` arrays (which may
    be the inputs). `*_scratch` are `_side_scratch` arrays of each side.
    """
    steps, dt = int(params[SUBSTEPS]), params[DT]
    # indexing (not unpacking) keeps the C layout the vectorised rollout needs
    c_paths, c_motion, c_work = c_scratch
    a_paths, a_motion, a_work = a_scratch
    cx, cy, c_speed, c_dev = c_paths[0], c_paths[1], c_motion[0], c_motion[1]
    ax, ay, a_speed, a_dev = a_paths[0], a_paths[1], a_motion[0], a_motion[1]
    c_alive_out[:] = c_alive
    a_alive_out[:] = a_alive
    # Units alive at the start move on; the dead stay where they were.
    rollout_side(c_state, c_alive, c_ctrl, params, cx, cy, c_out, c_speed, c_dev, c_work)
    rollout_side(a_state, a_alive, a_ctrl, params, ax, ay, a_out, a_speed, a_dev, a_work)
    c_alive, a_alive = c_alive_out, a_alive_out
    sub, adv, com, dist = find_contacts_env(
        ax, ay, a_speed, a_dev, a_alive, cx, cy, c_speed, c_dev, c_alive, dt, eng[IMPACT]
    )
    leak_at = first_leak_substep(
        ax, ay, a_speed, a_alive, dt, eng[ASSET_X], eng[ASSET_Y], eng[ASSET_R]
    )
    resolve_env(sub, adv, com, dist, leak_at, a_alive, c_alive, eng, steps, key, counter, counts)
    bound_x, bound_y = np.float32(eng[BOUND_X]), np.float32(eng[BOUND_Y])
    exited = 0
    for i in range(a_alive.shape[0]):
        if a_alive[i] and (abs(a_out[i, 0]) > bound_x or abs(a_out[i, 1]) > bound_y):
            a_alive[i] = False
            exited += 1
    counts[3] = exited
    exited = 0
    for i in range(c_alive.shape[0]):
        if c_alive[i] and (abs(c_out[i, 0]) > bound_x or abs(c_out[i, 1]) > bound_y):
            c_alive[i] = False
            exited += 1
    counts[6] = exited


@njit(cache=True)
def _side_scratch(n: int, steps: int):
    """One side's scratch: paths (2, K+1, N), speeds and deviations (2, N), rollout work."""
    return np.empty((2, steps + 1, n)), np.empty((2, n)), np.empty((9, n))


@njit(cache=True)
def _simulate_chunk(
    first, last, c_state, a_state, c_alive, a_alive, c_ctrl, a_ctrl, params, eng, keys,
    counters, counts, c_out, a_out, c_alive_out, a_alive_out,
):  # fmt: skip
    """Environments first..last-1, with one set of scratch arrays for all of them."""
    steps = int(params[SUBSTEPS])
    c_scratch = _side_scratch(c_state.shape[1], steps)
    a_scratch = _side_scratch(a_state.shape[1], steps)
    for b in range(first, last):
        _simulate_env(
            c_state[b], a_state[b], c_alive[b], a_alive[b], c_ctrl[b], a_ctrl[b], params, eng,
            keys[b], counters[b], counts[b], c_out[b], a_out[b], c_alive_out[b], a_alive_out[b],
            c_scratch, a_scratch,
        )  # fmt: skip


@batch_driver(cache=True)
def _simulate_batch(
    c_state, a_state, c_alive, a_alive, c_ctrl, a_ctrl, params, eng, keys, counters, counts,
    c_out, a_out, c_alive_out, a_alive_out, chunks,
):  # fmt: skip
    num_envs = c_state.shape[0]
    for chunk in prange(chunks):
        _simulate_chunk(
            chunk * num_envs // chunks, (chunk + 1) * num_envs // chunks, c_state, a_state,
            c_alive, a_alive, c_ctrl, a_ctrl, params, eng, keys, counters, counts, c_out, a_out,
            c_alive_out, a_alive_out,
        )  # fmt: skip


def simulate(
    c_state: np.ndarray,
    a_state: np.ndarray,
    c_alive: np.ndarray,
    a_alive: np.ndarray,
    c_controls: np.ndarray,
    a_controls: np.ndarray,
    params: np.ndarray,
    eng: np.ndarray,
    keys: np.ndarray,
    counters: np.ndarray,
    counts: np.ndarray,
    parallel: bool,
    out: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> None:
    """Advance B environments one decision step.

    States (B, N, 5) float32, alive (B, N) bool, controls (B, N, 2) float32; `params`
    from `dynamics_params`, `eng` from `engagement_params`; keys / counters (B,) int64
    of the engagement stream (not advanced here: add `RANDOM_STREAMS` afterwards);
    counts (B, 7) int64 receives the `COUNT_COLUMNS` events. The new states and alive
    masks go to `out` = (c_state, a_state, c_alive, a_alive) arrays of the same shapes,
    by default the inputs themselves (in place).
    """
    if out is None:
        out = (c_state, a_state, c_alive, a_alive)
    chunks = parallel_chunks(c_state.shape[0]) if parallel else 1
    _simulate_batch(
        c_state, a_state, c_alive, a_alive, c_controls, a_controls, params, eng, keys,
        counters, counts, *out, chunks, parallel=parallel,
    )  # fmt: skip
