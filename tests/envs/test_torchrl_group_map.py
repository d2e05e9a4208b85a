"""`group_map` of the native TorchRL env: what TorchRL's multi-agent recipes loop over.

TorchRL's `PettingZooWrapper` and `VmasEnv` expose `env.group_map` (group name -> agent
names), and its multi-agent tutorials build one module per group from it
(`for group, agents in env.group_map.items()`). The native env must report the same
groups as `PettingZooWrapper` over the parallel view of the same engagement.
"""

import pytest
import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.envs import PettingZooWrapper, RewardSum, TransformedEnv
from torchrl.envs.utils import MarlGroupMapType
from torchrl.modules import MultiAgentMLP, ProbabilisticActor, TanhDelta

import swarm_marl

EXPECTED = {
    None: {"commander": ["commander_0"]},
    "external": {"commander": ["commander_0"], "adversary": ["adversary_0"]},
}


@pytest.mark.parametrize("adversary", [None, "external"])
def test_group_map_is_the_pettingzoo_wrappers(adversary):
    env = swarm_marl.make_torchrl_env(scenario="paper_s1", num_envs=2, adversary=adversary, seed=0)
    parallel = swarm_marl.parallel_env(scenario="paper_s1", adversary=adversary)
    wrapper = PettingZooWrapper(parallel)  # its default for parallel envs: "name_i" -> "name"
    assert env.group_map == EXPECTED[adversary]
    assert env.group_map == wrapper.group_map
    assert list(env.group_map) == list(wrapper.group_map)  # in the same order
    assert list(env.group_map) == list(env.full_action_spec.keys())  # the env's spec groups
    # the same grouping given explicitly: the wrapper's groups hold the same entries
    explicit = PettingZooWrapper(
        swarm_marl.parallel_env(scenario="paper_s1", adversary=adversary),
        group_map=env.group_map,
        categorical_actions=False,
    )
    assert explicit.group_map == env.group_map
    for group in env.group_map:
        for key in ("observation", "action"):
            ours = env.full_observation_spec_unbatched if key == "observation" else None
            ours = ours if ours is not None else env.full_action_spec_unbatched
            theirs = explicit.full_observation_spec if key == "observation" else None
            theirs = theirs if theirs is not None else explicit.full_action_spec
            assert ours[group, key].shape == theirs[group, key].shape


def test_all_in_one_group_names_a_different_grouping():
    """TorchRL's ALL_IN_ONE_GROUP puts both sides in "agents"; the native env keeps one
    group per side (their observations and rewards have different meanings)."""
    parallel = swarm_marl.parallel_env(scenario="paper_s1", adversary="external")
    wrapper = PettingZooWrapper(parallel, group_map=MarlGroupMapType.ALL_IN_ONE_GROUP)
    assert wrapper.group_map == {"agents": ["commander_0", "adversary_0"]}
    env = swarm_marl.make_torchrl_env(scenario="paper_s1", num_envs=1, adversary="external")
    assert sorted(a for agents in env.group_map.values() for a in agents) == sorted(
        wrapper.group_map["agents"]
    )


def test_group_map_is_a_fresh_dict_of_lists():
    env = swarm_marl.make_torchrl_env(scenario="paper_s1", num_envs=1, adversary="external")
    group_map = env.group_map
    assert type(group_map) is dict
    assert all(
        type(agents) is list and all(type(a) is str for a in agents)
        for agents in group_map.values()
    )
    group_map["commander"].append("intruder")  # a caller's change does not reach the env
    assert env.group_map == EXPECTED["external"]


def test_tutorial_loop_over_group_map_builds_and_runs_one_policy_per_group():
    """The recipe of TorchRL's competitive multi-agent DDPG tutorial, on the native env
    (its rollout runs outside `torch.no_grad()`: the actions carry grad)."""
    base = swarm_marl.make_torchrl_env(
        scenario="paper_s1", num_envs=3, adversary="external", seed=0
    )
    env = TransformedEnv(
        base,
        RewardSum(
            in_keys=base.reward_keys,
            reset_keys=["_reset"] * len(base.group_map.keys()),
        ),
    )
    torch.manual_seed(0)
    policy_modules = {}
    for group, agents in env.group_map.items():
        observation = env.observation_spec[group, "observation"]
        action = env.full_action_spec[group, "action"]
        assert observation.shape[-2] == action.shape[-2] == len(agents)  # the agent axis
        net = MultiAgentMLP(
            n_agent_inputs=observation.shape[-1],
            n_agent_outputs=action.shape[-1],
            n_agents=len(agents),
            centralised=False,
            share_params=True,
            depth=1,
            num_cells=16,
            activation_class=torch.nn.Tanh,
        )
        policy_modules[group] = TensorDictModule(
            net, in_keys=[(group, "observation")], out_keys=[(group, "param")]
        )
    policies = {}
    for group, _agents in env.group_map.items():
        spec = env.full_action_spec_unbatched[group, "action"]
        policies[group] = ProbabilisticActor(
            module=policy_modules[group],
            spec=spec,
            in_keys=[(group, "param")],
            out_keys=[(group, "action")],
            distribution_class=TanhDelta,
            distribution_kwargs={"low": spec.space.low, "high": spec.space.high},
            return_log_prob=False,
        )
    rollout = env.rollout(5, policy=TensorDictSequential(*policies.values()))
    assert rollout.batch_size == torch.Size([3, 5])
    for group, agents in env.group_map.items():
        assert rollout[group, "action"].shape == (3, 5, len(agents), 21)
        assert rollout["next", group, "episode_reward"].shape == (3, 5, len(agents), 1)
    torch.testing.assert_close(
        rollout["next", "adversary", "episode_reward"],
        -rollout["next", "commander", "episode_reward"],
    )
