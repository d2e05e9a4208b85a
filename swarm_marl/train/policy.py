"""A trained actor as a commander: `PolicyCommander(actor)(engine) -> (B, 21)`."""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

from swarm_marl.engine import SwarmEngagement
from swarm_marl.train.builders import ACTION, OBSERVATION, make_actor, stage_scenario_config
from swarm_marl.train.checkpoint import CheckpointError, load_checkpoint
from swarm_marl.train.config import RunConfig


class PolicyCommander:
    """Deterministic actor on the engine's latest commander observation."""

    def __init__(self, actor: TensorDictModule) -> None:
        self.actor = actor

    @torch.no_grad()
    def __call__(self, engine: SwarmEngagement) -> torch.Tensor:
        observation = engine.last_observations.get("commander")
        if observation is None:
            observation = engine.observe()["commander"]
        td = TensorDict({OBSERVATION: observation[:, None]}, batch_size=[engine.num_envs])
        return self.actor(td).get(ACTION)[:, 0]


def load_policy(path: str | Path) -> tuple[PolicyCommander, RunConfig, dict]:
    """Rebuild the actor of a checkpoint (a file or a run folder)."""
    payload = load_checkpoint(path)
    try:
        config = RunConfig.model_validate(payload["config"])
        actor = make_actor(config.agent, stage_scenario_config(config.curriculum.stages[0]))
        actor.load_state_dict(payload["actor"])
    except (KeyError, RuntimeError, ValueError) as exc:
        raise CheckpointError(
            f"{path}: checkpoint does not match this version's actor ({str(exc).splitlines()[0]})"
        ) from None
    actor.eval()
    return PolicyCommander(actor), config, payload
