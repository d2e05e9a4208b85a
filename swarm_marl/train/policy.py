"""A trained actor as an agent of either side: `PolicyAgent(actor, side)(engine) -> (B, 21)`."""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

from swarm_marl.config import ScenarioConfig
from swarm_marl.engine import SwarmEngagement
from swarm_marl.train.builders import make_actor, side_keys
from swarm_marl.train.checkpoint import CheckpointError, load_policy_file
from swarm_marl.train.config import AgentConfig


class PolicyAgent:
    """Deterministic actor on the engine's latest observation of its side."""

    def __init__(self, actor: TensorDictModule, side: str = "commander") -> None:
        self.actor, self.side = actor, side
        self.keys = side_keys(side)

    @torch.no_grad()
    def __call__(self, engine: SwarmEngagement) -> torch.Tensor:
        observation = engine.last_observations.get(self.side)
        if observation is None:
            observation = engine.observe()[self.side]
        td = TensorDict(
            {self.keys["observation"]: observation[:, None]}, batch_size=[engine.num_envs]
        )
        return self.actor(td).get(self.keys["action"])[:, 0]


PolicyCommander = PolicyAgent  # the commander's case (side="commander")


def actor_from_policy_file(payload: dict) -> TensorDictModule:
    """Rebuild the (frozen, eval-mode) actor stored in a loaded policy file."""
    try:
        agent = AgentConfig.model_validate(payload["agent"])
        scenario = ScenarioConfig.model_validate(payload["scenario"])
        actor = make_actor(agent, scenario, payload["side"])
        actor.module.load_state_dict(payload["actor"])
    except (KeyError, RuntimeError, ValueError) as exc:
        raise CheckpointError(
            f"policy does not match this version's actor ({str(exc).splitlines()[0]})"
        ) from None
    actor.eval()
    actor.requires_grad_(False)
    return actor


def load_policy(path: str | Path, side: str = "commander") -> tuple[PolicyAgent, dict]:
    """A policy file (or a run folder's `policy.pt`) as an agent of `side`, with its payload."""
    payload = load_policy_file(path)
    if payload["side"] != side:
        raise CheckpointError(f"{path}: a {payload['side']} policy, not a {side} one")
    try:
        actor = actor_from_policy_file(payload)
    except CheckpointError as exc:
        raise CheckpointError(f"{path}: {exc}") from None
    return PolicyAgent(actor, side), payload
