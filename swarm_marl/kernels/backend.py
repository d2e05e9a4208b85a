"""The numba backend of `SwarmEngagement`: simulation, observation and decoding kernels.

Each class has the interface of its torch counterpart (the engine's `_simulate_torch`,
`SwarmObserver`, `GroupController`) and keeps its state in the same torch tensors,
which cross to the kernels as `.numpy()` views (no copies). Small batches run the
kernels' serial drivers; from `PARALLEL_FROM` environments on, `prange` spreads
environments over the CPU's threads.

At B = 1 a kernel call costs a few microseconds and so does every torch op around
it, so the glue here avoids torch ops: numpy views of the long-lived tensors (random
streams, group memory) are made once (`HostViews`), outputs are fresh numpy arrays
the kernels fill completely, and bookkeeping is done on numpy views.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import torch

from swarm_marl.config import ScenarioConfig
from swarm_marl.control import DecodedAction, GroupController
from swarm_marl.kernels.decode import decode, decode_params
from swarm_marl.kernels.dynamics import dynamics_params
from swarm_marl.kernels.engagement import (
    COUNT_COLUMNS,
    RANDOM_STREAMS,
    engagement_params,
    simulate,
)
from swarm_marl.kernels.observe import COLD, COLD_DRAWS, KEEP, WARM, observation_params, observe
from swarm_marl.observation import SwarmObserver, SwarmSummary
from swarm_marl.stats import GaussianMixtureFit

if TYPE_CHECKING:
    from swarm_marl.engine import SwarmEngagement

PARALLEL_FROM = 8
"""Batch size from which kernels run environments in parallel threads."""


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

    def step(
        self,
        engine: SwarmEngagement,
        commander_controls: torch.Tensor,
        adversary_controls: torch.Tensor,
    ) -> dict[str, np.ndarray]:
        """Advance `engine`'s sides (new state tensors) and return the step's (B,) events."""
        commander, adversary = engine.sides["commander"], engine.sides["adversary"]
        state_in = tuple(host(t) for t in (commander.state, adversary.state))
        alive_in = tuple(host(t) for t in (commander.alive, adversary.alive))
        # New arrays, as the torch path makes new tensors: callers may hold the old ones.
        out = tuple(np.empty_like(a) for a in (*state_in, *alive_in))
        counts = np.empty((engine.num_envs, len(COUNT_COLUMNS)), dtype=np.int64)
        rng = engine.engagement_rng
        counters = self.views("counters", rng.counters)
        simulate(
            *state_in,
            *alive_in,
            host(commander_controls),
            host(adversary_controls),
            self.dynamics,
            self.engagement,
            self.views("keys", rng.keys),
            counters,
            counts,
            parallel=engine.num_envs >= PARALLEL_FROM,
            out=out,
        )
        counters += RANDOM_STREAMS
        commander.state, adversary.state, commander.alive, adversary.alive = (
            torch.from_numpy(a) for a in out
        )
        return dict(zip(COUNT_COLUMNS, np.ascontiguousarray(counts.T), strict=True))


class NumbaObserver(SwarmObserver):
    """`SwarmObserver` whose fits, motion and vectors come from one kernel call.

    The warm-start state is the torch observer's: `_previous[side]` (the last fit,
    responsibilities included) and `_warm`; `latest[side]` is a `SwarmSummary`.
    """

    def __init__(self, config, num_envs, device, rng) -> None:
        super().__init__(config, num_envs, device, rng)
        self.params = observation_params(config, self.reg_covar)
        self.bounds = (self.low.numpy(), self.high.numpy())
        self.views = HostViews()

    def observe(self, commander, adversary, time_left, only=None) -> dict[str, torch.Tensor]:
        """(B, D) float32 observations of both sides (see `SwarmObserver.observe`)."""
        num_envs, k = self.num_envs, self.config.observation.n_components
        previous = self._previous
        have_previous = previous["commander"] is not None
        keep = only is not None and have_previous  # the others keep their fit
        warm = self.views("warm", self._warm)
        if keep:
            modes = np.full(num_envs, KEEP, dtype=np.int64)
            modes[host(only)] = COLD
        elif have_previous:
            modes = np.where(warm, WARM, COLD)
        else:
            modes = np.full(num_envs, COLD, dtype=np.int64)
        sides = {"commander": commander, "adversary": adversary}
        fits, prev_resp = {}, {}
        for side, (state, _) in sides.items():
            n = state.shape[1]
            fit = previous[side]
            prev_resp[side] = (
                np.zeros((num_envs, n, k), np.float32)
                if fit is None
                else host(fit.responsibilities)
            )
            fits[side] = _empty_fit(num_envs, n, k, fit if keep else None)
        ll = np.empty((num_envs, 2), np.float32)
        converged = np.empty((num_envs, 2), np.bool_)
        if keep:
            for s, side in enumerate(sides):
                ll[:, s] = host(previous[side].mean_log_likelihood)
                converged[:, s] = host(previous[side].converged)
        fractions = np.empty((num_envs, 2), np.float32)
        size = self.low.shape[0]
        obs = {side: np.empty((num_envs, size), np.float32) for side in sides}
        rng = self.rng
        counters = self.views("counters", rng.counters)
        observe(
            host(commander[0]),
            host(commander[1]),
            host(adversary[0]),
            host(adversary[1]),
            modes,
            prev_resp["commander"],
            prev_resp["adversary"],
            self.views("keys", rng.keys),
            counters,
            host(time_left.to(torch.float32)) if isinstance(time_left, torch.Tensor) else time_left,
            self.params,
            *self.bounds,
            fits["commander"],
            fits["adversary"],
            obs["commander"],
            obs["adversary"],
            ll,
            converged,
            fractions,
            parallel=num_envs >= PARALLEL_FROM,
        )
        counters += np.where(modes == COLD, COLD_DRAWS, 0)
        warm[:] = True
        for s, side in enumerate(sides):
            weights, means, cov, resp, motion = (torch.from_numpy(a) for a in fits[side])
            fit = GaussianMixtureFit(
                weights, means, cov, torch.from_numpy(ll[:, s]), 0,
                torch.from_numpy(converged[:, s]), resp,
            )  # fmt: skip
            previous[side] = fit
            fraction = torch.from_numpy(fractions[:, s])
            self.latest[side] = SwarmSummary(fit=fit, alive_fraction=fraction, motion=motion)
        return {side: torch.from_numpy(vector) for side, vector in obs.items()}


def _empty_fit(num_envs: int, n: int, k: int, keep: GaussianMixtureFit | None) -> tuple:
    """Output arrays of one side's fit (the kernel fills them); copies of `keep`'s rows
    where given (KEEP mode: the kernel leaves kept rows as they are)."""
    if keep is not None:
        arrays = (keep.weights, keep.means, keep.covariances, keep.responsibilities)
        copies = tuple(a.to(torch.float32).contiguous().numpy().copy() for a in arrays)
        return (*copies, np.zeros((num_envs, k, 3), np.float32))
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
        num_envs, n = alive.shape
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
        counters = views(keys[4], rng.counters)
        controls = np.empty((num_envs, n, 2), np.float32)
        slots = np.empty((num_envs, n), np.int64)
        means = np.empty((num_envs, groups, 2), np.float32)
        stds = np.empty((num_envs, groups, 2), np.float32)
        cold = np.empty(num_envs, np.bool_)
        formed = np.empty(num_envs, np.int64)
        requested = np.empty(num_envs, np.int64)
        decode(
            host(action),
            host(state),
            host(alive),
            *memory_views,
            views(keys[3], rng.keys),
            counters,
            self.params,
            controls,
            slots,
            means,
            stds,
            cold,
            formed,
            requested,
            parallel=num_envs >= PARALLEL_FROM,
        )
        counters += 1 + cold
        return DecodedAction(
            controls=torch.from_numpy(controls),
            slots=torch.from_numpy(slots),
            group_count=torch.from_numpy(formed),
            requested_groups=torch.from_numpy(requested),
            means=torch.from_numpy(means),
            stds=torch.from_numpy(stds),
        )
