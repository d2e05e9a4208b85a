"""A trained actor as an agent of either side: `PolicyAgent(actor, side)(engine) -> (B, 21)`
for the learner's live actor, `load_policy(path, side)` for a policy file."""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

from swarm_marl.engine import SwarmEngagement
from swarm_marl.sides.policies import FrozenPolicy
from swarm_marl.train.builders import side_keys
from swarm_marl.train.checkpoint import CheckpointError, load_policy_file


class PolicyAgent:
    """Deterministic actor on the engine's latest observation of its side (the actor may
    sit on another device than the engine: the learner's on a GPU, evaluation on the CPU)."""

    def __init__(self, actor: TensorDictModule, side: str = "commander") -> None:
        self.actor, self.side = actor, side
        self.keys = side_keys(side)
        self.device = next(actor.parameters()).device

    @torch.no_grad()
    def __call__(self, engine: SwarmEngagement) -> torch.Tensor:
        observation = engine.last_observations.get(self.side)
        if observation is None:
            observation = engine.observe()[self.side]
        td = TensorDict(
            {self.keys["observation"]: observation[:, None].to(self.device)},
            batch_size=[engine.num_envs],
        )
        return self.actor(td).get(self.keys["action"])[:, 0].to(observation.device)


PolicyCommander = PolicyAgent  # the commander's case (side="commander")


def load_policy(path: str | Path, side: str = "commander") -> tuple[FrozenPolicy, dict]:
    """A policy file (or a run folder's `policy.pt`, or a checkpoint) as an agent of
    `side`, with its payload: `agent(engine) -> (B, A)` deterministic actions. The one
    loader of policy files (`sides.policies.FrozenPolicy`), as the `policy:` driver uses."""
    payload = load_policy_file(path)
    if payload["side"] != side:
        raise CheckpointError(f"{path}: a {payload['side']} policy, not a {side} one")
    return FrozenPolicy(payload, source=str(path)), payload
