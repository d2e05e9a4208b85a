"""The numba backend: simulation, observation and decoding as compiled CPU kernels.

`NumbaBackend` satisfies `engine.backend.Backend`. Its parts have the interface of
their torch counterparts (`TorchBackend.simulate`, `SwarmObserver`, `GroupController`)
and keep their state in the same torch tensors, which cross to the kernels as
`.numpy()` views (no copies). The kernels pick serial or `prange` drivers by batch size
(`kernels.parallel.runs_parallel`).

At B = 1 a kernel call costs a few microseconds and so does every torch op around
it, so the glue here avoids torch ops: numpy views of the long-lived tensors (random
streams, group memory) are made once (`HostViews`), outputs are fresh numpy arrays
the kernels fill completely, and bookkeeping is done on numpy views. `step_fused`
goes further for the common case (external commander, built-in `direct`/`spread`
attackers): the whole decision step is one kernel call over the parts' own buffers.
"""

from __future__ import annotations

import operator
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from swarm_marl.adversaries.strategies import strategy_kernel
from swarm_marl.config import ScenarioConfig
from swarm_marl.engine.control import DecodedAction, check_action
from swarm_marl.engine.host_arrays import HostTensors, HostViews, host
from swarm_marl.engine.numba_parts import NumbaGroupController, NumbaObserver
from swarm_marl.engine.outcome import COUNTER_KEYS, STEP_COUNTERS
from swarm_marl.kernels.dynamics import dynamics_params
from swarm_marl.kernels.engagement import (
    COUNT_COLUMNS,
    RANDOM_STREAMS,
    engagement_params,
    simulate,
)
from swarm_marl.kernels.parallel import parallel_chunks, runs_parallel
from swarm_marl.kernels.step import step as fused_step
from swarm_marl.kernels.strategies import steering_params

if TYPE_CHECKING:
    from swarm_marl.adversaries import AttackStrategy
    from swarm_marl.core.rng import BatchRandom
    from swarm_marl.core.sides import Side
    from swarm_marl.profiling import PhaseTimer


class Simulator:
    """Rollout, contacts, kills, leaks and exits of a decision step, one kernel call."""

    def __init__(self, config: ScenarioConfig) -> None:
        self.dynamics = dynamics_params(config.dynamics)
        self.engagement = engagement_params(config)
        self.views = HostViews()
        self._installed: tuple[tuple, tuple] | None = None  # (tensors, their arrays)

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_installed": None}  # copies would not share memory

    def step(
        self, sides: Mapping[str, Side], controls: Mapping[str, torch.Tensor], rng: BatchRandom
    ) -> dict[str, np.ndarray]:
        """Advance the sides (new state tensors) and return the step's (B,) events."""
        states, alive, out, counts = self.buffers(sides)
        simulate(
            *states,
            *alive,
            host(controls["commander"]),
            host(controls["adversary"]),
            self.dynamics,
            self.engagement,
            self.views("keys", rng.keys),
            self.views("counters", rng.counters),
            counts,
            parallel=runs_parallel(len(counts)),
            out=out,
        )
        self.views("counters", rng.counters)[:] += RANDOM_STREAMS
        self.install(sides, out)
        return dict(zip(COUNT_COLUMNS, np.ascontiguousarray(counts.T), strict=True))

    def buffers(self, sides: Mapping[str, Side], columns: int = len(COUNT_COLUMNS)) -> tuple:
        """(states, alive masks) of both sides as numpy views, new output arrays for them
        (callers may hold the old tensors, as the torch path makes new ones) and the
        (B, columns) event counts (`COUNT_COLUMNS` first)."""
        commander, adversary = sides["commander"], sides["adversary"]
        tensors = (commander.state, adversary.state, commander.alive, adversary.alive)
        installed = self._installed
        if installed is not None and all(map(operator.is_, tensors, installed[0])):
            arrays = installed[1]  # the sides still hold the tensors of the last step
        else:
            arrays = tuple(map(host, tensors))
        states, alive = arrays[:2], arrays[2:]
        out = tuple(map(np.empty_like, arrays))
        counts = np.empty((commander.state.shape[0], columns), dtype=np.int64)
        return states, alive, out, counts

    def install(self, sides: Mapping[str, Side], out: tuple) -> None:
        """Make the kernel's new (states, alive masks) the sides' tensors."""
        commander, adversary = sides["commander"], sides["adversary"]
        tensors = tuple(map(torch.from_numpy, out))
        commander.state, adversary.state, commander.alive, adversary.alive = tensors
        self._installed = (tensors, out)


class NumbaBackend:
    """`engine.backend.Backend` with compiled kernels; bookkeeping on numpy views."""

    name = "numba"
    dense_pairs = False  # the kernels' contact search walks sorted units, no pair tensor

    def __init__(
        self,
        config: ScenarioConfig,
        num_envs: int,
        device: torch.device,
        stats_rng: BatchRandom,
        timer: PhaseTimer,
    ) -> None:
        self.config, self.num_envs, self.timer = config, num_envs, timer
        self.simulator = Simulator(config)
        self.observer = NumbaObserver(config, num_envs, device, stats_rng)
        self.group_controller = NumbaGroupController(config, device)
        self.views = HostViews()
        # as the engine's float32 asset tensor, widened (the kernel steers in float64)
        self.asset = np.asarray(config.asset.position, dtype=np.float32).astype(np.float64)
        self.limits = steering_params(config.dynamics)
        self._kernel: tuple[int, np.ndarray] | None = None  # the fused attacker's (kind, settings)

    def simulate(
        self, sides: Mapping[str, Side], controls: Mapping[str, torch.Tensor], rng: BatchRandom
    ) -> dict[str, np.ndarray]:
        if not self.timer.enabled:  # the phase context costs microseconds of a B = 1 step
            return self.simulator.step(sides, controls, rng)
        with self.timer.phase("simulation"):  # one kernel call: the bench's `sim` column
            return self.simulator.step(sides, controls, rng)

    def array(self, name: str, tensor: torch.Tensor) -> np.ndarray:
        return self.views(name, tensor)

    def tensor(self, value: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(value)

    def tensors(self, values: dict[str, np.ndarray]) -> HostTensors:
        return HostTensors(values)

    def elapsed(self, step_count: torch.Tensor, decision_dt: float) -> torch.Tensor:
        steps = self.views("step_count", step_count)  # numpy: a tenth of torch's per-op cost
        return torch.from_numpy(steps.astype(np.float32) * np.float32(decision_dt))

    def time_left(self, step_count: torch.Tensor, max_cycles: int) -> np.ndarray:
        steps = self.views("step_count", step_count).astype(np.float32)  # torch's float32 ops
        one = np.float32(1.0)
        return one - np.clip(steps / np.float32(max_cycles), np.float32(0.0), one)

    def check_action(self, side: str, action: Any, num_envs: int, size: int) -> torch.Tensor:
        """`control.check_action`; float32 CPU tensors of the right shape take a numpy
        shortcut (same checks, same clipped values), anything else goes through it."""
        if (
            isinstance(action, torch.Tensor)
            and action.dtype == torch.float32
            and action.device.type == "cpu"
            and not action.requires_grad
            and tuple(action.shape) == (num_envs, size)
        ):
            values = action.numpy()
            if np.isfinite(values).all():  # clip: maximum then minimum (np.clip is slower)
                clipped = np.maximum(values, np.float32(-1.0))
                return torch.from_numpy(np.minimum(clipped, np.float32(1.0), out=clipped))
        return check_action(side, action, num_envs, size)

    def state_dict(self) -> dict[str, Any]:
        return {
            "observer": self.observer.state_dict(),
            "group_controller": self.group_controller.state_dict(),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.observer.load_state_dict(state["observer"])
        self.group_controller.load_state_dict(state["group_controller"])

    def fuses(self, strategy: AttackStrategy | None) -> bool:
        """Whether `strategy` (the adversary's, or None) has a kernel the fused step runs."""
        self._kernel = None if strategy is None else strategy_kernel(strategy)
        return self._kernel is not None

    def step_fused(
        self,
        action: torch.Tensor,
        sides: Mapping[str, Side],
        rng: BatchRandom,
        step_count: torch.Tensor,
        totals: Mapping[str, torch.Tensor],
    ) -> tuple[DecodedAction, dict[str, np.ndarray], dict[str, torch.Tensor]]:
        """Decoding, steering, simulation and observation in one kernel call
        (`kernels.step`), over the parts' own buffers and bookkeeping (so the result is
        theirs: same draws, same objects); see `Backend.step_fused`."""
        if self._kernel is None:
            raise RuntimeError("step_fused: no fused attacker (ask `fuses` first)")
        kind, settings = self._kernel
        controller, observer, simulator = self.group_controller, self.observer, self.simulator
        states, alive, out, counters = simulator.buffers(sides, len(STEP_COUNTERS))
        decode_rng = sides["commander"].rng
        decode_in, decode_out = controller.buffers(alive[0].shape, decode_rng, "commander")
        num_envs = len(counters)
        time_left = np.empty(num_envs, np.float32)  # the kernel fills it before observing
        new = ((out[0], out[2]), (out[1], out[3]))  # the observed sides: states after the step
        observe_in, observe_out = observer.buffers(*new, time_left)
        a_controls = np.empty((*alive[1].shape, 2), np.float32)
        views = self.views
        fused_step(
            (host(action), states[0], alive[0], *decode_in, *decode_out),
            (kind, states[1], alive[1], self.asset, settings, self.limits, a_controls),
            (
                simulator.dynamics,
                simulator.engagement,
                simulator.views("keys", rng.keys),
                simulator.views("counters", rng.counters),
                counters,
                *out,
            ),
            (
                views("step_count", step_count),
                float(self.config.max_cycles),
                observer.views("warm", observer.warm),
                *[views(key, totals[key]) for key in COUNTER_KEYS],
            ),
            (*observe_in, *observe_out[0], *observe_out[1], *observe_out[2:]),
            parallel_chunks(num_envs) if runs_parallel(num_envs) else 1,
        )
        simulator.install(sides, out)
        named = dict(zip(STEP_COUNTERS, np.ascontiguousarray(counters.T), strict=True))
        return controller.wrap(decode_out), named, observer.store(observe_out)


__all__ = ["HostTensors", "NumbaBackend"]
