"""Contacts, kills, leaks: hand-built encounters with known outcomes."""

import math

import numpy as np
import pytest
import torch

from swarm_marl import SwarmEngagement
from swarm_marl.config import DynamicsConfig
from swarm_marl.core import BatchRandom, rollout
from swarm_marl.core.engagement import find_contacts, segment_closest_sq
from tests.conftest import duel_scenario

V_MAX = DynamicsConfig().v_max


def place(engine, commander, adversary):
    """Overwrite env 0's unit states with lists of [x, y, θ, v, ω]."""
    engine.commander_state[0, : len(commander)] = torch.tensor(commander)
    engine.adversary_state[0, : len(adversary)] = torch.tensor(adversary)


def still(engine):
    return engine.zero_controls("commander"), engine.zero_controls("adversary")


def head_on(lateral):
    """Both units at 300 m/s, closing 60 m per substep, boundaries straddling the pass."""
    engine = SwarmEngagement(duel_scenario(), seed=0)
    place(engine, [[0.0, 0.0, 0.0, V_MAX, 0.0]], [[330.0, lateral, math.pi, V_MAX, 0.0]])
    return engine


def test_head_on_pass_at_max_speed_is_a_hit_without_any_close_substep_boundary():
    engine = head_on(lateral=25.0)
    path_c = rollout(engine.commander_state, *still(engine)[:1], engine.config.dynamics)
    path_a = rollout(engine.adversary_state, still(engine)[1], engine.config.dynamics)
    gaps = torch.hypot(path_a.x - path_c.x, path_a.y - path_c.y)
    assert gaps.min() > 35.0  # an end-of-substep check would miss this pass
    out = engine.step_controls(*still(engine))
    assert out.counters["eliminated"].item() == 1
    assert out.terminated.item()
    assert out.reward.item() == pytest.approx(1.0)


@pytest.mark.parametrize(("lateral", "hit"), [(29.0, True), (31.0, False)])
def test_impact_distance_is_the_threshold(lateral, hit):
    engine = head_on(lateral)
    out = engine.step_controls(*still(engine))
    assert out.counters["eliminated"].item() == int(hit)


def test_kill_probability_zero_never_kills():
    engine = SwarmEngagement(duel_scenario(engagement={"kill_probability": 0.0}), seed=0)
    place(engine, [[0.0, 0.0, 0.0, V_MAX, 0.0]], [[330.0, 0.0, math.pi, V_MAX, 0.0]])
    assert engine.step_controls(*still(engine)).counters["eliminated"].item() == 0


def test_kill_probability_is_honoured_on_average():
    scenario = duel_scenario(engagement={"kill_probability": 0.3})
    engine = SwarmEngagement(scenario, num_envs=2000, seed=4)
    engine.commander_state[:, 0] = torch.tensor([0.0, 0.0, 0.0, V_MAX, 0.0])
    engine.adversary_state[:, 0] = torch.tensor([84.0, 0.0, math.pi, V_MAX, 0.0])
    # closing 60 m per substep: gaps 84 -> 24 -> -36, so exactly two substeps are contacts
    kills = engine.step_controls(*still(engine)).counters["eliminated"].float().mean().item()
    assert abs(kills - (1 - 0.7**2)) < 0.04  # 3.5 standard errors at 2000 trials


@pytest.mark.parametrize(
    ("expend", "eliminated", "lost"), [(True, 1, 1), (False, 2, 0)], ids=["expend", "keep"]
)
def test_one_interceptor_meeting_two_attackers(expend, eliminated, lost):
    """Expended interceptors make one kill and are consumed; others kill all they meet."""
    scenario = duel_scenario(engagement={"expend_interceptors": expend})
    scenario["adversary"]["spawn"][0]["count"] = 2
    engine = SwarmEngagement(scenario, seed=0)
    place(
        engine,
        [[0.0, 0.0, 0.0, V_MAX, 0.0]],
        [[330.0, 10.0, math.pi, V_MAX, 0.0], [330.0, -10.0, math.pi, V_MAX, 0.0]],
    )
    out = engine.step_controls(*still(engine))
    assert out.counters["eliminated"].item() == eliminated
    assert out.counters["commander_expended"].item() == lost
    assert out.counters["lost"].item() == lost
    assert out.terminated.item()  # a side is gone either way


def test_adversary_lethality_destroys_the_defender():
    engine = SwarmEngagement(
        duel_scenario(engagement={"adversary_lethality": 1.0, "kill_probability": 0.0}), seed=0
    )
    place(engine, [[0.0, 0.0, 0.0, V_MAX, 0.0]], [[330.0, 0.0, math.pi, V_MAX, 0.0]])
    out = engine.step_controls(*still(engine))
    assert out.counters["commander_destroyed"].item() == 1
    assert out.counters["eliminated"].item() == 0
    assert out.terminated.item()


def test_superiority_bonus_needs_two_defenders_in_contact():
    scenario = duel_scenario()
    scenario["commander"]["spawn"][0]["count"] = 2
    engine = SwarmEngagement(scenario, seed=0)
    place(
        engine,
        [[0.0, 5.0, 0.0, V_MAX, 0.0], [0.0, -5.0, 0.0, V_MAX, 0.0]],
        [[330.0, 0.0, math.pi, V_MAX, 0.0]],
    )
    out = engine.step_controls(*still(engine))
    assert out.counters["eliminated"].item() == 1
    assert out.counters["superiority_kills"].item() == 1
    assert out.reward_terms["superiority"].item() == pytest.approx(0.5)
    assert out.reward.item() == pytest.approx(1.5)


def test_single_defender_kill_earns_no_superiority_bonus():
    engine = head_on(lateral=0.0)
    out = engine.step_controls(*still(engine))
    assert out.counters["superiority_kills"].item() == 0


def test_leak_at_the_asset_is_counted_and_penalised():
    engine = SwarmEngagement(duel_scenario(), seed=0)
    # adversary 200 m east of the asset (radius 100), flying west at 150 m/s
    place(engine, [[3000.0, 3000.0, 0.0, 100.0, 0.0]], [[-3800.0, 0.0, math.pi, 150.0, 0.0]])
    out = engine.step_controls(*still(engine))
    assert out.counters["leaked"].item() == 1
    assert out.reward_terms["leak"].item() == pytest.approx(-1.0)
    assert not engine.adversary_alive[0, 0]
    assert out.terminated.item()


def test_interception_comes_before_a_leak_in_the_same_substep():
    engine = SwarmEngagement(duel_scenario(), seed=0)
    place(engine, [[-3850.0, 0.0, math.pi, 30.0, 0.0]], [[-3800.0, 0.0, math.pi, 150.0, 0.0]])
    out = engine.step_controls(*still(engine))
    assert out.counters["eliminated"].item() == 1
    assert out.counters["leaked"].item() == 0


def test_units_leaving_the_map_are_removed_and_counted():
    engine = SwarmEngagement(duel_scenario(), seed=0)
    edge = 5000.0 + engine.config.map.out_of_bounds_margin - 10.0
    place(engine, [[edge, 0.0, 0.0, 100.0, 0.0]], [[0.0, 4000.0, math.pi, 100.0, 0.0]])
    out = engine.step_controls(*still(engine))
    assert out.counters["commander_exited"].item() == 1
    assert out.counters["lost"].item() == 1
    assert not engine.commander_alive[0, 0]


def test_dead_units_make_no_contacts():
    engine = head_on(lateral=0.0)
    engine.commander_alive[0, 0] = False
    out = engine.step_controls(*still(engine))
    assert out.counters["eliminated"].item() == 0


def test_segment_closest_approach_matches_dense_sampling():
    gen = np.random.default_rng(0)
    start = gen.uniform(-100, 100, (500, 2))
    end = gen.uniform(-100, 100, (500, 2))
    xs = torch.tensor(np.stack([start[:, 0], end[:, 0]], -1))
    ys = torch.tensor(np.stack([start[:, 1], end[:, 1]], -1))
    ours = segment_closest_sq(xs, ys)[:, 0].numpy()
    t = np.linspace(0, 1, 20001)[None, :, None]
    points = start[:, None] + t * (end - start)[:, None]
    sampled = (points**2).sum(-1).min(-1)
    np.testing.assert_allclose(ours, sampled, rtol=1e-3, atol=1e-3)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pruned_contact_search_finds_exactly_the_brute_force_contacts(seed):
    """The broad phase must be conservative: compare with checking every pair."""
    gen = torch.Generator().manual_seed(seed)
    limits = DynamicsConfig()
    num_envs, num_adv, num_com = 6, 30, 40

    def swarm(n):
        state = torch.rand(num_envs, n, 5, generator=gen)
        low = torch.tensor([-300.0, -300.0, -math.pi, limits.v_min, -limits.omega_max])
        high = torch.tensor([300.0, 300.0, math.pi, limits.v_max, limits.omega_max])
        controls = (torch.rand(num_envs, n, 2, generator=gen) * 2 - 1) * torch.tensor(
            [limits.u_v_max, limits.u_omega_max]
        )
        return rollout(low + state * (high - low), controls, limits)

    path_a, path_c = swarm(num_adv), swarm(num_com)
    alive_a = torch.rand(num_envs, num_adv, generator=gen) > 0.2
    alive_c = torch.rand(num_envs, num_com, generator=gen) > 0.2
    alive_a[5] = False  # an environment with no adversary left
    found = find_contacts(path_a, path_c, alive_a, alive_c, 30.0)
    ours = set(zip(*(t.tolist() for t in found[:4]), strict=True))

    rel_x = path_a.x[:, :, None] - path_c.x[:, None]
    rel_y = path_a.y[:, :, None] - path_c.y[:, None]
    close = segment_closest_sq(rel_x, rel_y) <= 30.0**2  # (B, Na, Nc, K)
    close &= (alive_a[:, :, None] & alive_c[:, None, :])[..., None]
    brute = set(map(tuple, torch.nonzero(close).tolist()))
    assert len(brute) > 50  # the test exercises many contacts
    assert ours == brute


def test_contact_draws_are_reproducible_per_seed():
    def run(seed):
        scenario = duel_scenario(engagement={"kill_probability": 0.5})
        engine = SwarmEngagement(scenario, num_envs=64, seed=seed)
        engine.commander_state[:, 0] = torch.tensor([0.0, 0.0, 0.0, V_MAX, 0.0])
        engine.adversary_state[:, 0] = torch.tensor([330.0, 0.0, math.pi, V_MAX, 0.0])
        return engine.step_controls(*still(engine)).counters["eliminated"]

    assert torch.equal(run(1), run(1))
    assert not torch.equal(run(1), run(2))


def test_batch_random_is_used_not_global_torch_rng():
    torch.manual_seed(0)
    engine = SwarmEngagement(duel_scenario(), seed=3)
    first = engine.commander_state.clone()
    torch.manual_seed(12345)
    engine.reset(seed=3)
    assert torch.equal(first, engine.commander_state)
    assert isinstance(engine.engagement_rng, BatchRandom)
