"""What one decision step reports: event counters and the `StepOutcome`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import torch

from swarm_marl.engine.control import DecodedAction

COUNTER_KEYS = (
    "eliminated",  # adversary units eliminated by controlled units
    "superiority_kills",  # of those, with >= 2 controlled units in contact
    "leaked",  # adversary units that reached the asset
    "adversary_exited",  # adversary units that left the map
    "commander_destroyed",  # controlled units destroyed by adversary contact
    "commander_expended",  # controlled units consumed by their own kill
    "commander_exited",  # controlled units that left the map
    "lost",  # controlled units gone this step: destroyed + expended + exited
)
"""Per-step event counts reported by `step_controls`, each (B,) int64."""
STEP_COUNTERS = (*COUNTER_KEYS, "commander_alive", "adversary_alive")
"""`StepOutcome.counters`: the events, then each side's units alive after the step."""


@dataclass
class StepOutcome:
    """Result of one decision step; every tensor is (B,)."""

    reward: torch.Tensor  # commander reward, float32
    adversary_reward: torch.Tensor  # float32
    reward_terms: Mapping[str, torch.Tensor]  # weighted commander terms, sum = reward
    terminated: torch.Tensor  # bool: a side has no units left
    truncated: torch.Tensor  # bool: max_cycles reached without termination
    counters: Mapping[str, torch.Tensor]  # COUNTER_KEYS plus alive counts, int64
    observations: dict[str, torch.Tensor] | None = None  # per side (B, D), from `step`
    decoded: dict[str, DecodedAction] | None = None  # per side decoded high-level action


__all__ = ["COUNTER_KEYS", "STEP_COUNTERS", "StepOutcome"]
