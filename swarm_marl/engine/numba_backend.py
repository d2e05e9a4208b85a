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
from swarm_marl.core.sides import SIDES
from swarm_marl.engine.control import DecodedAction, GroupController, check_action
from swarm_marl.engine.observation import SwarmObserver, SwarmSummary
from swarm_marl.engine.outcome import COUNTER_KEYS, STEP_COUNTERS
from swarm_marl.kernels.decode import decode, decode_params
from swarm_marl.kernels.dynamics import dynamics_params
from swarm_marl.kernels.engagement import (
    COUNT_COLUMNS,
    RANDOM_STREAMS,
    engagement_params,
    simulate,
)
from swarm_marl.kernels.observe import COLD, COLD_DRAWS, KEEP, WARM, observation_params, observe
from swarm_marl.kernels.parallel import parallel_chunks, runs_parallel
from swarm_marl.kernels.step import step as fused_step
from swarm_marl.kernels.strategies import steering_params
from swarm_marl.stats import GaussianMixtureFit

if TYPE_CHECKING:
    from swarm_marl.adversaries import AttackStrategy
    from swarm_marl.core.rng import BatchRandom
    from swarm_marl.core.sides import Side
    from swarm_marl.profiling import PhaseTimer


def host(tensor: torch.Tensor) -> np.ndarray:
    """numpy view of a CPU tensor (a contiguous copy first where it is not contiguous)."""
    return (tensor if tensor.is_contiguous() else tensor.contiguous()).numpy()


class HostTensors(Mapping[str, torch.Tensor]):
    """Read-only mapping of (B,) numpy arrays seen as CPU tensors that share their
    memory, each made on its first read (at B = 1 making a tensor costs more than the
    step's arithmetic, and most steps' counters and reward terms are never read)."""

    def __init__(self, arrays: dict[str, np.ndarray]) -> None:
        self._arrays = arrays
        self._tensors: dict[str, torch.Tensor] = {}

    def __getitem__(self, key: str) -> torch.Tensor:
        tensor = self._tensors.get(key)
        if tensor is None:
            tensor = self._tensors[key] = torch.from_numpy(self._arrays[key])
        return tensor

    def __iter__(self):
        return iter(self._arrays)

    def __len__(self) -> int:
        return len(self._arrays)

    def __repr__(self) -> str:
        return f"HostTensors({dict(self)!r})"


class HostViews:
    """numpy views of long-lived CPU tensors, made once per tensor object.

    A tensor updated in place keeps its view; one replaced by a new tensor (e.g.
    `load_step_state`) gets a new view on its next lookup.
    """

    def __init__(self) -> None:
        self._views: dict[str, tuple[torch.Tensor, np.ndarray]] = {}

    def __call__(self, name: str, tensor: torch.Tensor) -> np.ndarray:
        entry = self._views.get(name)
        if entry is None or entry[0] is not tensor:
            entry = (tensor, host(tensor))
            self._views[name] = entry
        return entry[1]

    def __getstate__(self) -> dict:
        return {"_views": {}}  # a copied tensor no longer shares memory with a copied view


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


class NumbaObserver(SwarmObserver):
    """`SwarmObserver` whose fits, motion and vectors come from one kernel call.

    The warm-start state is the torch observer's: `previous[side]` (the last fit,
    responsibilities included) and `warm`; `latest[side]` is a `SwarmSummary`. Both
    are made from the kernel's arrays when first read after a step (most steps only
    need the arrays, for the next warm start), so a step makes no tensors for them.
    """

    @property
    def latest(self) -> dict[str, SwarmSummary]:
        self._wrap_pending()
        return self._latest

    @latest.setter
    def latest(self, value: dict[str, SwarmSummary]) -> None:
        self._wrap_pending()
        self._latest = value

    @property
    def previous(self) -> dict[str, GaussianMixtureFit | None]:
        self._wrap_pending()
        return self._previous_fits

    @previous.setter
    def previous(self, value: dict[str, GaussianMixtureFit | None]) -> None:
        self._wrap_pending()
        self._previous_fits = value

    def __init__(self, config, num_envs, device, rng) -> None:
        self._pending: tuple | None = None  # the latest kernel outputs, not yet wrapped
        super().__init__(config, num_envs, device, rng)
        self.params = observation_params(config, self.reg_covar)
        self.bounds = (self.low.numpy(), self.high.numpy())
        self.views = HostViews()

    def observe(self, commander, adversary, time_left, only=None) -> dict[str, torch.Tensor]:
        """(B, D) float32 observations of both sides (see `SwarmObserver.observe`)."""
        inputs, outputs = self.buffers(commander, adversary, time_left, only)
        observe(
            host(commander[0]),
            host(commander[1]),
            host(adversary[0]),
            host(adversary[1]),
            *inputs,
            *outputs,
            parallel=runs_parallel(self.num_envs),
        )
        return self.finish(inputs, outputs)

    def buffers(self, commander, adversary, time_left, only=None) -> tuple[tuple, tuple]:
        """The kernel's arguments after the sides' states: (inputs, outputs) in
        `_observe_env`'s order, from the warm-start state and `only` (KEEP rows)."""
        num_envs, k = self.num_envs, self.config.observation.n_components
        pending = self._pending
        if only is not None:  # KEEP rows copy the previous fit's tensors
            self._wrap_pending()
            pending = None
        previous = self._previous_fits
        have_previous = pending is not None or previous["commander"] is not None
        keep = only is not None and have_previous  # the others keep their fit
        warm = self.views("warm", self.warm)
        if keep:
            modes = np.full(num_envs, KEEP, dtype=np.int64)
            modes[host(only)] = COLD
        elif have_previous:
            modes = np.where(warm, WARM, COLD)
        else:
            modes = np.full(num_envs, COLD, dtype=np.int64)
        fits, prev_resp = [], []
        for s, (side, (state, _)) in enumerate(zip(SIDES, (commander, adversary), strict=True)):
            n = state.shape[1]
            fit = previous[side]
            if pending is not None:
                prev_resp.append(pending[0][s][3])  # the last fit's responsibilities
            elif fit is None:
                prev_resp.append(np.zeros((num_envs, n, k), np.float32))
            else:
                prev_resp.append(host(fit.responsibilities))
            kept = (fit, self._latest[side].motion) if keep else None
            fits.append(_empty_fit(num_envs, n, k, kept))
        ll = np.empty((num_envs, 2), np.float32)
        converged = np.empty((num_envs, 2), np.bool_)
        if keep:
            for s, side in enumerate(SIDES):
                ll[:, s] = host(previous[side].mean_log_likelihood)
                converged[:, s] = host(previous[side].converged)
        size = self.low.shape[0]
        rng = self.rng
        if isinstance(time_left, torch.Tensor):
            time_left = host(time_left.to(torch.float32))
        inputs = (
            modes,
            *prev_resp,
            self.views("keys", rng.keys),
            self.views("counters", rng.counters),
            time_left,
            self.params,
            *self.bounds,
        )
        observations = tuple(np.empty((num_envs, size), np.float32) for _ in SIDES)
        fractions = np.empty((num_envs, 2), np.float32)
        return inputs, (*fits, *observations, ll, converged, fractions)

    def finish(self, inputs: tuple, outputs: tuple) -> dict[str, torch.Tensor]:
        """Advance cold environments' streams, then `store`."""
        modes, counters = inputs[0], inputs[4]
        counters += np.where(modes == COLD, COLD_DRAWS, 0)
        self.views("warm", self.warm)[:] = True
        return self.store(outputs)

    def store(self, outputs: tuple) -> dict[str, torch.Tensor]:
        """Keep the kernel's fits (latest and next warm start), wrap the vectors."""
        *fits, obs_c, obs_a, ll, converged, fractions = outputs
        self._pending = (fits, ll, converged, fractions)
        return {"commander": torch.from_numpy(obs_c), "adversary": torch.from_numpy(obs_a)}

    def _wrap_pending(self) -> None:
        """The pending kernel outputs as `previous` fits and `latest` summaries."""
        pending, self._pending = self._pending, None
        if pending is None:
            return
        fits, ll, converged, fractions = pending
        for s, side in enumerate(SIDES):
            weights, means, cov, resp, motion = map(torch.from_numpy, fits[s])
            fit = GaussianMixtureFit(
                weights, means, cov, torch.from_numpy(ll[:, s]), 0,
                torch.from_numpy(converged[:, s]), resp,
            )  # fmt: skip
            self._previous_fits[side] = fit
            fraction = torch.from_numpy(fractions[:, s])
            self._latest[side] = SwarmSummary(fit=fit, alive_fraction=fraction, motion=motion)


def _empty_fit(
    num_envs: int, n: int, k: int, keep: tuple[GaussianMixtureFit, torch.Tensor] | None
) -> tuple:
    """Output arrays of one side's fit and motion (the kernel fills them); copies of
    `keep`'s (previous fit, its motion) where given (KEEP mode: the kernel leaves kept
    rows as they are)."""
    if keep is not None:
        fit, motion = keep
        arrays = (fit.weights, fit.means, fit.covariances, fit.responsibilities, motion)
        return tuple(a.to(torch.float32).contiguous().numpy().copy() for a in arrays)
    return (
        np.empty((num_envs, k), np.float32),
        np.empty((num_envs, k, 2), np.float32),
        np.empty((num_envs, k, 2, 2), np.float32),
        np.empty((num_envs, n, k), np.float32),
        np.empty((num_envs, k, 3), np.float32),
    )


_DECODE_VIEWS = ("centroids", "labels", "counts", "keys", "counters")  # per side


class NumbaGroupController(GroupController):
    """`GroupController` whose decoding runs in one kernel call per side.

    The group memory has the torch controller's form (`memory[side]`: centroids
    (B, G, D), labels (B, N), group counts (B,)), so `warm_start` and `forget` work as
    they do there.
    """

    def __init__(self, config, device) -> None:
        super().__init__(config, device)
        self.params = decode_params(config)
        self.dim = 2 if config.action.group_features == "positions" else 4
        self.views = HostViews()
        self._view_keys: dict[str | None, tuple[str, ...]] = {}

    def decode(self, action, state, alive, rng, side=None) -> DecodedAction:
        """(B, 1+4G) clipped action, (B, N, 5) state, (B, N) alive → per-unit controls."""
        inputs, outputs = self.buffers(alive.shape, rng, side)
        decode(
            host(action),
            host(state),
            host(alive),
            *inputs,
            *outputs,
            parallel=runs_parallel(alive.shape[0]),
        )
        return self.finish(inputs, outputs)

    def buffers(self, shape: tuple[int, int], rng, side: str | None) -> tuple[tuple, tuple]:
        """The kernel's arguments after (action, state, alive) for (B, N) units of `side`:
        (group memory, stream and settings; new output arrays), in `_decode_env`'s order."""
        num_envs, n = shape
        groups = self.max_groups
        memory = self.memory.get(side) if side is not None else None
        if memory is None:
            memory = (
                torch.zeros(num_envs, groups, self.dim),
                torch.zeros(num_envs, n, dtype=torch.int64),
                torch.zeros(num_envs, dtype=torch.int64),
            )
            if side is not None:
                self.memory[side] = memory
        views = self.views
        keys = self._view_keys.get(side)
        if keys is None:
            keys = self._view_keys[side] = tuple(f"{side}.{name}" for name in _DECODE_VIEWS)
        memory_views = [views(key, m) for key, m in zip(keys, memory, strict=False)]
        inputs = (*memory_views, views(keys[3], rng.keys), views(keys[4], rng.counters))
        outputs = (
            np.empty((num_envs, n, 2), np.float32),  # controls
            np.empty((num_envs, n), np.int64),  # slots
            np.empty((num_envs, groups, 2), np.float32),  # means
            np.empty((num_envs, groups, 2), np.float32),  # stds
            np.empty(num_envs, np.bool_),  # cold k-means start
            np.empty(num_envs, np.int64),  # groups formed
            np.empty(num_envs, np.int64),  # groups requested
        )
        return (*inputs, self.params), outputs

    @staticmethod
    def finish(inputs: tuple, outputs: tuple) -> DecodedAction:
        """Advance the side's stream (one draw, two after a cold k-means), wrap the arrays."""
        counters, cold = inputs[4], outputs[4]
        counters += 1 + cold
        return NumbaGroupController.wrap(outputs)

    @staticmethod
    def wrap(outputs: tuple) -> DecodedAction:
        """The kernel's outputs as a `DecodedAction`."""
        controls, slots, means, stds, _, formed, requested = outputs
        return HostDecodedAction(
            controls=controls,
            slots=slots,
            group_count=formed,
            requested_groups=requested,
            means=means,
            stds=stds,
        )


class HostDecodedAction(DecodedAction):
    """A `DecodedAction` over the kernel's numpy arrays: each field becomes a CPU tensor
    sharing the array's memory when first read (most steps read one field or none)."""

    def __init__(self, **fields: np.ndarray | torch.Tensor) -> None:
        self.__dict__["_arrays"] = fields

    def __getattr__(self, name: str) -> torch.Tensor:
        arrays = self.__dict__.get("_arrays")
        if arrays is None or name not in arrays:
            raise AttributeError(name)
        value = arrays[name]
        tensor = value if isinstance(value, torch.Tensor) else torch.from_numpy(value)
        self.__dict__[name] = tensor
        return tensor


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
        self.config, self.num_envs = config, num_envs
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


__all__ = ["NumbaBackend"]
