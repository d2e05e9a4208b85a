"""Frozen policies and pools as drivers of either side, in the engine and every view."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from pettingzoo.test import parallel_api_test, parallel_seed_test

import swarm_marl
from swarm_marl.config import ConfigError, load_scenario
from swarm_marl.evaluation import play_episodes
from swarm_marl.sides.baselines import COMMANDERS
from swarm_marl.sides.drivers import PoolDriver
from swarm_marl.sides.policies import FrozenPolicy, parse_side_spec
from swarm_marl.sides.policy_files import load_policy_file, save_policy, state_dict_hash
from swarm_marl.train import load_run_config
from swarm_marl.train.builders import make_actor

SCENARIO = "paper_easy"
SMALL = {"name": "tiny", "network": {"features": 16, "hidden": [16]}}


def _policy(path: Path, side: str, seed: int) -> Path:
    """A randomly initialised (untrained) actor saved as a policy file of `side`."""
    torch.manual_seed(seed)
    config = load_run_config(
        "quick", "td3_small", ["agent.network.features=16", "agent.network.hidden=[16]"]
    )
    scenario = load_scenario(SCENARIO)
    actor = make_actor(config.agent, scenario, side)
    return save_policy(
        path, actor.module.state_dict(), config.agent.model_dump(), scenario.model_dump(), side
    )


@pytest.fixture(scope="module")
def policies(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("policies")
    return {
        "adversary_a": _policy(root / "adversary_a.pt", "adversary", 1),
        "adversary_b": _policy(root / "adversary_b.pt", "adversary", 2),
        "commander": _policy(root / "commander.pt", "commander", 3),
    }


def test_specs_are_parsed_with_clear_errors():
    assert str(parse_side_spec("policy:runs/x", "adversary")) == "policy:runs/x"
    assert parse_side_spec("external", "commander").kind == "external"
    with pytest.raises(ConfigError, match="is not a driver spec"):
        parse_side_spec("learned", "adversary")
    assert str(parse_side_spec("scripted:heuristic", "commander")) == "scripted:heuristic"
    with pytest.raises(ConfigError, match="expected one of scripted:heuristic, scripted:random"):
        parse_side_spec("scripted:direct", "commander")


@pytest.mark.parametrize("backend", ["numba", "torch"])
def test_the_heuristic_driver_plays_as_the_heuristic_commander_does(backend):
    """`commander="scripted:heuristic"` gives the trajectory of `HeuristicCommander`
    passed as the external commander's action, bit for bit."""
    kwargs = {"num_envs": 3, "seed": 7, "backend": backend, "adversary": "scripted:zigzag"}
    external = swarm_marl.SwarmEngagement("paper_s1", **kwargs)
    driven = swarm_marl.SwarmEngagement("paper_s1", commander="scripted:heuristic", **kwargs)
    assert driven.external_sides == ()
    heuristic = COMMANDERS["heuristic"]()
    for _ in range(30):
        expected = external.step(heuristic(external))
        out = driven.step()
        assert torch.equal(out.reward, expected.reward)
    for side in ("commander", "adversary"):
        assert torch.equal(driven.sides[side].state, external.sides[side].state)


def test_the_random_commander_driver_is_per_environment_and_resumes_exactly():
    def engine(num_envs: int, seed: int = 4) -> swarm_marl.SwarmEngagement:
        return swarm_marl.SwarmEngagement(
            SCENARIO, num_envs=num_envs, seed=seed, commander="scripted:random"
        )

    first, reseeded = engine(2), engine(2, seed=5)
    first.step(), reseeded.step()
    assert not torch.equal(
        first.last_decoded["commander"].controls, reseeded.last_decoded["commander"].controls
    )

    wide, narrow = engine(5), engine(2)
    for _ in range(3):
        wide.step(), narrow.step()
    assert torch.equal(wide.sides["commander"].state[:2], narrow.sides["commander"].state)
    saved = wide.state_dict()
    after = [wide.step().reward for _ in range(4)]
    restored = engine(5)
    restored.load_state_dict(saved)
    assert all(torch.equal(restored.step().reward, reward) for reward in after)
    assert torch.equal(restored.sides["commander"].state, wide.sides["commander"].state)


def test_a_scripted_commander_leaves_the_adversary_as_the_only_agent():
    env = swarm_marl.parallel_env(
        scenario=SCENARIO, commander="scripted:heuristic", adversary="external"
    )
    assert env.possible_agents == ["adversary_0"]
    parallel_api_test(env, num_cycles=20)


def test_policy_adversary_passes_the_pettingzoo_checkers(policies):
    spec = f"policy:{policies['adversary_a']}"
    parallel_api_test(swarm_marl.parallel_env(scenario=SCENARIO, adversary=spec), num_cycles=30)
    parallel_seed_test(lambda: swarm_marl.parallel_env(scenario=SCENARIO, adversary=spec))


def test_policy_commander_leaves_the_adversary_as_the_only_agent(policies):
    env = swarm_marl.parallel_env(
        scenario=SCENARIO, commander=f"policy:{policies['commander']}", adversary="external"
    )
    assert env.possible_agents == ["adversary_0"]
    parallel_api_test(env, num_cycles=20)
    with pytest.raises(ConfigError, match="at least one side must be 'external'"):
        swarm_marl.parallel_env(scenario=SCENARIO, commander=f"policy:{policies['commander']}")


def test_a_policy_of_the_wrong_side_or_shape_is_refused(policies):
    with pytest.raises(ConfigError, match="is a commander policy"):
        swarm_marl.SwarmEngagement(SCENARIO, adversary=f"policy:{policies['commander']}")
    with pytest.raises(ConfigError, match="expects observations of"):
        swarm_marl.SwarmEngagement(
            SCENARIO,
            adversary=f"policy:{policies['adversary_a']}",
            overrides=["observation.layout=paper"],
        )


def test_a_frozen_opponent_has_no_gradients_and_does_not_change(policies):
    opponent = FrozenPolicy.load(policies["adversary_a"])
    assert not any(p.requires_grad for p in opponent.network.parameters())
    before = state_dict_hash(opponent.network.state_dict())
    engine = swarm_marl.SwarmEngagement(
        SCENARIO, num_envs=4, seed=0, adversary=f"policy:{policies['adversary_a']}"
    )
    play_episodes(engine, COMMANDERS["heuristic"](seed=0))
    driver = engine.drivers["adversary"]
    assert state_dict_hash(driver.policy.network.state_dict()) == before
    assert before == load_policy_file(policies["adversary_a"])["sha256"]


def test_two_frozen_policies_play_the_same_episodes_twice(policies):
    def play() -> torch.Tensor:
        engine = swarm_marl.SwarmEngagement(
            SCENARIO,
            num_envs=6,
            seed=5,
            commander=f"policy:{policies['commander']}",
            adversary=f"policy:{policies['adversary_a']}",
        )
        return play_episodes(engine).returns

    assert torch.equal(play(), play())


def _pool(folder: Path, policies, weights: dict[str, float]) -> Path:
    folder.mkdir()
    for name in ("adversary_a", "adversary_b"):
        (folder / f"{name}.pt").write_bytes(policies[name].read_bytes())
    (folder / "mixture.json").write_text(json.dumps({"members": weights}))
    return folder


def test_pool_draws_one_member_per_environment_independently_of_the_batch(policies, tmp_path):
    weights = {"adversary_a.pt": 1.0, "adversary_b.pt": 1.0, "scripted:direct": 1.0}
    pool = f"pool:{_pool(tmp_path / 'pool', policies, weights)}"
    wide = swarm_marl.SwarmEngagement(SCENARIO, num_envs=24, seed=9, adversary=pool)
    driver = wide.drivers["adversary"]
    assert isinstance(driver, PoolDriver)
    assert set(driver.member_of.tolist()) == {0, 1, 2}  # 24 draws cover three members
    narrow = swarm_marl.SwarmEngagement(SCENARIO, num_envs=3, seed=9, adversary=pool)
    assert torch.equal(narrow.drivers["adversary"].member_of, driver.member_of[:3])
    commander = COMMANDERS["heuristic"](seed=0)
    figures_wide = play_episodes(wide, commander)
    figures_narrow = play_episodes(narrow, COMMANDERS["heuristic"](seed=0))
    assert torch.allclose(figures_wide.returns[:3], figures_narrow.returns)
    assert len(driver.cache) <= 2  # one module per learned member in use, never more


def test_pool_loads_only_members_in_use_and_rejects_empty_weights(policies, tmp_path):
    pool = _pool(tmp_path / "only_b", policies, {"adversary_a.pt": 0.0, "adversary_b.pt": 1.0})
    engine = swarm_marl.SwarmEngagement(SCENARIO, num_envs=4, seed=1, adversary=f"pool:{pool}")
    engine.step(torch.zeros(4, engine.action_size))
    cache = engine.drivers["adversary"].cache
    assert len(cache) == 1 and all("adversary_b" in path for path in cache._loaded)
    empty = _pool(tmp_path / "empty", policies, {"adversary_a.pt": 0.0})
    with pytest.raises(ConfigError, match="no member with a positive weight"):
        swarm_marl.SwarmEngagement(SCENARIO, adversary=f"pool:{empty}")


def test_torchrl_env_acts_only_for_external_sides(policies):
    env = swarm_marl.make_torchrl_env(
        SCENARIO,
        num_envs=3,
        seed=0,
        commander=f"policy:{policies['commander']}",
        adversary="external",
    )
    assert env.acting_sides == ("adversary",)
    rollout = env.rollout(3)
    assert ("next", "adversary", "reward") in rollout.keys(True)
    assert "commander" not in rollout


def test_gymnasium_view_plays_against_a_policy_adversary(policies):
    import gymnasium

    env = gymnasium.make(
        "swarm_marl/Commander-v0", scenario=SCENARIO, adversary=f"policy:{policies['adversary_a']}"
    )
    observation, _ = env.reset(seed=0)
    observation, reward, *_ = env.step(np.zeros(env.action_space.shape, np.float32))
    assert np.isfinite(observation).all() and np.isfinite(reward)
