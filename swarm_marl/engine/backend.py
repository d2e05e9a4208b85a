"""The boundary between the engine facade and the implementations of a decision step.

`SwarmEngagement` owns the episode (sides, step counts, episode totals, random streams,
drivers) and calls one `Backend` for everything the backends do differently: roll the
sides through a decision step, fit the observation, decode group actions, and the
array arithmetic of the bookkeeping. It never asks which backend runs. A backend
receives what it works on as arguments and never reads the facade's fields.

To add a backend (e.g. JAX), write a module with a class satisfying `Backend` (its
constructor takes `config, num_envs, device, stats_rng, timer` as keywords), add it to
`BACKENDS`, and let `choose_backend` and the `backend` config key accept its name.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, Protocol

import torch

from swarm_marl.config import ConfigError, ScenarioConfig
from swarm_marl.engine.numba_backend import NumbaBackend
from swarm_marl.engine.torch_backend import TorchBackend

if TYPE_CHECKING:
    from swarm_marl.adversaries import AttackStrategy
    from swarm_marl.core.rng import BatchRandom
    from swarm_marl.core.sides import Side
    from swarm_marl.engine.control import DecodedAction, GroupController
    from swarm_marl.engine.observation import SwarmObserver
    from swarm_marl.profiling import PhaseTimer


class Backend(Protocol):
    """What the facade needs from a backend; (B,) arrays are numpy or torch, the
    backend's choice, and `tensor` / `tensors` turn them into torch for the caller."""

    name: str
    """`"torch"` or `"numba"`: what `SwarmEngagement.backend` reports."""
    dense_pairs: bool
    """Whether the contact search builds dense (B, Na, Nc) pair tensors (memory check)."""
    observer: SwarmObserver
    """Fits both swarms and writes the observation vectors."""
    group_controller: GroupController
    """Decodes a side's high-level action into per-unit controls."""

    def simulate(
        self, sides: Mapping[str, Side], controls: Mapping[str, torch.Tensor], rng: BatchRandom
    ) -> dict[str, Any]:
        """Advance both sides one decision step under (B, N, 2) `controls` (new state and
        alive tensors on the sides) and return the step's (B,) event counts by name
        (`engagement.COUNTER_KEYS` less `lost`), drawing contacts from `rng`."""
        ...

    def array(self, name: str, tensor: torch.Tensor) -> Any:
        """A long-lived (B,) engine tensor as this backend's array (updated in place
        through it); `name` identifies the tensor between calls."""
        ...

    def tensor(self, value: Any) -> torch.Tensor:
        """One of this backend's arrays as a torch tensor."""
        ...

    def tensors(self, values: dict[str, Any]) -> Mapping[str, torch.Tensor]:
        """A name → array mapping as torch tensors."""
        ...

    def elapsed(self, step_count: torch.Tensor, decision_dt: float) -> torch.Tensor:
        """(B,) float32 seconds since each episode began."""
        ...

    def time_left(self, step_count: torch.Tensor, max_cycles: int) -> Any:
        """(B,) float32 fraction of the episode's decision steps left."""
        ...

    def check_action(self, side: str, action: Any, num_envs: int, size: int) -> torch.Tensor:
        """`control.check_action`: the (B, size) action checked and clipped, float32."""
        ...

    def fuses(self, strategy: AttackStrategy | None) -> bool:
        """Whether `step_fused` can run a whole decision step against `strategy` (the
        adversary's scripted strategy; None: the adversary is driven otherwise)."""
        ...

    def step_fused(
        self,
        action: torch.Tensor,
        sides: Mapping[str, Side],
        rng: BatchRandom,
        step_count: torch.Tensor,
        totals: Mapping[str, torch.Tensor],
    ) -> tuple[DecodedAction, dict[str, Any], dict[str, torch.Tensor]]:
        """A whole decision step for the commander's checked action against the strategy
        `fuses` accepted: (its decoded action, the step's `STEP_COUNTERS`, both sides'
        observations), moving sides, step counts, totals and streams as the separate
        phases would. Only called where `fuses` said yes."""
        ...

    def state_dict(self) -> dict[str, Any]:
        """What the backend carries from one decision step to the next, per environment:
        the observer's warm starts (`warm`, previous fits, latest summaries) and the group
        decoder's memory, as copies in plain dicts of tensors (weights-only loadable)."""
        ...

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Set what `state_dict` returned (of a backend of the same kind and batch)."""
        ...


BACKENDS: dict[str, Callable[..., Backend]] = {"numba": NumbaBackend, "torch": TorchBackend}
"""Backend name → constructor taking (config, num_envs, device, stats_rng, timer)."""


def choose_backend(config: ScenarioConfig, device: torch.device) -> str:
    """The backend `config.backend` asks for on `device` (`auto`: numba on a CPU).

    numba runs on the CPU only, and the scikit-learn statistics are a torch-backend
    reference, so `auto` picks torch for those; asking for numba there is an error.
    """
    wanted = config.backend
    if wanted == "auto":
        return "numba" if device.type == "cpu" and config.stats_backend == "torch" else "torch"
    if wanted == "numba" and device.type != "cpu":
        raise ConfigError(f"backend: numba runs on the CPU only, not on {device}; use torch")
    if wanted == "numba" and config.stats_backend != "torch":
        raise ConfigError("backend: stats_backend=sklearn needs backend torch (or auto)")
    return wanted


def make_backend(
    name: str,
    config: ScenarioConfig,
    num_envs: int,
    device: torch.device,
    stats_rng: BatchRandom,
    timer: PhaseTimer,
) -> Backend:
    """The backend `name` (`choose_backend`'s answer) for B = `num_envs` environments."""
    return BACKENDS[name](
        config=config, num_envs=num_envs, device=device, stats_rng=stats_rng, timer=timer
    )


__all__ = ["BACKENDS", "Backend", "choose_backend", "make_backend"]
