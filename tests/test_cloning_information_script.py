"""The group-motion features of `experiments/cloning_information.py`."""

from __future__ import annotations

import torch

from swarm_marl import SwarmEngagement
from swarm_marl.sides import HeuristicCommander
from tests.conftest import experiment_script


def test_group_motion_is_the_last_decodes_groups_moments():
    script = experiment_script("cloning_information")
    engine = SwarmEngagement("paper_s1", num_envs=2, seed=0)
    engine.observe()
    assert torch.equal(script.group_motion(engine), torch.zeros(2, 35))  # no decode yet
    engine.step(HeuristicCommander()(engine))
    block = script.group_motion(engine).view(2, 5, 7)
    side, slots = engine.sides["commander"], engine.last_decoded["commander"].slots
    torch.testing.assert_close(block[..., 0].sum(1), torch.ones(2))  # fractions of alive units
    in_slot = (slots[0] == 0) & side.alive[0]
    mean_x = side.state[0, in_slot, 0].mean() / engine.config.map.width
    torch.testing.assert_close(block[0, 0, 1], mean_x)
    speed = side.state[0, in_slot, 3].mean() / engine.config.dynamics.v_max
    torch.testing.assert_close(block[0, 0, 5], speed)
    assert script.features(engine, "observation + groups").shape[1] == (
        engine.last_observations["commander"].shape[1] + 35
    )
