"""The torch backend: the decision step as batched tensor ops, on any device.

The CPU reference of the numba backend and the path for accelerators. Every state
tensor keeps its leading batch axis B; there is no Python loop over environments.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch

from swarm_marl.config import ScenarioConfig
from swarm_marl.core import resolve_engagement, rollout
from swarm_marl.core.rng import BatchRandom
from swarm_marl.core.sides import Side
from swarm_marl.engine.control import GroupController, check_action
from swarm_marl.engine.observation import SwarmObserver
from swarm_marl.profiling import PhaseTimer


class TorchBackend:
    """`engine.backend.Backend` in torch: rollout, contacts, leaks and exits as tensor ops."""

    name = "torch"
    dense_pairs = True  # the contact search compares every (adversary, commander) pair

    def __init__(
        self,
        config: ScenarioConfig,
        num_envs: int,
        device: torch.device,
        stats_rng: BatchRandom,
        timer: PhaseTimer,
    ) -> None:
        self.config, self.timer = config, timer
        self.observer = SwarmObserver(config, num_envs, device, stats_rng)
        self.group_controller = GroupController(config, device)
        margin = config.map.out_of_bounds_margin
        self.map_bound = torch.tensor(
            [config.map.width / 2 + margin, config.map.height / 2 + margin], device=device
        )

    def simulate(
        self, sides: Mapping[str, Side], controls: Mapping[str, torch.Tensor], rng: BatchRandom
    ) -> dict[str, torch.Tensor]:
        """Roll out, resolve contacts and leaks, move units, remove the out-of-map."""
        cfg, timer = self.config, self.timer
        commander, adversary = sides["commander"], sides["adversary"]
        with timer.phase("dynamics"):
            commander_path = rollout(commander.state, controls["commander"], cfg.dynamics)
            adversary_path = rollout(adversary.state, controls["adversary"], cfg.dynamics)
        outcome = resolve_engagement(
            adversary_path,
            commander_path,
            adversary.alive,
            commander.alive,
            cfg.engagement,
            cfg.asset,
            rng,
            timer,
        )
        with timer.phase("bookkeeping"):
            # Units alive at the start move on; the dead stay where they were.
            commander.state = torch.where(
                commander.alive[..., None], commander_path.final, commander.state
            )
            adversary.state = torch.where(
                adversary.alive[..., None], adversary_path.final, adversary.state
            )
            commander_out = self.outside_map(commander.state) & outcome.commander_alive
            adversary_out = self.outside_map(adversary.state) & outcome.adversary_alive
            commander.alive = outcome.commander_alive & ~commander_out
            adversary.alive = outcome.adversary_alive & ~adversary_out
            return {
                "eliminated": outcome.eliminated,
                "superiority_kills": outcome.superiority_kills,
                "leaked": outcome.leaked,
                "adversary_exited": adversary_out.sum(1),
                "commander_destroyed": outcome.commander_destroyed,
                "commander_expended": outcome.commander_expended,
                "commander_exited": commander_out.sum(1),
            }

    def outside_map(self, state: torch.Tensor) -> torch.Tensor:
        """(B, N) True where a unit lies beyond the map plus its margin."""
        return (state[..., :2].abs() > self.map_bound).any(dim=-1)

    def array(self, name: str, tensor: torch.Tensor) -> torch.Tensor:
        return tensor

    def tensor(self, value: Any) -> torch.Tensor:
        return torch.as_tensor(value)

    def tensors(self, values: dict[str, Any]) -> dict[str, torch.Tensor]:
        return {key: torch.as_tensor(value) for key, value in values.items()}

    def elapsed(self, step_count: torch.Tensor, decision_dt: float) -> torch.Tensor:
        return step_count.to(torch.float32) * decision_dt

    def time_left(self, step_count: torch.Tensor, max_cycles: int) -> torch.Tensor:
        return 1.0 - (step_count.float() / max_cycles).clamp(0.0, 1.0)

    def check_action(self, side: str, action: Any, num_envs: int, size: int) -> torch.Tensor:
        return check_action(side, action, num_envs, size)

    def state_dict(self) -> dict[str, Any]:
        return {
            "observer": self.observer.state_dict(),
            "group_controller": self.group_controller.state_dict(),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.observer.load_state_dict(state["observer"])
        self.group_controller.load_state_dict(state["group_controller"])

    def fuses(self, strategy: Any) -> bool:
        return False  # every phase is its own batch of tensor ops

    def step_fused(self, *args: Any) -> Any:
        raise NotImplementedError("the torch backend runs the phases one by one")


__all__ = ["TorchBackend"]
