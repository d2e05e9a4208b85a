"""TorchRL's own recipe for a Gymnasium id: `GymEnv("swarm_marl/Commander-v0", ...)`.

TorchRL passes `frameskip=1` and retries without it only when the TypeError reads like
Python's own ("unexpected keyword argument 'frameskip'"), so ours must too. With
`num_envs > 0` Gymnasium's vector env makes each copy in a worker process that has not
imported swarm_marl: the id `swarm_marl:swarm_marl/Commander-v0` imports it first."""

from __future__ import annotations

import pytest
import torch

pytest.importorskip("torchrl")

from torchrl.envs import GymEnv
from torchrl.envs.utils import check_env_specs

import swarm_marl  # noqa: F401  (registers the Gymnasium ids)

SMALL = {"commander.spawn.0.count": 12, "adversary.spawn.0.count": 6}


@pytest.mark.parametrize(
    ("env_id", "num_envs"),
    [("swarm_marl/Commander-v0", 0), ("swarm_marl:swarm_marl/Commander-v0", 2)],
)
def test_torchrl_gymenv_builds_checks_and_rolls_out(env_id, num_envs):
    env = GymEnv(
        env_id,
        scenario="paper_s1",
        overrides=SMALL,
        max_cycles=6,
        num_envs=num_envs,
    )
    try:
        check_env_specs(env)
        env.set_seed(0)
        rollout = env.rollout(8, break_when_any_done=False)
        batch = (num_envs, 8) if num_envs else (8,)
        assert rollout.batch_size == torch.Size(batch)
        assert torch.isfinite(rollout["next", "reward"]).all()
    finally:
        env.close()


def test_a_wrong_keyword_still_names_itself():
    import gymnasium

    with pytest.raises(TypeError, match="unexpected keyword argument 'colour'"):
        gymnasium.make("swarm_marl/Commander-v0", scenario="paper_s1", colour="red")
