"""The CUDA path: the torch-backend engine and TorchRL view on a GPU, held to the CPU, and a
short training run with the learner, replay and environments on the device.

Skipped where torch sees no CUDA device (CI has none); `experiments/device_check.sh`
runs them on a GPU machine.
"""

from __future__ import annotations

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from swarm_marl import SwarmEngagement, make_torchrl_env
from swarm_marl.evaluation import play_episodes
from swarm_marl.sides.baselines import HeuristicCommander, RandomCommander
from swarm_marl.train.config import load_run_config
from swarm_marl.train.loop import train
from tests.kernels.test_backends import _agree

pytestmark = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")


def test_torchrl_view_checks_and_rollout_on_cuda():
    env = make_torchrl_env("paper_s1", num_envs=8, device="cuda", seed=0, backend="torch")
    assert env.engine.backend == "torch" and env.device.type == "cuda"
    check_env_specs(env)
    rollout = env.rollout(20, break_when_any_done=False)
    assert rollout.device.type == "cuda" and rollout.batch_size == torch.Size([8, 20])


def test_the_first_decision_step_on_cuda_agrees_with_the_cpu():
    """Same seed: the same groups and events, rewards and observations to float rounding."""
    engines = [
        SwarmEngagement("paper_s1", num_envs=8, seed=11, backend="torch", device=device)
        for device in ("cpu", "cuda")
    ]
    action = RandomCommander(seed=3)(engines[0])
    outs = [engine.step(action.to(engine.device)) for engine in engines]
    for key in outs[0].counters:
        assert torch.equal(outs[0].counters[key], outs[1].counters[key].cpu()), key
    torch.testing.assert_close(outs[1].reward.cpu(), outs[0].reward)
    for side in ("commander", "adversary"):
        torch.testing.assert_close(
            outs[1].observations[side].cpu(), outs[0].observations[side], atol=1e-3, rtol=0
        )


@pytest.mark.parametrize("scenario", ["paper_s1", "paper_s2"])
def test_whole_episodes_on_cuda_agree_in_distribution_with_the_cpu(scenario):
    """200 seeded episodes per device (float rounding lets single episodes part ways)."""
    figures = {}
    for device in ("cpu", "cuda"):
        engine = SwarmEngagement(scenario, num_envs=200, seed=5, backend="torch", device=device)
        result = play_episodes(engine, HeuristicCommander())
        figures[device] = (result.eliminated / result.num_attackers).cpu().numpy()
    same, detail = _agree(figures["cpu"], figures["cuda"])
    assert same, detail


def test_a_short_training_run_on_cuda(tmp_path):
    config = load_run_config(
        "s1_only",
        "td3_prior",
        [
            "device=cuda",
            "total_frames=1024",
            "agent.prior.frames=512",
            "agent.prior.pretrain_updates=20",
            "agent.collector.updates_per_batch=8",
            "curriculum.eval_every_frames=1024",
            "curriculum.eval_episodes=4",
        ],
    )
    result = train(config, tmp_path / "run")
    assert result.frames >= 1024
    assert (tmp_path / "run" / "policy.pt").is_file()
