"""The numba simulation kernel against closed forms, brute force and the torch backend."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from numba import njit

from swarm_marl.config import load_scenario
from swarm_marl.core.dynamics import rollout
from swarm_marl.engine import SwarmEngagement
from swarm_marl.kernels.dynamics import dynamics_params, rollout_unit, wrap_angle
from swarm_marl.kernels.engagement import (
    COUNT_COLUMNS,
    RANDOM_STREAMS,
    engagement_params,
    find_contacts_env,
    simulate,
)
from swarm_marl.sides.baselines import pursuit_controls

CONFIG = load_scenario("paper_s1")
PARAMS = dynamics_params(CONFIG.dynamics)
STEPS = CONFIG.dynamics.substeps
IMPACT = CONFIG.engagement.impact_distance


def paths(states: np.ndarray, controls: np.ndarray, params: np.ndarray = PARAMS):
    """Kernel rollout of (N, 5) states: x, y (N, K+1), final (N, 5), speed, deviation."""
    n, steps = len(states), int(params[1])
    xs, ys, final = np.empty((n, steps + 1)), np.empty((n, steps + 1)), np.empty((n, 5))
    speed, deviation = np.empty(n), np.empty(n)
    for i in range(n):
        speed[i], deviation[i] = rollout_unit(
            states[i].astype(np.float32),
            controls[i].astype(np.float32),
            params,
            xs[i],
            ys[i],
            final[i],
        )
    return xs, ys, final, speed, deviation


def brute_force_contacts(ax, ay, cx, cy, impact):
    """Every (substep, adversary, commander) whose chord comes within `impact`, float64."""
    found = set()
    for a in range(len(ax)):
        for c in range(len(cx)):
            rx, ry = ax[a] - cx[c], ay[a] - cy[c]
            for k in range(len(rx) - 1):
                dx, dy = rx[k + 1] - rx[k], ry[k + 1] - ry[k]
                t = np.clip(-(rx[k] * dx + ry[k] * dy) / max(dx * dx + dy * dy, 1e-12), 0, 1)
                if (rx[k] + t * dx) ** 2 + (ry[k] + t * dy) ** 2 <= impact**2:
                    found.add((k, a, c))
    return found


def kernel_contacts(adversary, commander, a_controls, c_controls, impact=IMPACT):
    ax, ay, _, a_speed, a_dev = paths(adversary, a_controls)
    cx, cy, _, c_speed, c_dev = paths(commander, c_controls)
    a_alive, c_alive = np.ones(len(ax), bool), np.ones(len(cx), bool)
    time_major = [np.ascontiguousarray(path.T) for path in (ax, ay, cx, cy)]  # (K+1, N)
    tax, tay, tcx, tcy = time_major
    sub, adv, com, _ = find_contacts_env(
        tax, tay, a_speed, a_dev, a_alive, tcx, tcy, c_speed, c_dev, c_alive, PARAMS[0], impact
    )
    listed = list(zip(sub.tolist(), adv.tolist(), com.tolist(), strict=True))
    assert listed == sorted(listed), "contacts come ordered by (substep, adversary, commander)"
    return set(listed), brute_force_contacts(ax, ay, cx, cy, impact)


def test_rollout_matches_the_float64_closed_form_and_the_torch_rollout():
    gen = np.random.default_rng(0)
    lim = CONFIG.dynamics
    states = np.column_stack(
        [
            gen.uniform(-3000, 3000, 200),
            gen.uniform(-3000, 3000, 200),
            gen.uniform(-math.pi, math.pi, 200),
            gen.uniform(lim.v_min, lim.v_max, 200),
            gen.uniform(-lim.omega_max, lim.omega_max, 200),
        ]
    )
    controls = gen.uniform(-2, 2, (200, 2)) * [lim.u_v_max, lim.u_omega_max]
    states = states.astype(np.float32).astype(np.float64)  # what the kernel reads
    controls = controls.astype(np.float32).astype(np.float64)
    xs, ys, final, _, _ = paths(states, controls)
    # Closed form (paper's arc equation, float64) substep by substep.
    x, y, theta = states[:, 0].copy(), states[:, 1].copy(), states[:, 2].copy()
    u = np.clip(controls, -np.array([lim.u_v_max, lim.u_omega_max]), [lim.u_v_max, lim.u_omega_max])
    v, w = states[:, 3].copy(), states[:, 4].copy()
    for k in range(1, STEPS + 1):
        v = np.clip(v + u[:, 0] * lim.dt, lim.v_min, lim.v_max)
        w = np.clip(w + u[:, 1] * lim.dt, -lim.omega_max, lim.omega_max)
        x = x - v / w * np.sin(theta) + v / w * np.sin(theta + w * lim.dt)
        y = y + v / w * np.cos(theta) - v / w * np.cos(theta + w * lim.dt)
        theta = theta + w * lim.dt
        # 0.1 mm: the paper's form loses ~ (v/ω)·1e-16 to cancellation when ω is tiny
        np.testing.assert_allclose(xs[:, k], x, atol=1e-4, rtol=0)
        np.testing.assert_allclose(ys[:, k], y, atol=1e-4, rtol=0)
    path = rollout(
        torch.tensor(states[None], dtype=torch.float32),
        torch.tensor(controls[None], dtype=torch.float32),
        lim,
    )
    np.testing.assert_allclose(path.final[0].numpy(), final, atol=2e-3)


def _swarm(gen, n, centre, heading, speed):
    state = np.zeros((n, 5))
    state[:, :2] = centre + gen.normal(0, 60, (n, 2))
    state[:, 2] = heading + gen.normal(0, 0.3, n)
    state[:, 3] = speed
    return state


@pytest.mark.parametrize("seed", range(6))
def test_contacts_equal_a_brute_force_search_on_random_swarms(seed):
    gen = np.random.default_rng(seed)
    adversary = _swarm(gen, 40, (0, 150), -math.pi / 2, 150.0)
    commander = _swarm(gen, 60, (0, -150), math.pi / 2, 100.0)
    controls_a = gen.uniform(-1, 1, (40, 2)) * [10, 0.3]
    controls_c = gen.uniform(-1, 1, (60, 2)) * [10, 0.3]
    found, reference = kernel_contacts(adversary, commander, controls_a, controls_c)
    assert len(reference) > 0
    assert found == reference


def test_crafted_contacts_head_on_grazing_and_overlapping():
    lim = CONFIG.dynamics
    fast = lim.v_max
    zero = np.zeros((1, 2))
    # Head-on at a closing speed of 2 v_max (600 m/s, 60 m per substep, twice the
    # impact distance): the pass falls between substep ends and is still found.
    a = np.array([[1.0, 105.0, -math.pi / 2, fast, 0.0]])
    c = np.array([[0.0, -105.0, math.pi / 2, fast, 0.0]])
    found, reference = kernel_contacts(a, c, zero, zero)
    assert found == reference and len(found) in (1, 2)
    # Grazing: parallel lanes just inside, then just outside, the impact distance.
    for offset, expected in ((IMPACT - 0.01, True), (IMPACT + 0.01, False)):
        a = np.array([[offset, 200.0, -math.pi / 2, fast, 0.0]])
        c = np.array([[0.0, -200.0, math.pi / 2, fast, 0.0]])
        found, reference = kernel_contacts(a, c, zero, zero)
        assert found == reference and bool(found) is expected
    # Both swarms on top of each other: every pair in contact at every substep.
    gen = np.random.default_rng(1)
    pile = _swarm(gen, 12, (0, 0), 0.0, 100.0)
    pile[:, :2] = gen.normal(0, 1.0, (12, 2))
    pile[:, 2] = 0.0  # flying together
    found, reference = kernel_contacts(pile[:5], pile[5:], np.zeros((5, 2)), np.zeros((7, 2)))
    assert found == reference and len(found) == 5 * 7 * STEPS


def _engines(overrides, num_envs=32):
    make = lambda: SwarmEngagement(  # noqa: E731
        "paper_s1", num_envs=num_envs, seed=3, overrides={**overrides, "backend": "torch"}
    )
    return make(), make()


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {
            "engagement.kill_probability": 0.5,
            "engagement.adversary_lethality": 0.3,
            "engagement.expend_interceptors": True,
        },
    ],
    ids=["paper", "probabilistic-expended-lethal"],
)
def test_kernel_step_gives_the_torch_events_alive_masks_and_states(overrides):
    """From the same state and controls, the same events, survivors and positions."""
    reference, twin = _engines(overrides)
    params, eng = dynamics_params(reference.config.dynamics), engagement_params(reference.config)
    totals = dict.fromkeys(COUNT_COLUMNS, 0)
    for _ in range(25):
        c_controls = pursuit_controls(reference)
        a_controls = reference.scripted_adversary_controls()
        state_c, state_a = twin.commander_state.clone(), twin.adversary_state.clone()
        alive_c, alive_a = twin.commander_alive.clone(), twin.adversary_alive.clone()
        counts = np.zeros((twin.num_envs, len(COUNT_COLUMNS)), dtype=np.int64)
        rng = twin.engagement_rng
        for parallel in (False, True):
            counts[:] = 0
            s_c, s_a, l_c, l_a = (t.clone() for t in (state_c, state_a, alive_c, alive_a))
            simulate(
                s_c.numpy(), s_a.numpy(), l_c.numpy(), l_a.numpy(),
                c_controls.numpy(), a_controls.numpy(), params, eng,
                rng.keys.numpy(), rng.counters.numpy(), counts, parallel=parallel,
            )  # fmt: skip
        rng.counters += RANDOM_STREAMS
        out = reference.step_controls(c_controls, a_controls)
        for i, key in enumerate(COUNT_COLUMNS):
            assert counts[:, i].tolist() == out.counters[key].tolist(), key
            totals[key] += int(counts[:, i].sum())
        assert torch.equal(l_c, reference.commander_alive)
        assert torch.equal(l_a, reference.adversary_alive)
        torch.testing.assert_close(s_c, reference.commander_state, atol=2e-3, rtol=0)
        for name in ("commander_state", "adversary_state", "commander_alive", "adversary_alive"):
            setattr(twin, name, getattr(reference, name).clone())
        done = ~(reference.commander_alive.any(1) & reference.adversary_alive.any(1))
        if bool(done.any()):
            ids = torch.nonzero(done).squeeze(1)
            reference.reset(env_ids=ids)
            twin.reset(env_ids=ids)
    assert totals["eliminated"] > 100 and totals["leaked"] > 0
    if overrides:
        assert totals["commander_destroyed"] > 0 and totals["commander_expended"] > 0


def test_rollout_beyond_the_series_range_matches_the_closed_form():
    """Turn rates whose half-turn exceeds the series' range take the sin/cos branch."""
    lim = CONFIG.dynamics
    params = PARAMS.copy()
    omega_max = 2.0  # |ω dt / 2| up to 0.1 > 0.05
    params[4], params[6] = omega_max, omega_max
    gen = np.random.default_rng(1)
    n = 64
    states = np.column_stack(
        [
            gen.uniform(-3000, 3000, n),
            gen.uniform(-3000, 3000, n),
            gen.uniform(-math.pi, math.pi, n),
            gen.uniform(lim.v_min, lim.v_max, n),
            gen.uniform(-omega_max, omega_max, n),
        ]
    )
    controls = gen.uniform(-1, 1, (n, 2)) * [lim.u_v_max, omega_max]
    states = states.astype(np.float32).astype(np.float64)
    controls = controls.astype(np.float32).astype(np.float64)
    xs, ys, _, _, _ = paths(states, controls, params)
    x, y, theta = states[:, 0].copy(), states[:, 1].copy(), states[:, 2].copy()
    v, w = states[:, 3].copy(), states[:, 4].copy()
    for k in range(1, STEPS + 1):
        v = np.clip(v + controls[:, 0] * lim.dt, lim.v_min, lim.v_max)
        w = np.clip(w + controls[:, 1] * lim.dt, -omega_max, omega_max)
        x = x - v / w * np.sin(theta) + v / w * np.sin(theta + w * lim.dt)
        y = y + v / w * np.cos(theta) - v / w * np.cos(theta + w * lim.dt)
        theta = theta + w * lim.dt
        np.testing.assert_allclose(xs[:, k], x, atol=1e-4, rtol=0)
        np.testing.assert_allclose(ys[:, k], y, atol=1e-4, rtol=0)


def test_simulate_writes_out_arrays_and_leaves_the_inputs():
    """With `out` the inputs stay as they were and the result is the in-place one."""
    engine = SwarmEngagement("paper_s1", num_envs=4, seed=2, backend="numba")
    params, eng = dynamics_params(engine.config.dynamics), engagement_params(engine.config)
    c_controls = pursuit_controls(engine).numpy()
    a_controls = engine.scripted_adversary_controls().numpy()
    inputs = [t.numpy().copy() for t in (engine.commander_state, engine.adversary_state)]
    inputs += [t.numpy().copy() for t in (engine.commander_alive, engine.adversary_alive)]
    kept = [a.copy() for a in inputs]
    rng = engine.engagement_rng
    results = []
    for parallel in (False, True):
        out = tuple(np.empty_like(a) for a in inputs)
        counts = np.zeros((4, len(COUNT_COLUMNS)), np.int64)
        simulate(*inputs, c_controls, a_controls, params, eng, rng.keys.numpy(),
                 rng.counters.numpy(), counts, parallel=parallel, out=out)  # fmt: skip
        results.append((out, counts))
    for a, b in zip(inputs, kept, strict=True):
        assert np.array_equal(a, b)
    in_place = [a.copy() for a in inputs]
    counts = np.zeros((4, len(COUNT_COLUMNS)), np.int64)
    simulate(*in_place, c_controls, a_controls, params, eng, rng.keys.numpy(),
             rng.counters.numpy(), counts, parallel=False)  # fmt: skip
    for out, out_counts in results:
        assert np.array_equal(out_counts, counts)
        for a, b in zip(out, in_place, strict=True):
            assert np.array_equal(a, b)


@njit(cache=True)
def _wrapped(angles):
    out = np.empty_like(angles)
    for i in range(angles.shape[0]):
        out[i] = wrap_angle(angles[i])
    return out


def test_wrap_angle_gives_the_modulo_bits_inside_and_outside_its_fast_range():
    rng = np.random.default_rng(0)
    edges = [math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 0.0, -0.0, 1e-300, -1e-300]
    edges += [np.nextafter(v, d) for v in (math.pi, -math.pi, 3 * math.pi) for d in (-9, 9)]
    angles = np.concatenate([rng.uniform(-4, 4, 20_000), rng.uniform(-40, 40, 20_000), edges])
    expected = (angles + math.pi) % (2 * math.pi) - math.pi
    np.testing.assert_array_equal(_wrapped(angles).view(np.int64), expected.view(np.int64))
