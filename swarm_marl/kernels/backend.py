"""The numba backend of `SwarmEngagement`: simulation, observation and decoding kernels.

Each class has the interface of its torch counterpart (the engine's `_simulate_torch`,
`SwarmObserver`, `GroupController`) and keeps its state in the same torch tensors,
which cross to the kernels as `.numpy()` views (no copies). Small batches run the
kernels' serial drivers; from `PARALLEL_FROM` environments on, `prange` spreads
environments over the CPU's threads.

At B = 1 a kernel call costs a few microseconds and so does every torch op around
it, so the glue here avoids torch ops: numpy views of the long-lived tensors (random
streams, group memory) are made once (`HostViews`), outputs are fresh numpy arrays
the kernels fill completely, and bookkeeping is done on numpy views. `FusedStep`
goes further for the common case (external commander, built-in `direct`/`spread`
attackers): the whole decision step is one kernel call over the classes' own buffers.
"""

from __future__ import annotations

import operator
from typing import TYPE_CHECKING

import numpy as np
import torch

from swarm_marl.config import ScenarioConfig
from swarm_marl.control import DecodedAction, GroupController
from swarm_marl.engine import COUNTER_KEYS, STEP_COUNTERS
from swarm_marl.kernels.decode import decode, decode_params
from swarm_marl.kernels.dynamics import dynamics_params
from swarm_marl.kernels.engagement import (
    COUNT_COLUMNS,
    RANDOM_STREAMS,
    engagement_params,
    parallel_chunks,
    simulate,
)
from swarm_marl.kernels.observe import COLD, COLD_DRAWS, KEEP, WARM, observation_params, observe
from swarm_marl.kernels.step import step as fused_step
from swarm_marl.kernels.strategies import steering_params, strategy_kernel
from swarm_marl.observation import SwarmObserver, SwarmSummary
from swarm_marl.stats import GaussianMixtureFit

if TYPE_CHECKING:
    from swarm_marl.engine import SwarmEngagement


PARALLEL_FROM = 8
"""Batch size from which kernels run environments in parallel threads."""
SIDES = ("commander", "adversary")


def host(tensor: torch.Tensor) -> np.ndarray:
    """numpy view of a CPU tensor (a contiguous copy first where it is not contiguous)."""
    return (tensor if tensor.is_contiguous() else tensor.contiguous()).numpy()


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
        self,
        engine: SwarmEngagement,
        commander_controls: torch.Tensor,
        adversary_controls: torch.Tensor,
    ) -> dict[str, np.ndarray]:
        """Advance `engine`'s sides (new state tensors) and return the step's (B,) events."""
        states, alive, out, counts = self.buffers(engine)
        rng = engine.engagement_rng
        simulate(
            *states,
            *alive,
            host(commander_controls),
            host(adversary_controls),
            self.dynamics,
            self.engagement,
            self.views("keys", rng.keys),
            self.views("counters", rng.counters),
            counts,
            parallel=engine.num_envs >= PARALLEL_FROM,
            out=out,
        )
        return self.finish(engine, out, counts)

    def buffers(self, engine: SwarmEngagement, columns: int = len(COUNT_COLUMNS)) -> tuple:
        """(states, alive masks) of both sides as numpy views, new output arrays for them
        (callers may hold the old tensors, as the torch path makes new ones) and the
        (B, columns) event counts (`COUNT_COLUMNS` first)."""
        commander, adversary = engine.sides["commander"], engine.sides["adversary"]
        tensors = (commander.state, adversary.state, commander.alive, adversary.alive)
        installed = self._installed
        if installed is not None and all(map(operator.is_, tensors, installed[0])):
            arrays = installed[1]  # the sides still hold the tensors of the last step
        else:
            arrays = tuple(map(host, tensors))
        states, alive = arrays[:2], arrays[2:]
        out = tuple(map(np.empty_like, arrays))
        counts = np.empty((engine.num_envs, columns), dtype=np.int64)
        return states, alive, out, counts

    def finish(self, engine: SwarmEngagement, out: tuple, counts: np.ndarray) -> dict:
        """Advance the engagement stream, install the new side tensors, name the counts."""
        self.views("counters", engine.engagement_rng.counters)[:] += RANDOM_STREAMS
        self.install(engine, out)
        return dict(zip(COUNT_COLUMNS, np.ascontiguousarray(counts.T), strict=True))

    def install(self, engine: SwarmEngagement, out: tuple) -> None:
        """Make the kernel's new (states, alive masks) the sides' tensors."""
        commander, adversary = engine.sides["commander"], engine.sides["adversary"]
        tensors = tuple(map(torch.from_numpy, out))
        commander.state, adversary.state, commander.alive, adversary.alive = tensors
        self._installed = (tensors, out)


class NumbaObserver(SwarmObserver):
    """`SwarmObserver` whose fits, motion and vectors come from one kernel call.

    The warm-start state is the torch observer's: `_previous[side]` (the last fit,
    responsibilities included) and `_warm`; `latest[side]` is a `SwarmSummary`. Both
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
    def _previous(self) -> dict[str, GaussianMixtureFit | None]:
        self._wrap_pending()
        return self._previous_fits

    @_previous.setter
    def _previous(self, value: dict[str, GaussianMixtureFit | None]) -> None:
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
            parallel=self.num_envs >= PARALLEL_FROM,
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
        warm = self.views("warm", self._warm)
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
        self.views("warm", self._warm)[:] = True
        return self.store(outputs)

    def store(self, outputs: tuple) -> dict[str, torch.Tensor]:
        """Keep the kernel's fits (latest and next warm start), wrap the vectors."""
        *fits, obs_c, obs_a, ll, converged, fractions = outputs
        self._pending = (fits, ll, converged, fractions)
        return {"commander": torch.from_numpy(obs_c), "adversary": torch.from_numpy(obs_a)}

    def _wrap_pending(self) -> None:
        """The pending kernel outputs as `_previous` fits and `latest` summaries."""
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

    The group memory has the torch controller's form (`_memory[side]`: centroids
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
            parallel=alive.shape[0] >= PARALLEL_FROM,
        )
        return self.finish(inputs, outputs)

    def buffers(self, shape: tuple[int, int], rng, side: str | None) -> tuple[tuple, tuple]:
        """The kernel's arguments after (action, state, alive) for (B, N) units of `side`:
        (group memory, stream and settings; new output arrays), in `_decode_env`'s order."""
        num_envs, n = shape
        groups = self.max_groups
        memory = self._memory.get(side) if side is not None else None
        if memory is None:
            memory = (
                torch.zeros(num_envs, groups, self.dim),
                torch.zeros(num_envs, n, dtype=torch.int64),
                torch.zeros(num_envs, dtype=torch.int64),
            )
            if side is not None:
                self._memory[side] = memory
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


class FusedStep:
    """`SwarmEngagement.step` for an external commander against a built-in attacker with
    a kernel: decoding, steering, simulation and observation in one kernel call
    (`kernels.step`), with the wrappers' own buffers and bookkeeping above (so the
    result is theirs: same draws, same objects)."""

    def __init__(self, engine: SwarmEngagement, kind: int, settings: np.ndarray) -> None:
        self.kind, self.settings = kind, settings
        self.asset = engine.asset.double().numpy()
        self.limits = steering_params(engine.config.dynamics)

    @staticmethod
    def for_engine(engine: SwarmEngagement) -> FusedStep | None:
        """The fused step of `engine`, or None where its sides are driven otherwise."""
        from swarm_marl.drivers import ScriptedDriver

        driver = engine.drivers["adversary"]
        if engine.drivers["commander"] is not None or not isinstance(driver, ScriptedDriver):
            return None
        kernel = strategy_kernel(driver.strategy)
        return None if kernel is None else FusedStep(engine, *kernel)

    def step(
        self, engine: SwarmEngagement, action: torch.Tensor
    ) -> tuple[DecodedAction, dict[str, np.ndarray], dict[str, torch.Tensor]]:
        """Commander's checked (B, 1+4G) action → (its decoded action, the step's
        `STEP_COUNTERS`, both sides' observations). The sides' tensors, step counts,
        episode totals and random streams move on as `SwarmEngagement.step` moves them."""
        controller, observer = engine.group_controller, engine.observer
        simulator, views = engine._simulator, engine._views
        states, alive, out, counters = simulator.buffers(engine, len(STEP_COUNTERS))
        decode_rng = engine.sides["commander"].rng
        decode_in, decode_out = controller.buffers(alive[0].shape, decode_rng, "commander")
        num_envs = engine.num_envs
        time_left = np.empty(num_envs, np.float32)  # the kernel fills it before observing
        new = ((out[0], out[2]), (out[1], out[3]))  # the observed sides: states after the step
        observe_in, observe_out = observer.buffers(*new, time_left)
        a_controls = np.empty((*alive[1].shape, 2), np.float32)
        totals = engine.episode_totals
        rng = engine.engagement_rng
        fused_step(
            (host(action), states[0], alive[0], *decode_in, *decode_out),
            (self.kind, states[1], alive[1], self.asset, self.settings, self.limits, a_controls),
            (
                simulator.dynamics,
                simulator.engagement,
                simulator.views("keys", rng.keys),
                simulator.views("counters", rng.counters),
                counters,
                *out,
            ),
            (
                views("step_count", engine.step_count),
                float(engine.config.max_cycles),
                observer.views("warm", observer._warm),
                *[views(key, totals[key]) for key in COUNTER_KEYS],
            ),
            (*observe_in, *observe_out[0], *observe_out[1], *observe_out[2:]),
            parallel_chunks(num_envs) if num_envs >= PARALLEL_FROM else 1,
        )
        simulator.install(engine, out)
        named = dict(zip(STEP_COUNTERS, np.ascontiguousarray(counters.T), strict=True))
        return controller.wrap(decode_out), named, observer.store(observe_out)
