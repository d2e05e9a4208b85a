"""Scripted strategies: registry, bounds, determinism, behaviour, user extension."""

import math

import pytest
import torch

from swarm_marl import SwarmEngagement
from swarm_marl.adversaries import (
    AttackStrategy,
    StrategyParams,
    available_strategies,
    heading_towards,
    register_strategy,
    steer,
)
from swarm_marl.paths import available_names

BUILT_IN = ["direct", "spread", "waves", "clustered", "evasive", "zigzag"]


def test_built_in_strategies_are_registered():
    assert set(BUILT_IN) <= set(available_strategies())


def engine_with(strategy, scenario="paper_s1", num_envs=3, seed=0):
    return SwarmEngagement(scenario, num_envs=num_envs, seed=seed, adversary_strategy=strategy)


@pytest.mark.parametrize("scenario", available_names("envs"))
@pytest.mark.parametrize("strategy", BUILT_IN)
def test_controls_are_finite_within_bounds_and_deterministic(strategy, scenario):
    a, b = engine_with(strategy, scenario), engine_with(strategy, scenario)
    limits = a.config.dynamics
    bound = torch.tensor([limits.u_v_max, limits.u_omega_max])
    for _ in range(6):
        ca, cb = a.scripted_adversary_controls(), b.scripted_adversary_controls()
        assert ca.shape == (3, a.num_adversary_units, 2)
        assert torch.isfinite(ca).all()
        assert (ca.abs() <= bound + 1e-5).all()
        assert torch.equal(ca, cb)
        a.step_controls(a.zero_controls())
        b.step_controls(b.zero_controls())


def mean_distance_to_asset(engine):
    distance = (engine.adversary_state[..., :2] - engine.asset).norm(dim=-1)
    return distance[engine.adversary_alive].mean().item()


@pytest.mark.parametrize("strategy", ["direct", "spread", "waves", "clustered", "zigzag"])
def test_attackers_close_on_the_asset(strategy):
    engine = engine_with(strategy)
    engine.commander_alive[:] = False  # no defenders: pure approach
    start = mean_distance_to_asset(engine)
    for _ in range(8):
        engine.step_controls(engine.zero_controls())
    assert mean_distance_to_asset(engine) < start - 500


def test_direct_turns_units_toward_the_asset():
    engine = engine_with("direct", "paper_easy")
    engine.commander_alive[:] = False
    engine.adversary_state[..., 2] = 0.0  # all facing away from the asset (east)
    for _ in range(8):
        engine.step_controls(engine.zero_controls())
    heading = engine.adversary_state[..., 2]
    wanted = heading_towards(engine.adversary_state[..., :2], engine.asset)
    error = torch.remainder(heading - wanted + math.pi, 2 * math.pi) - math.pi
    assert error.abs().median() < 0.3


def test_waves_hold_the_second_wave_back():
    engine = engine_with("waves", "paper_s2")
    engine.commander_alive[:] = False
    engine.step_controls(engine.zero_controls())
    speed = engine.adversary_state[..., 3]
    group = engine.adversary_spawn.group_id
    assert speed[:, group == 0].mean() > speed[:, group == 1].mean() + 50


def test_spread_widens_the_front_clustered_tightens_it():
    def lateral_spread(strategy):
        engine = engine_with(strategy, "paper_s2", num_envs=4)
        engine.commander_alive[:] = False
        spread = [engine.adversary_state[..., 1].std(dim=1).mean().item()]
        for _ in range(10):
            engine.step_controls(engine.zero_controls())
        return spread[0], engine.adversary_state[..., 1].std(dim=1).mean().item()

    spread_start, spread_end = lateral_spread("spread")
    clustered_start, clustered_end = lateral_spread("clustered")
    assert spread_end > 2 * spread_start
    assert clustered_end < 0.5 * clustered_start
    assert spread_end > 3 * clustered_end


def test_evasive_turns_away_from_a_defender_ahead():
    def lateral_offset(strategy):
        scenario = "paper_s1"
        engine = engine_with(strategy, scenario, num_envs=1)
        engine.adversary_state[0, :, :] = torch.tensor([0.0, 0.0, math.pi, 150.0, 0.0])
        engine.adversary_alive[0, 1:] = False
        engine.commander_state[0, :, :] = torch.tensor([-400.0, -30.0, 0.0, 30.0, 0.0])
        engine.commander_alive[0, 1:] = False
        for _ in range(2):
            engine.step_controls(engine.zero_controls())
        return engine.adversary_state[0, 0, 1].item()

    assert lateral_offset("evasive") > lateral_offset("direct") + 20


def test_zigzag_phase_comes_from_the_seed():
    a, b, c = (
        engine_with("zigzag", seed=1),
        engine_with("zigzag", seed=1),
        engine_with("zigzag", seed=2),
    )
    assert torch.equal(a.strategy.phase, b.strategy.phase)
    assert not torch.equal(a.strategy.phase, c.strategy.phase)


class HoldParams(StrategyParams):
    speed: float = 40.0


@register_strategy("test_hold_course", overwrite=True)
class HoldCourse(AttackStrategy):
    """Keep the current heading at a fixed speed (a user-defined strategy)."""

    Params = HoldParams

    def controls(self, view, rng):
        return steer(view.own, view.own[..., 2], self.params.speed, view.limits)


def test_a_user_registered_strategy_runs_in_the_engine():
    assert "test_hold_course" in available_strategies()
    engine = SwarmEngagement(
        "paper_s1",
        num_envs=2,
        seed=0,
        overrides={"adversary.strategy": {"name": "test_hold_course", "params": {"speed": 35.0}}},
    )
    heading = engine.adversary_state[..., 2].clone()
    for _ in range(3):
        engine.step_controls(engine.zero_controls())
    assert isinstance(engine.strategy, HoldCourse)
    assert engine.strategy.params.speed == 35.0
    alive = engine.adversary_alive
    assert (engine.adversary_state[..., 3][alive] < 60).all()
    assert torch.allclose(engine.adversary_state[..., 2][alive], heading[alive], atol=0.05)


def test_registering_twice_or_a_non_strategy_is_an_error():
    with pytest.raises(ValueError, match="already registered"):
        register_strategy("direct")(HoldCourse)
    with pytest.raises(TypeError, match="is not an AttackStrategy"):
        register_strategy("not_a_strategy")(object)
