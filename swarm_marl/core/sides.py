"""One swarm of the engagement as one object: its units, spawn and random stream."""

from __future__ import annotations

from typing import Any

import torch

from swarm_marl.core.rng import BatchRandom
from swarm_marl.core.spawn import SpawnDistribution

SIDES = ("commander", "adversary")
"""The two sides of an engagement, in the order every pair of them is written."""


class Side:
    """A swarm's (B, N, 5) unit states, (B, N) alive mask, spawn and decoding stream.

    `state` rows are `[x, y, θ, v, ω]` (`swarm_marl.core.dynamics.X ... OMEGA`). The
    decoding stream draws the side's per-unit control noise and k-means++ seeds (and a
    scripted strategy's randomness on the adversary side).
    """

    def __init__(self, name: str, spawn: SpawnDistribution, rng: BatchRandom, num_envs: int):
        self.name = name
        self.spawn = spawn
        self.rng = rng
        device = rng.device
        self._state = torch.zeros(num_envs, spawn.num_units, 5, device=device)
        self._alive = torch.zeros(num_envs, spawn.num_units, dtype=torch.bool, device=device)

    @property
    def num_units(self) -> int:
        return self.spawn.num_units

    @property
    def state(self) -> torch.Tensor:
        return self._state

    @state.setter
    def state(self, value: torch.Tensor) -> None:
        self._state = value.contiguous()  # kernels read it through `.numpy()`

    @property
    def alive(self) -> torch.Tensor:
        return self._alive

    @alive.setter
    def alive(self, value: torch.Tensor) -> None:
        self._alive = value.contiguous()

    def respawn(self, spawn_rng: BatchRandom, env_ids: torch.Tensor) -> None:
        """Draw fresh units for environments `env_ids`, all alive."""
        self._state[env_ids] = self.spawn.sample(spawn_rng, env_ids)
        self._alive[env_ids] = True

    @staticmethod
    def field(side: str, name: str, settable: bool = True) -> property:
        """A property of the engine forwarding to `engine.sides[side].<name>`."""

        def get(engine: Any) -> Any:
            return getattr(engine.sides[side], name)

        def put(engine: Any, value: Any) -> None:
            setattr(engine.sides[side], name, value)

        doc = f"`sides[{side!r}].{name}`."
        return property(get, put if settable else None, doc=doc)
