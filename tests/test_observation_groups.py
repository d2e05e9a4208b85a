"""`observation.groups`: what each group of a side's last decoded action does now."""

import pytest
import torch
from pettingzoo.test import parallel_api_test

from swarm_marl import SwarmEngagement, swarm_engagement_v0
from swarm_marl.config import ConfigError, load_scenario
from swarm_marl.engine.observation import GROUP_FIELDS, observation_layout, observation_size
from swarm_marl.sides import HeuristicCommander

GROUPS = {"observation.groups": True}


def block(engine, side="commander"):
    where = observation_layout(engine.config)["own_groups"]
    return engine.last_observations[side][:, where].view(engine.num_envs, -1, len(GROUP_FIELDS))


def test_the_block_ends_the_vector_and_needs_the_extended_layout():
    cfg = load_scenario("paper_s1", GROUPS)
    where = observation_layout(cfg)["own_groups"]
    assert where.stop == observation_size(cfg) == observation_size(load_scenario("paper_s1")) + 35
    with pytest.raises(ConfigError, match="groups: needs layout extended"):
        load_scenario("paper_s1", {**GROUPS, "observation.layout": "paper"})


@pytest.mark.parametrize("backend", ["torch", "numba"])
def test_it_holds_the_moments_of_the_last_decodes_groups(backend):
    engine = SwarmEngagement("paper_s1", num_envs=3, seed=4, backend=backend, overrides=GROUPS)
    engine.observe()
    assert (block(engine) == 0).all()  # no decode yet in this episode
    heuristic = HeuristicCommander()
    engine.step(heuristic(engine))  # the step's own decode, not the one before it
    torch.testing.assert_close(block(engine)[..., 0].sum(1), torch.ones(3))
    for _ in range(2):
        engine.step(heuristic(engine))
    groups = block(engine)
    side, slots = engine.sides["commander"], engine.last_decoded["commander"].slots
    alive = side.alive.sum(1).float()
    for env in range(3):
        for slot in range(5):
            members = side.alive[env] & (slots[env] == slot)
            if not members.any():
                assert (groups[env, slot] == 0).all()
                continue
            state = side.state[env, members]
            assert groups[env, slot, 0] == pytest.approx(float(members.sum() / alive[env]))
            expected_x = state[:, 0].mean() / engine.config.map.width
            assert groups[env, slot, 1] == pytest.approx(float(expected_x), abs=1e-6)
            expected_v = state[:, 3].mean() / engine.config.dynamics.v_max
            assert groups[env, slot, 5] == pytest.approx(float(expected_v), abs=1e-6)
    torch.testing.assert_close(groups[..., 0].sum(1), torch.ones(3))
    assert (block(engine, "adversary") == 0).all()  # a scripted attacker has no groups
    engine.reset(env_ids=[1])
    engine.observe(env_ids=[1])
    assert (block(engine)[1] == 0).all() and (block(engine)[0] == groups[0]).all()


def test_both_backends_observe_the_same_groups():
    engines = [
        SwarmEngagement("paper_s1", num_envs=4, seed=7, backend=b, overrides=GROUPS)
        for b in ("torch", "numba")
    ]
    heuristic = HeuristicCommander()
    for engine in engines:
        engine.observe()
    for _ in range(4):
        actions = heuristic(engines[0])
        outs = [engine.step(actions) for engine in engines]
        torch.testing.assert_close(
            outs[0].observations["commander"], outs[1].observations["commander"], atol=1e-4, rtol=0
        )


def test_the_parallel_env_with_groups_passes_the_pettingzoo_checks():
    env = swarm_engagement_v0.parallel_env(scenario="paper_s1", overrides=GROUPS)
    parallel_api_test(env, num_cycles=60)


def test_the_torchrl_and_gymnasium_views_with_groups_pass_their_checkers():
    from gymnasium.utils.env_checker import check_env
    from torchrl.envs.utils import check_env_specs

    import swarm_marl
    from swarm_marl.views.gymnasium_env import CommanderEnv

    env = swarm_marl.make_torchrl_env(num_envs=2, overrides=GROUPS, seed=0)
    check_env_specs(env)
    assert env.observation_spec["commander", "observation"].shape[-1] == 98
    check_env(CommanderEnv(overrides=GROUPS), skip_render_check=True)
