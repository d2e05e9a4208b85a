"""One decision step of the simulation per environment: rollout, contacts, kills, leaks.

Same semantics as `swarm_marl.core.engagement` and `SwarmEngagement._finish_step` (read
their docstrings for the rules); what differs is how contacts are found. Per
environment, each unit's whole step lies in a disc (centre: midpoint of its start and
end; radius: half its longest possible path). Commander discs are sorted by x, and each
adversary disc is swept against the commanders whose x lies within reach, so the cost
grows with N log N plus the pairs that really pass close, not with Na·Nc. Pairs whose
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

from swarm_marl.kernels.dynamics import DT, SUBSTEPS, rollout_unit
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

    ax, ay (Na, K+1) / cx, cy (Nc, K+1): float64 substep positions; speeds and
    deviation bounds per unit. Returns (substep, adversary, commander, distance²) arrays.
    """
    na, steps = ax.shape[0], ax.shape[1] - 1
    nc = cx.shape[0]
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
    for j in range(n_alive):
        c = c_index[j]
        c_mid_x[j] = 0.5 * (cx[c, 0] + cx[c, steps])
        c_mid_y[j] = 0.5 * (cy[c, 0] + cy[c, steps])
        c_radius[j] = c_speed[c] * half_length
        widest = max(widest, c_radius[j])
    order = np.argsort(c_mid_x)
    sorted_x = c_mid_x[order]

    capacity = 64
    sub = np.empty(capacity, dtype=np.int64)
    adv = np.empty(capacity, dtype=np.int64)
    com = np.empty(capacity, dtype=np.int64)
    dist = np.empty(capacity)
    found = 0
    impact_sq = impact * impact
    slack = 1e-3  # metres: keeps the conservative tests conservative under rounding
    for a in range(na):
        if not a_alive[a] or n_alive == 0:
            continue
        a_mid_x = 0.5 * (ax[a, 0] + ax[a, steps])
        a_mid_y = 0.5 * (ay[a, 0] + ay[a, steps])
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
            sx, sy = ax[a, 0] - cx[c, 0], ay[a, 0] - cy[c, 0]
            mx = (ax[a, steps] - ax[a, 0]) - (cx[c, steps] - cx[c, 0])
            my = (ay[a, steps] - ay[a, 0]) - (cy[c, steps] - cy[c, 0])
            limit = a_dev[a] + c_dev[c] + impact + 0.01 + slack
            if _chord_closest_sq(sx, sy, sx + mx, sy + my) > limit * limit:
                continue
            for k in range(steps):
                d_sq = _chord_closest_sq(
                    ax[a, k] - cx[c, k],
                    ay[a, k] - cy[c, k],
                    ax[a, k + 1] - cx[c, k + 1],
                    ay[a, k + 1] - cy[c, k + 1],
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
    na, steps = ax.shape[0], ax.shape[1] - 1
    first = np.full(na, steps, dtype=np.int64)
    radius_sq = asset_r * asset_r
    for a in range(na):
        if not a_alive[a]:
            continue
        mid_x = 0.5 * (ax[a, 0] + ax[a, steps]) - asset_x
        mid_y = 0.5 * (ay[a, 0] + ay[a, steps]) - asset_y
        reach = a_speed[a] * 0.5 * steps * dt + asset_r + 1e-3
        if mid_x * mid_x + mid_y * mid_y > reach * reach:
            continue
        for k in range(steps):
            d_sq = _chord_closest_sq(
                ax[a, k] - asset_x,
                ay[a, k] - asset_y,
                ax[a, k + 1] - asset_x,
                ay[a, k + 1] - asset_y,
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
    c_state, a_state, c_alive, a_alive, c_ctrl, a_ctrl, params, eng, key, counter, counts
):
    """The whole simulated part of a decision step for one environment, in place."""
    nc, na = c_state.shape[0], a_state.shape[0]
    steps, dt = int(params[SUBSTEPS]), params[DT]
    cx, cy = np.empty((nc, steps + 1)), np.empty((nc, steps + 1))
    ax, ay = np.empty((na, steps + 1)), np.empty((na, steps + 1))
    c_final, a_final = np.empty((nc, 5)), np.empty((na, 5))
    c_speed, c_dev = np.zeros(nc), np.zeros(nc)
    a_speed, a_dev = np.zeros(na), np.zeros(na)
    for i in range(nc):
        if c_alive[i]:
            c_speed[i], c_dev[i] = rollout_unit(
                c_state[i], c_ctrl[i], params, cx[i], cy[i], c_final[i]
            )
    for i in range(na):
        if a_alive[i]:
            a_speed[i], a_dev[i] = rollout_unit(
                a_state[i], a_ctrl[i], params, ax[i], ay[i], a_final[i]
            )
    sub, adv, com, dist = find_contacts_env(
        ax, ay, a_speed, a_dev, a_alive, cx, cy, c_speed, c_dev, c_alive, dt, eng[IMPACT]
    )
    leak_at = first_leak_substep(
        ax, ay, a_speed, a_alive, dt, eng[ASSET_X], eng[ASSET_Y], eng[ASSET_R]
    )
    # Units alive at the start move on; the dead stay where they were.
    for i in range(nc):
        if c_alive[i]:
            for f in range(5):
                c_state[i, f] = c_final[i, f]
    for i in range(na):
        if a_alive[i]:
            for f in range(5):
                a_state[i, f] = a_final[i, f]
    resolve_env(sub, adv, com, dist, leak_at, a_alive, c_alive, eng, steps, key, counter, counts)
    bound_x, bound_y = np.float32(eng[BOUND_X]), np.float32(eng[BOUND_Y])
    exited = 0
    for i in range(na):
        if a_alive[i] and (abs(a_state[i, 0]) > bound_x or abs(a_state[i, 1]) > bound_y):
            a_alive[i] = False
            exited += 1
    counts[3] = exited
    exited = 0
    for i in range(nc):
        if c_alive[i] and (abs(c_state[i, 0]) > bound_x or abs(c_state[i, 1]) > bound_y):
            c_alive[i] = False
            exited += 1
    counts[6] = exited


@njit(cache=True)
def _simulate_serial(
    c_state, a_state, c_alive, a_alive, c_ctrl, a_ctrl, params, eng, keys, counters, counts
):
    for b in range(c_state.shape[0]):
        _simulate_env(
            c_state[b], a_state[b], c_alive[b], a_alive[b], c_ctrl[b], a_ctrl[b],
            params, eng, keys[b], counters[b], counts[b],
        )  # fmt: skip


@njit(cache=True, parallel=True)
def _simulate_parallel(
    c_state, a_state, c_alive, a_alive, c_ctrl, a_ctrl, params, eng, keys, counters, counts
):
    for b in prange(c_state.shape[0]):
        _simulate_env(
            c_state[b], a_state[b], c_alive[b], a_alive[b], c_ctrl[b], a_ctrl[b],
            params, eng, keys[b], counters[b], counts[b],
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
) -> None:
    """Advance B environments one decision step in place (states and alive masks).

    States (B, N, 5) float32, alive (B, N) bool, controls (B, N, 2) float32; `params`
    from `dynamics_params`, `eng` from `engagement_params`; keys / counters (B,) int64
    of the engagement stream (not advanced here: add `RANDOM_STREAMS` afterwards);
    counts (B, 7) int64 receives the `COUNT_COLUMNS` events.
    """
    run = _simulate_parallel if parallel else _simulate_serial
    run(
        c_state,
        a_state,
        c_alive,
        a_alive,
        c_controls,
        a_controls,
        params,
        eng,
        keys,
        counters,
        counts,
    )
