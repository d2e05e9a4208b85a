"""The engine's read and reset methods for its clients (views, render, baselines)."""

import copy
import dataclasses

import pytest
import torch
from tensordict import TensorDict

from swarm_marl import SwarmEngagement
from swarm_marl.stats import get_backend
from swarm_marl.views.torchrl_env import make_torchrl_env


def action_with_groups(engine: SwarmEngagement, groups: int, seed: int = 0) -> torch.Tensor:
    gen = torch.Generator().manual_seed(seed)
    action = torch.rand(engine.num_envs, engine.action_size, generator=gen) * 2 - 1
    max_groups = engine.config.action.max_groups
    action[:, 0] = -1 + (2 * groups - 1) / max_groups  # centre of the bin of `groups`
    return action


def test_fit_and_groups_appear_with_observations_and_steps():
    engine = SwarmEngagement("paper_s1", num_envs=2, seed=0)
    assert engine.groups("commander") is None and engine.groups("adversary") is None
    engine.observe()
    assert engine.latest_fit("adversary").weights.shape == (2, 3)
    out = engine.step(action_with_groups(engine, 3))
    assert engine.groups("commander") is out.decoded["commander"]
    assert engine.groups("adversary") is None  # scripted: no group action
    engine.clear_decoded()
    assert engine.groups("commander") is None


@pytest.mark.parametrize("backend", ["torch", "numba"])
def test_group_warm_start_predicts_the_decoders_groups(backend):
    engine = SwarmEngagement("paper_s1", num_envs=3, seed=1, backend=backend)
    action = action_with_groups(engine, 3)
    engine.step(action)
    k = torch.full((3,), 3)
    features, init, warm = engine.group_warm_start("commander", k)
    assert bool(warm.all())  # the group count is unchanged: warm everywhere
    commander = engine.sides["commander"]
    cfg = engine.config.action
    predicted = get_backend("torch").kmeans(
        features, k, commander.alive, init=init, warm=warm, tol=cfg.tol, max_iter=cfg.max_iter
    )
    decoded = engine.decode("commander", action)
    rank = predicted.centroids[..., 0].argsort(1).argsort(1)  # slots go west to east
    slots = torch.where(commander.alive, torch.gather(rank, 1, predicted.labels), -1)
    assert torch.equal(slots, decoded.slots)


def tensors(value, prefix=""):
    """Every tensor inside nested dicts, lists and dataclasses, by path."""
    if isinstance(value, torch.Tensor):
        return {prefix: value.clone()}
    if isinstance(value, dict):
        items = value.items()
    elif isinstance(value, list):
        items = enumerate(value)
    elif dataclasses.is_dataclass(value):
        items = ((f.name, getattr(value, f.name)) for f in dataclasses.fields(value))
    else:
        return {}
    found = {}
    for key, item in items:
        found.update(tensors(item, f"{prefix}/{key}"))
    return found


def test_load_step_state_puts_back_what_step_state_gave():
    engine = SwarmEngagement("paper_s2", num_envs=2, seed=3)
    engine.step(action_with_groups(engine, 2))
    state = copy.deepcopy(engine.step_state())  # the engine updates some tensors in place
    saved = tensors(state)
    assert {"/sides/commander/state", "/step_count", "/latest/adversary/fit/weights"} <= set(saved)
    engine.step(action_with_groups(engine, 4, seed=1))
    assert not torch.equal(engine.step_count, saved["/step_count"])
    engine.load_step_state(state)
    restored = tensors(engine.step_state())
    assert restored.keys() == saved.keys()
    for key, value in saved.items():
        assert torch.equal(restored[key], value), key


def test_partial_reset_keeps_the_other_envs_groups():
    env = make_torchrl_env("paper_s1", num_envs=3, seed=0)
    td = env.rand_step(env.reset())
    groups = td["next", "commander", "info", "groups"][:, 0].clone()
    assert (groups > 0).all()
    flags = torch.tensor([[False], [True], [False]])
    out = env._reset(TensorDict({"_reset": flags}, batch_size=[3]))  # before TorchRL's merge
    after = out["commander", "info", "groups"][:, 0]
    assert after.tolist() == [int(groups[0]), 0, int(groups[2])]
    assert env.engine.groups("commander") is not None
    env.reset()
    assert env.engine.groups("commander") is None
