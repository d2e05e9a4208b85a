"""A whole decision step of one environment in one kernel call (`SwarmEngagement.step`).

For the common case of an external commander against a built-in scripted attacker
with a kernel (`direct`, `spread`): decode the commander's action (`decode`), steer
the attackers (`strategies`), simulate (`engagement`) and observe both sides
(`observe`), one environment after the other. It is the composition of those
modules' per-environment functions on the same arguments, so it gives exactly what
calling their batch drivers in turn gives; what it saves is the Python between them
(at B = 1 a kernel call and its wrapper cost more than the kernel's work) and, at
large B, three of four passes over the batch (an environment's data stays in cache
from decoding to observing).

Unlike the kernels it calls, it also does the engine's per-step bookkeeping that
does not weight anything (step counts, episode totals, alive counts, the time left)
and advances the random streams as their wrappers do; rewards and episode ends stay
with `SwarmEngagement._outcome`.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from swarm_marl.kernels.decode import _decode_env
from swarm_marl.kernels.dynamics import SUBSTEPS
from swarm_marl.kernels.engagement import RANDOM_STREAMS, _side_scratch, _simulate_env
from swarm_marl.kernels.observe import COLD, COLD_DRAWS, _observe_env
from swarm_marl.kernels.parallel import batch_driver
from swarm_marl.kernels.strategies import DIRECT, _direct_env, _spread_env

# Columns of the counts (`engine.STEP_COUNTERS`): COUNT_COLUMNS, then these.
_DESTROYED, _EXPENDED, _COMMANDER_EXITED = 4, 5, 6
_LOST, _COMMANDER_ALIVE, _ADVERSARY_ALIVE = 7, 8, 9
_ZERO, _ONE = np.float32(0.0), np.float32(1.0)
BLOCK = 16
"""Environments a chunk takes through each phase before the next phase."""


@njit(cache=True)
def _control_env(b, decoding, steering) -> None:
    """Environment b's per-unit controls: the commander's decoded, the attackers' steered."""
    (action, c_state, c_alive, memory, labels_memory, count_memory, c_keys, c_counters,
     decode_params, controls, slots, means, stds, cold, formed, requested) = decoding  # fmt: skip
    formed[b], requested[b] = _decode_env(
        action[b], c_state[b], c_alive[b], memory[b], labels_memory[b], count_memory[b:b + 1],
        c_keys[b], c_counters[b], decode_params, controls[b], slots[b], means[b], stds[b],
        cold[b:b + 1],
    )  # fmt: skip
    kind, a_state, a_alive, asset, settings, limits, a_controls = steering
    if kind == DIRECT:
        _direct_env(a_state[b], asset, settings[0], settings[1], limits, a_controls[b])
    else:
        _spread_env(
            a_state[b], a_alive[b], asset, settings[0], settings[1], settings[2], settings[3],
            limits, a_controls[b],
        )  # fmt: skip


@njit(cache=True)
def _advance_env(b, decoding, steering, simulation, bookkeeping, scratch) -> None:
    """Simulate environment b under its controls and count the step (`_score`'s counts)."""
    c_state, c_alive, controls = decoding[1], decoding[2], decoding[9]
    a_state, a_alive, a_controls = steering[1], steering[2], steering[6]
    dynamics, engagement, e_keys, e_counters, counters, c_out, a_out, c_alive_out, a_alive_out = (
        simulation
    )
    row = counters[b]  # COUNT_COLUMNS first: the simulation's event counts
    _simulate_env(
        c_state[b], a_state[b], c_alive[b], a_alive[b], controls[b], a_controls[b], dynamics,
        engagement, e_keys[b], e_counters[b], row, c_out[b], a_out[b], c_alive_out[b],
        a_alive_out[b], scratch[0], scratch[1],
    )  # fmt: skip
    # `SwarmEngagement._score`'s counting: step count, lost units, totals, alive counts
    step_count, totals = bookkeeping[0], bookkeeping[3:]  # totals: COUNTER_KEYS order
    step_count[b] += 1
    row[_LOST] = row[_DESTROYED] + row[_EXPENDED] + row[_COMMANDER_EXITED]
    for j in range(len(totals)):
        totals[j][b] += row[j]
    row[_COMMANDER_ALIVE] = np.count_nonzero(c_alive_out[b])
    row[_ADVERSARY_ALIVE] = np.count_nonzero(a_alive_out[b])


@njit(cache=True)
def _observe_step_env(b, decoding, simulation, bookkeeping, observation) -> None:
    """Observe environment b after its step; then its streams move on."""
    c_counters, cold = decoding[7], decoding[13]
    e_counters = simulation[3]
    c_out, a_out, c_alive_out, a_alive_out = simulation[5:]
    step_count, cycles, warm = bookkeeping[0], bookkeeping[1], bookkeeping[2]
    (modes, c_prev, a_prev, s_keys, s_counters, time_left, observe_params, low, high,
     c_weights, c_means, c_cov, c_resp, c_motion, a_weights, a_means, a_cov, a_resp, a_motion,
     obs_c, obs_a, ll, converged, fractions) = observation  # fmt: skip
    # `SwarmEngagement._time_left`: the same float32 operations
    elapsed = np.float32(step_count[b]) / np.float32(cycles)
    time_left[b] = _ONE - min(max(elapsed, _ZERO), _ONE)
    fits_c = (c_weights, c_means, c_cov, c_resp, c_motion)
    fits_a = (a_weights, a_means, a_cov, a_resp, a_motion)
    _observe_env(
        b, c_out, c_alive_out, a_out, a_alive_out, modes, c_prev, a_prev, s_keys, s_counters,
        time_left, observe_params, low, high, fits_c, fits_a, obs_c, obs_a, ll, converged,
        fractions,
    )  # fmt: skip
    # the streams move on as the wrappers move them (`NumbaGroupController.finish`, ...)
    c_counters[b] += 1 + cold[b]
    e_counters[b] += RANDOM_STREAMS
    if modes[b] == COLD:
        s_counters[b] += COLD_DRAWS
    warm[b] = True


@njit(cache=True)
def _step_chunk(first, last, decoding, steering, simulation, bookkeeping, observation) -> None:
    """Environments first..last-1, with one set of simulation scratch arrays for all.

    Phase by phase over blocks of `BLOCK` environments: each phase's code stays in the
    instruction cache for a block, whose data stays in the data caches between phases.
    """
    c_state, a_state = decoding[1], steering[1]
    steps = int(simulation[0][SUBSTEPS])
    scratch = (_side_scratch(c_state.shape[1], steps), _side_scratch(a_state.shape[1], steps))
    for start in range(first, last, BLOCK):
        end = min(start + BLOCK, last)
        for b in range(start, end):
            _control_env(b, decoding, steering)
        for b in range(start, end):
            _advance_env(b, decoding, steering, simulation, bookkeeping, scratch)
        for b in range(start, end):
            _observe_step_env(b, decoding, simulation, bookkeeping, observation)


@batch_driver(cache=True)
def _step_batch(decoding, steering, simulation, bookkeeping, observation, chunks) -> None:
    num_envs = decoding[1].shape[0]
    for chunk in prange(chunks):
        first, last = chunk * num_envs // chunks, (chunk + 1) * num_envs // chunks
        _step_chunk(first, last, decoding, steering, simulation, bookkeeping, observation)


def step(
    decoding: tuple,
    steering: tuple,
    simulation: tuple,
    bookkeeping: tuple,
    observation: tuple,
    chunks: int,
) -> None:
    """Run `_step_env` over the batch; `chunks` > 1: blocks of environments in parallel.

    decoding: `_decode_batch`'s arguments (the commander's); steering: (strategy kind,
    attacker states, alive, asset (2,) float64, settings (4,) float64 `[speed, turn
    gain, front width, converge distance]`, `steering_params`, (B, Na, 2) float32
    controls out); simulation: `simulate`'s arguments after the controls, `out` unpacked,
    with (B, 10) counts (`STEP_COUNTERS` columns); bookkeeping: (step counts, max
    cycles, the observer's warm flags, the episode totals in `COUNTER_KEYS` order);
    observation: `_observe_batch`'s arguments after the sides' states, each side's
    fit arrays unpacked (numba's parallel loops take no nested tuples). The sides' new
    states (simulation's outputs) are what is observed.
    """
    _step_batch(
        decoding, steering, simulation, bookkeeping, observation, chunks, parallel=chunks > 1
    )
