"""A trained actor as a commander: `PolicyCommander(actor)(engine) -> (B, 21)`."""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

from swarm_marl.config import ScenarioConfig
from swarm_marl.engine import SwarmEngagement
from swarm_marl.train.builders import ACTION, OBSERVATION, make_actor
from swarm_marl.train.checkpoint import CheckpointError, load_policy_file
from swarm_marl.train.config import AgentConfig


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


def actor_from_policy_file(payload: dict) -> TensorDictModule:
    """Rebuild the (frozen, eval-mode) actor stored in a loaded policy file."""
    try:
        agent = AgentConfig.model_validate(payload["agent"])
        scenario = ScenarioConfig.model_validate(payload["scenario"])
        actor = make_actor(agent, scenario)
        actor.load_state_dict(payload["actor"])
    except (KeyError, RuntimeError, ValueError) as exc:
        raise CheckpointError(
            f"policy does not match this version's actor ({str(exc).splitlines()[0]})"
        ) from None
    actor.eval()
    actor.requires_grad_(False)
    return actor


def load_policy(path: str | Path) -> tuple[PolicyCommander, dict]:
    """A policy file (or a run folder's `policy.pt`) as a commander, with its payload."""
    payload = load_policy_file(path)
    if payload["side"] != "commander":
        raise CheckpointError(f"{path}: a {payload['side']} policy, not a commander")
    try:
        actor = actor_from_policy_file(payload)
    except CheckpointError as exc:
        raise CheckpointError(f"{path}: {exc}") from None
    return PolicyCommander(actor), payload
