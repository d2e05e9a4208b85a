"""Dynamics against the paper's closed-form arc (computed independently in float64)."""

import math

import numpy as np
import pytest
import torch

from swarm_marl.config import DynamicsConfig
from swarm_marl.core.dynamics import clip_controls, rollout, wrap_angle

LIMITS = DynamicsConfig()


def reference_step(state, control, limits=LIMITS):
    """Paper Eq. (transition) for one substep, float64, with the explicit v/ω form."""
    x, y, theta, v, w = state
    dt = limits.dt
    u_v = np.clip(control[0], -limits.u_v_max, limits.u_v_max)
    u_w = np.clip(control[1], -limits.u_omega_max, limits.u_omega_max)
    v = np.clip(v + u_v * dt, limits.v_min, limits.v_max)
    w = np.clip(w + u_w * dt, -limits.omega_max, limits.omega_max)
    if abs(w) > 1e-9:
        x = x - v / w * math.sin(theta) + v / w * math.sin(theta + w * dt)
        y = y + v / w * math.cos(theta) - v / w * math.cos(theta + w * dt)
    else:
        x, y = x + v * dt * math.cos(theta), y + v * dt * math.sin(theta)
    return np.array([x, y, theta + w * dt, v, w])


def reference_rollout(state, control, limits=LIMITS):
    states = [np.asarray(state, dtype=np.float64)]
    for _ in range(limits.substeps):
        states.append(reference_step(states[-1], control, limits))
    return np.stack(states)


def random_states(n, seed):
    gen = np.random.default_rng(seed)
    state = np.stack(
        [
            gen.uniform(-2000, 2000, n),
            gen.uniform(-2000, 2000, n),
            gen.uniform(-math.pi, math.pi, n),
            gen.uniform(LIMITS.v_min, LIMITS.v_max, n),
            gen.uniform(-LIMITS.omega_max, LIMITS.omega_max, n),
        ],
        axis=-1,
    )
    control = np.stack(
        [gen.uniform(-150, 150, n), gen.uniform(-1.0, 1.0, n)], axis=-1
    )  # beyond the bounds on purpose: clipping is part of the model
    return state, control


def test_rollout_matches_closed_form_arc_at_every_substep():
    state, control = random_states(64, seed=0)
    path = rollout(
        torch.tensor(state, dtype=torch.float32)[None],
        torch.tensor(control, dtype=torch.float32)[None],
        LIMITS,
    )
    for i in range(len(state)):
        ref = reference_rollout(state[i], control[i])
        np.testing.assert_allclose(path.x[0, i].numpy(), ref[:, 0], atol=2e-3 * 300, rtol=0)
        np.testing.assert_allclose(path.y[0, i].numpy(), ref[:, 1], atol=2e-3 * 300, rtol=0)
        final = path.final[0, i].numpy()
        assert final[3] == pytest.approx(ref[-1, 3], abs=1e-3)
        assert final[4] == pytest.approx(ref[-1, 4], abs=1e-5)
        heading_error = wrap_angle(torch.tensor(final[2] - ref[-1, 2])).item()
        assert abs(heading_error) < 1e-4


def test_position_error_is_float32_small():
    state, control = random_states(256, seed=1)
    path = rollout(torch.tensor(state)[None].float(), torch.tensor(control)[None].float(), LIMITS)
    worst = 0.0
    for i in range(len(state)):
        ref = reference_rollout(state[i], control[i])
        err = np.hypot(path.x[0, i].numpy() - ref[:, 0], path.y[0, i].numpy() - ref[:, 1])
        worst = max(worst, err.max())
    assert worst < 0.05  # metres, on positions of order 2 km


@pytest.mark.parametrize("omega", [0.0, 1e-9, -1e-7, 1e-5])
def test_tiny_turn_rate_is_the_straight_line(omega):
    state = torch.tensor([[[10.0, -5.0, 0.7, 200.0, omega]]])
    path = rollout(state, torch.zeros(1, 1, 2), LIMITS)
    assert torch.isfinite(path.x).all() and torch.isfinite(path.y).all()
    t = torch.arange(LIMITS.substeps + 1) * LIMITS.dt
    expected_x = 10.0 + 200.0 * t * math.cos(0.7)
    expected_y = -5.0 + 200.0 * t * math.sin(0.7)
    torch.testing.assert_close(path.x[0, 0], expected_x, atol=1e-2, rtol=0)
    torch.testing.assert_close(path.y[0, 0], expected_y, atol=1e-2, rtol=0)


def test_speed_and_turn_rate_are_clipped_to_limits():
    state = torch.tensor([[[0, 0, 0, 290.0, 0.6], [0, 0, 0, 35.0, -0.6]]])
    controls = torch.tensor([[[1e4, 1e4], [-1e4, -1e4]]])
    final = rollout(state, controls, LIMITS).final[0]
    assert final[0, 3] == pytest.approx(LIMITS.v_max)
    assert final[0, 4] == pytest.approx(LIMITS.omega_max)
    assert final[1, 3] == pytest.approx(LIMITS.v_min)
    assert final[1, 4] == pytest.approx(-LIMITS.omega_max)


def test_controls_beyond_bounds_act_as_the_bound():
    controls = torch.tensor([[[500.0, -3.0], [-50.0, 0.1]]])
    clipped = clip_controls(controls, LIMITS)
    assert clipped[0, 0].tolist() == pytest.approx([LIMITS.u_v_max, -LIMITS.u_omega_max])
    assert clipped[0, 1].tolist() == pytest.approx([-50.0, 0.1])
    state = torch.tensor([[[0, 0, 0, 100.0, 0.0], [0, 0, 1.0, 100.0, 0.0]]])
    a, b = rollout(state, controls, LIMITS), rollout(state, clipped, LIMITS)
    assert torch.equal(a.x, b.x) and torch.equal(a.final, b.final)


def test_all_substeps_at_once_equals_iterating_single_substeps():
    state, control = random_states(32, seed=2)
    state_t = torch.tensor(state, dtype=torch.float64)[None]
    control_t = torch.tensor(control, dtype=torch.float64)[None]
    one = DynamicsConfig(substeps=1)
    current = state_t
    for _ in range(LIMITS.substeps):
        current = rollout(current, control_t, one).final
    together = rollout(state_t, control_t, LIMITS).final
    torch.testing.assert_close(together[..., :2], current[..., :2], atol=1e-6, rtol=0)
    torch.testing.assert_close(together[..., 3:], current[..., 3:], atol=1e-9, rtol=0)
    heading = wrap_angle(together[..., 2] - current[..., 2])
    assert heading.abs().max() < 1e-9


def test_speed_bound_is_respected_by_every_substep():
    state, control = random_states(128, seed=3)
    path = rollout(torch.tensor(state)[None].float(), torch.tensor(control)[None].float(), LIMITS)
    step = torch.hypot(path.x.diff(dim=-1), path.y.diff(dim=-1))
    assert (step <= LIMITS.v_max * LIMITS.dt + 1e-3).all()


@pytest.mark.parametrize("limits", [LIMITS, DynamicsConfig(omega_max=2.0, u_omega_max=3.0)])
def test_deviation_bound_holds_for_every_substep_and_is_not_vacuous(limits):
    """The reference arc (float64) never strays further from the straight path than the bound."""
    state, control = random_states(512, seed=5)
    state[:, 4] = np.clip(state[:, 4], -limits.omega_max, limits.omega_max)
    state[:64, 4], control[:64] = 0.0, 0.0  # straight, uniform flight: bound 0
    path = rollout(torch.tensor(state)[None].float(), torch.tensor(control)[None].float(), limits)
    bound = path.deviation[0].double().numpy()
    frac = np.linspace(0.0, 1.0, limits.substeps + 1)[:, None]
    worst = []
    for unit in range(len(state)):
        xy = reference_rollout(state[unit], control[unit], limits)[:, :2]
        straight = xy[0] + frac * (xy[-1] - xy[0])
        worst.append(np.linalg.norm(xy - straight, axis=-1).max())
    worst = np.asarray(worst)
    assert (worst <= bound + 1e-6).all()
    assert np.allclose(bound[:64], 0.0) and np.allclose(worst[:64], 0.0, atol=1e-6)
    ratio = np.median(bound[64:] / np.maximum(worst[64:], 1e-9))
    assert ratio < 3  # tight enough to filter pairs (measured: about 1.7-1.9)
