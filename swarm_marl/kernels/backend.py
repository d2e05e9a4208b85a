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
    ) -> dict[str, np.ndarray]:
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
        columns = np.ascontiguousarray(counts.T)
        return dict(zip(COUNT_COLUMNS, columns, strict=True))


class NumbaObserver(SwarmObserver):
    """`SwarmObserver` whose fits, motion and vectors come from one kernel call.

    The warm-start state is the torch observer's: `_previous[side]` (the last fit,
    responsibilities included) and `_warm`; `latest[side]` is a `SwarmSummary`.
    """

    def __init__(self, config, num_envs, device, rng) -> None:
        super().__init__(config, num_envs, device, rng)
        self.params = observation_params(config, self.reg_covar)
        self.bounds = (self.low.numpy(), self.high.numpy())

    def observe(self, commander, adversary, time_left, only=None) -> dict[str, torch.Tensor]:
        """(B, D) float32 observations of both sides (see `SwarmObserver.observe`)."""
        num_envs, k = self.num_envs, self.config.observation.n_components
        previous = self._previous
        have_previous = previous["commander"] is not None
        if only is not None and have_previous:
            modes = np.full(num_envs, KEEP, dtype=np.int64)
            modes[only.numpy()] = COLD
        else:
            warm = self._warm.numpy() & have_previous
            modes = np.where(warm, WARM, COLD).astype(np.int64)
        fits, prev_resp = {}, {}
        for side, (state, _) in (("commander", commander), ("adversary", adversary)):
            n = state.shape[1]
            fit = previous[side]
            prev_resp[side] = (
                np.zeros((num_envs, n, k), np.float32)
                if fit is None
                else fit.responsibilities.contiguous().numpy()
            )
            fits[side] = _empty_fit(num_envs, n, k, fit if only is not None else None)
        ll = np.zeros((num_envs, 2), np.float32)
        converged = np.ones((num_envs, 2), np.bool_)
        if only is not None and have_previous:
            for s, side in enumerate(("commander", "adversary")):
                ll[:, s] = previous[side].mean_log_likelihood.numpy()
                converged[:, s] = previous[side].converged.numpy()
        size = self.low.shape[0]
        obs = {side: np.empty((num_envs, size), np.float32) for side in fits}
        rng = self.rng
        observe(
            commander[0].contiguous().numpy(),
            commander[1].contiguous().numpy(),
            adversary[0].contiguous().numpy(),
            adversary[1].contiguous().numpy(),
            modes,
            prev_resp["commander"],
            prev_resp["adversary"],
            rng.keys.numpy(),
            rng.counters.numpy(),
            time_left.to(torch.float32).contiguous().numpy(),
            self.params,
            *self.bounds,
            fits["commander"],
            fits["adversary"],
            obs["commander"],
            obs["adversary"],
            ll,
            converged,
            parallel=num_envs >= PARALLEL_FROM,
        )
        rng.counters.numpy()[modes == COLD] += COLD_DRAWS
        self._warm[:] = True
        for s, (side, (_, alive)) in enumerate(
            (("commander", commander), ("adversary", adversary))
        ):
            weights, means, cov, resp, motion = (torch.from_numpy(a) for a in fits[side])
            fit = GaussianMixtureFit(
                weights, means, cov, torch.from_numpy(ll[:, s]), 0,
                torch.from_numpy(converged[:, s]), resp,
            )  # fmt: skip
            previous[side] = fit
            fraction = alive.to(torch.float32).mean(1)
            self.latest[side] = SwarmSummary(fit=fit, alive_fraction=fraction, motion=motion)
        return {side: torch.from_numpy(vector) for side, vector in obs.items()}


def _empty_fit(num_envs: int, n: int, k: int, keep: GaussianMixtureFit | None) -> tuple:
    """Output arrays of one side's fit; copies of `keep`'s rows where given (KEEP mode)."""
    if keep is not None:
        arrays = (keep.weights, keep.means, keep.covariances, keep.responsibilities)
        copies = tuple(a.to(torch.float32).contiguous().numpy().copy() for a in arrays)
        return (*copies, np.zeros((num_envs, k, 3), np.float32))
    return (
        np.zeros((num_envs, k), np.float32),
        np.zeros((num_envs, k, 2), np.float32),
        np.zeros((num_envs, k, 2, 2), np.float32),
        np.zeros((num_envs, n, k), np.float32),
        np.zeros((num_envs, k, 3), np.float32),
    )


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
        controls = np.empty((num_envs, n, 2), np.float32)
        slots = np.empty((num_envs, n), np.int64)
        means = np.empty((num_envs, groups, 2), np.float32)
        stds = np.empty((num_envs, groups, 2), np.float32)
        cold = np.zeros(num_envs, np.bool_)
        formed = np.empty(num_envs, np.int64)
        requested = np.empty(num_envs, np.int64)
        decode(
            action.contiguous().numpy(),
            state.contiguous().numpy(),
            alive.contiguous().numpy(),
            *(m.numpy() for m in memory),
            rng.keys.numpy(),
            rng.counters.numpy(),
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
        rng.counters.numpy()[:] += 1 + cold
        return DecodedAction(
            controls=torch.from_numpy(controls),
            slots=torch.from_numpy(slots),
            group_count=torch.from_numpy(formed),
            requested_groups=torch.from_numpy(requested),
            means=torch.from_numpy(means),
            stds=torch.from_numpy(stds),
        )
