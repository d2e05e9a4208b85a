"""The numba backend of `SwarmEngagement`: simulation, observation and decoding kernels.

Each class has the interface of its torch counterpart (the engine's `_simulate_torch`,
`SwarmObserver`, `GroupController`) and keeps its state in the same torch tensors,
which cross to the kernels as `.numpy()` views (no copies). Small batches run the
kernels' serial drivers; from `PARALLEL_FROM` environments on, `prange` spreads
environments over the CPU's threads.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import torch

from swarm_marl.config import ScenarioConfig
from swarm_marl.control import GroupController
from swarm_marl.kernels.dynamics import dynamics_params
from swarm_marl.kernels.engagement import (
    COUNT_COLUMNS,
    RANDOM_STREAMS,
    engagement_params,
    simulate,
)
from swarm_marl.observation import SwarmObserver

if TYPE_CHECKING:
    from swarm_marl.engine import SwarmEngagement

PARALLEL_FROM = 8
"""Batch size from which kernels run environments in parallel threads."""


class Simulator:
    """Rollout, contacts, kills, leaks and exits of a decision step, one kernel call."""

    def __init__(self, config: ScenarioConfig) -> None:
        self.dynamics = dynamics_params(config.dynamics)
        self.engagement = engagement_params(config)

    def step(
        self,
        engine: SwarmEngagement,
        commander_controls: torch.Tensor,
        adversary_controls: torch.Tensor,
    ) -> dict[str, torch.Tensor]:
        """Advance `engine`'s sides (new state tensors) and return the step's (B,) events."""
        commander, adversary = engine.sides["commander"], engine.sides["adversary"]
        # New tensors, as the torch path makes: callers may hold the previous ones.
        c_state, a_state = commander.state.clone(), adversary.state.clone()
        c_alive, a_alive = commander.alive.clone(), adversary.alive.clone()
        counts = np.zeros((engine.num_envs, len(COUNT_COLUMNS)), dtype=np.int64)
        rng = engine.engagement_rng
        simulate(
            c_state.numpy(),
            a_state.numpy(),
            c_alive.numpy(),
            a_alive.numpy(),
            commander_controls.contiguous().numpy(),
            adversary_controls.contiguous().numpy(),
            self.dynamics,
            self.engagement,
            rng.keys.numpy(),
            rng.counters.numpy(),
            counts,
            parallel=engine.num_envs >= PARALLEL_FROM,
        )
        rng.counters += RANDOM_STREAMS
        commander.state, adversary.state = c_state, a_state
        commander.alive, adversary.alive = c_alive, a_alive
        columns = torch.from_numpy(np.ascontiguousarray(counts.T))
        return dict(zip(COUNT_COLUMNS, columns, strict=True))


class NumbaObserver(SwarmObserver):
    """`SwarmObserver` with the mixture fits in numba (same warm-start state)."""


class NumbaGroupController(GroupController):
    """`GroupController` with k-means and sampling in numba (same group memory)."""
