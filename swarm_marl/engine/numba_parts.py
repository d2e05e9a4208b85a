"""The numba backend's observer and group decoder: one kernel call per observation and
per side's decode, over the torch classes' state (same tensors, same warm starts)."""

from __future__ import annotations

import numpy as np
import torch

from swarm_marl.core.sides import SIDES
from swarm_marl.engine.control import DecodedAction, GroupController
from swarm_marl.engine.host_arrays import HostViews, host
from swarm_marl.engine.observation import SwarmObserver, SwarmSummary
from swarm_marl.kernels.decode import decode, decode_params
from swarm_marl.kernels.observe import COLD, COLD_DRAWS, KEEP, WARM, observation_params, observe
from swarm_marl.kernels.parallel import runs_parallel
from swarm_marl.stats import GaussianMixtureFit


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


__all__ = ["HostDecodedAction", "NumbaGroupController", "NumbaObserver"]
