"""Observations: Gaussian-mixture summaries of both swarms (paper §III.A, Eq. rlstate).

Layout of one side's vector (own swarm first, then the other swarm; the slice of each
part is `observation_layout(config)[name]`, the one place that defines it):

* paper part, 2 × 6K numbers (K = `observation.n_components`, 3 by default → 36):
  per swarm, per component `[μx, μy, σxx, σxy, σyx, σyy]`;
* extended part (`layout: extended`, the default), 8K + 3 more: per swarm the K mixture
  weights, then own alive fraction, other alive fraction, fraction of time left, then
  per swarm, per component, the responsibility-weighted mean motion
  `[v cos θ / v_max, v sin θ / v_max, ω / ω_max]` (0 for an empty component).

With `observation.groups`, `own_groups` follows: per group slot of the side's last
decoded action, `GROUP_FIELDS` of its alive units (`group_block`; zeros before the
side's first decode of an episode, and for a side without decoded groups).

The motion part is not in the paper: with second-order controls (the action sets
accelerations) a policy that sees positions only cannot tell where its groups are
heading or how fast they turn.

Positions are divided by the map width (x) and height (y), so the map spans
[-0.5, 0.5]²; covariances are those of the normalised positions. Components are in
canonical order (by μx). The GMM is warm-started from the previous decision step and
cold-started (seeded k-means++) after a reset. The warm start carries each unit's
previous responsibilities over to its new position (one M-step), so components move
with their units. Empty components and swarms follow the encoding of
`swarm_marl.stats.gmm` (weight 0, mean at the swarm centroid or the map centre,
covariance = the floor), so the vector is always finite and inside
`observation_bounds`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import torch

from swarm_marl.config import ScenarioConfig
from swarm_marl.core.dynamics import OMEGA, THETA, V
from swarm_marl.core.geometry import POSITION, heading_vectors
from swarm_marl.core.observation_layout import (  # the layout names, re-exported here too
    COMPONENT_COVARIANCE,
    COMPONENT_MEAN,
    GMM_FIELDS,
    GROUP_FIELDS,
    MIXTURE_FIELDS,
    MOTION_FIELDS,
    covariance_floor,
    observation_bounds,
    observation_layout,
    observation_size,
    position_scale,
)
from swarm_marl.core.rng import BatchRandom
from swarm_marl.stats import GaussianMixtureFit, get_backend
from swarm_marl.stats.gmm import responsibilities


@dataclass
class SwarmSummary:
    """One side's fitted mixture in normalised coordinates, plus its alive fraction."""

    fit: GaussianMixtureFit
    alive_fraction: torch.Tensor  # (B,)
    motion: torch.Tensor  # (B, K, 3) mean [vx / v_max, vy / v_max, ω / ω_max] per component

    def flat(self) -> torch.Tensor:
        """(B, 6K) `[μx, μy, σxx, σxy, σyx, σyy]` per component."""
        cov = self.fit.covariances.flatten(-2)  # (B, K, 4)
        return torch.cat([self.fit.means, cov], dim=-1).flatten(1)


class SwarmObserver:
    """Fits both swarms each decision step, warm-starting from the previous fit."""

    def __init__(
        self, config: ScenarioConfig, num_envs: int, device: torch.device, rng: BatchRandom
    ) -> None:
        self.config = config
        self.num_envs = num_envs
        self.device = device
        self.rng = rng
        self.backend = get_backend(config.stats_backend)
        self.scale = torch.tensor(position_scale(config), device=device)
        self.layout = observation_layout(config)
        self.reg_covar = covariance_floor(config)
        self.low, self.high = (
            torch.as_tensor(b, device=device) for b in observation_bounds(config)
        )
        self.previous: dict[str, GaussianMixtureFit | None] = {
            "commander": None,
            "adversary": None,
        }
        self.warm = torch.zeros(num_envs, dtype=torch.bool, device=device)
        self.latest: dict[str, SwarmSummary] = {}

    def reset(self, env_ids: torch.Tensor) -> None:
        """Forget the warm start of `env_ids` (their next fit starts cold)."""
        self.warm[env_ids] = False

    def state_dict(self) -> dict[str, Any]:
        """The warm-start state as copies in plain dicts of tensors: `warm`, each side's
        previous fit (the next step's warm start) and latest summary (what observations,
        pictures and the heuristic read). `load_state_dict` puts it back."""
        previous, latest = self.previous, self.latest
        summaries = {}
        for side, summary in latest.items():
            shared = summary.fit is previous.get(side)  # the usual case: one fit, both roles
            summaries[side] = {
                "fit": "previous" if shared else fit_state(summary.fit),
                "alive_fraction": copy_tensor(summary.alive_fraction),
                "motion": copy_tensor(summary.motion),
            }
        return {
            "warm": copy_tensor(self.warm),
            "previous": {side: fit_state(fit) for side, fit in previous.items()},
            "latest": summaries,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Set what `state_dict` returned as the observer's warm-start state."""
        warm = state["warm"]
        if tuple(warm.shape) != tuple(self.warm.shape):
            raise ValueError(f"observer state of {tuple(warm.shape)} envs, not {self.num_envs}")
        previous = {side: fit_from_state(fit) for side, fit in state["previous"].items()}
        latest = {}
        for side, summary in state["latest"].items():
            fit = summary["fit"]
            latest[side] = SwarmSummary(
                fit=previous[side] if isinstance(fit, str) else fit_from_state(fit),
                alive_fraction=copy_tensor(summary["alive_fraction"]),
                motion=copy_tensor(summary["motion"]),
            )
        self.warm.copy_(warm)  # in place: the numba kernels hold a view of it
        self.previous = previous
        self.latest = latest

    def summarise(
        self,
        side: str,
        state: torch.Tensor,
        alive: torch.Tensor,
        only: torch.Tensor | None = None,
    ) -> SwarmSummary:
        """Fit one side's (B, N, 5) swarm; stores the fit for the next warm start.

        `only`: refit just these environments (freshly reset, so cold) and keep the
        others' latest fit as it is - for partial resets between steps.
        """
        cfg = self.config.observation
        points = state[..., POSITION] / self.scale
        options = dict(tol=cfg.tol, max_iter=cfg.max_iter, reg_covar=self.reg_covar)
        previous = self.previous[side]
        warm = self.warm if previous is not None else torch.zeros_like(self.warm)
        if only is not None and previous is not None:
            fit = (
                previous
                if only.numel() == 0
                else self._refit_some(points, alive, previous, only, options)
            )
        elif bool(warm.all()) and self.backend.name == "torch":
            options["max_iter"] = cfg.warm_max_iter
            fit = self.backend.fit_gmm(
                points, alive, cfg.n_components, **_warm_start(previous), **options
            )
        elif bool(warm.any()) and self.backend.name == "torch":
            fit = self._fit_mixed(points, alive, previous, warm, options)
        else:
            fit = self.backend.fit_gmm(points, alive, cfg.n_components, rng=self.rng, **options)
        self.previous[side] = fit
        alive_fraction = alive.float().mean(1)
        motion = self._motion(fit, points, state, alive)
        summary = SwarmSummary(fit=fit, alive_fraction=alive_fraction, motion=motion)
        self.latest[side] = summary
        return summary

    def _motion(self, fit, points, state, alive) -> torch.Tensor:
        """(B, K, 3) responsibility-weighted mean motion of each component."""
        resp = fit.responsibilities
        if resp is None:
            resp = responsibilities(fit, points, alive)
        limits = self.config.dynamics
        speed = state[..., V, None] / limits.v_max
        unit_motion = torch.cat(
            [speed * heading_vectors(state[..., THETA]), state[..., OMEGA, None]], -1
        ) * state.new_tensor([1.0, 1.0, 1.0 / limits.omega_max])
        mass = resp.sum(1)[..., None]  # (B, K, 1)
        total = resp.transpose(1, 2) @ unit_motion  # (B, K, 3)
        return torch.where(mass > 0, total / mass.clamp_min(1e-12), 0.0)

    def _refit_some(self, points, alive, previous, env_ids, options) -> GaussianMixtureFit:
        """Cold-fit `env_ids` and merge them into `previous` (other rows unchanged)."""
        n = self.config.observation.n_components
        rng = self.rng.subset(env_ids)
        fresh = self.backend.fit_gmm(points[env_ids], alive[env_ids], n, rng=rng, **options)
        return _merge_fits(previous, {env_ids: fresh})

    def _fit_mixed(self, points, alive, previous, warm, options) -> GaussianMixtureFit:
        """Warm-start the environments that have a previous fit, cold-start the others."""
        n = self.config.observation.n_components
        warm_ids, cold_ids = torch.nonzero(warm).squeeze(1), torch.nonzero(~warm).squeeze(1)
        init = _warm_start(_select(previous, warm_ids))
        hot_options = {**options, "max_iter": self.config.observation.warm_max_iter}
        hot = self.backend.fit_gmm(points[warm_ids], alive[warm_ids], n, **init, **hot_options)
        cold_rng = self.rng.subset(cold_ids)
        cold = self.backend.fit_gmm(points[cold_ids], alive[cold_ids], n, rng=cold_rng, **options)
        return _merge_fits(previous, {warm_ids: hot, cold_ids: cold})

    def observe(
        self,
        commander: tuple[torch.Tensor, torch.Tensor],
        adversary: tuple[torch.Tensor, torch.Tensor],
        time_left: torch.Tensor,
        only: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
        """(B, D) float32 observations of both sides from (state, alive) pairs.

        `only`: environments to refit (after a partial reset); the others keep their fit.
        """
        own = self.summarise("commander", *commander, only=only)
        other = self.summarise("adversary", *adversary, only=only)
        self.warm[:] = True
        views = {"commander": (own, other), "adversary": (other, own)}
        return {side: self._vector(a, b, time_left) for side, (a, b) in views.items()}

    def _vector(self, own: SwarmSummary, other: SwarmSummary, time_left: torch.Tensor):
        """(B, D) one side's observation, its parts in `observation_layout` order."""
        parts = {"own_mixture": own.flat(), "other_mixture": other.flat()}
        if self.config.observation.layout == "extended":
            parts.update(
                own_weights=own.fit.weights,
                other_weights=other.fit.weights,
                own_alive=own.alive_fraction[:, None],
                other_alive=other.alive_fraction[:, None],
                time_left=time_left[:, None],
                own_motion=own.motion.flatten(1),
                other_motion=other.motion.flatten(1),
            )
        if "own_groups" in self.layout:  # zeros here: the engine fills it in
            width = self.layout["own_groups"].stop - self.layout["own_groups"].start
            parts["own_groups"] = own.motion.new_zeros(own.motion.shape[0], width)
        vector = torch.cat([parts[name] for name in self.layout], dim=1).to(torch.float32)
        vector = torch.nan_to_num(vector, nan=0.0)  # defensive: the fit is finite by design
        return torch.maximum(torch.minimum(vector, self.high), self.low)


def group_block(
    config: ScenarioConfig, state: torch.Tensor, alive: torch.Tensor, slots: torch.Tensor
) -> torch.Tensor:
    """(B, G × `GROUP_FIELDS`) what each group slot's alive units do now.

    state (B, N, 5), alive (B, N), slots (B, N) the last decode's slot per unit (-1: none).
    An empty slot is all zeros; so is every slot of a side with no alive unit.
    """
    groups, limits = config.action.max_groups, config.dynamics
    member = torch.nn.functional.one_hot(slots.clamp_min(0), groups).to(state.dtype)
    member = member * (alive & (slots >= 0))[..., None].to(state.dtype)  # (B, N, G)
    size = member.sum(1)  # (B, G)
    scale = state.new_tensor(position_scale(config))
    unit = torch.cat(
        [
            state[..., POSITION] / scale,
            heading_vectors(state[..., THETA]),
            state[..., V, None] / limits.v_max,
            state[..., OMEGA, None] / limits.omega_max,
        ],
        dim=-1,
    )  # (B, N, 6)
    mean = (member.transpose(1, 2) @ unit) / size.clamp_min(1.0)[..., None]  # (B, G, 6)
    share = size / alive.sum(1, keepdim=True).clamp_min(1).to(state.dtype)
    return torch.cat([share[..., None], mean], dim=-1).flatten(1)


def copy_tensor(tensor: torch.Tensor) -> torch.Tensor:
    """A contiguous copy (the numba kernels read and write state through `.numpy()`)."""
    return tensor.clone(memory_format=torch.contiguous_format)


_FIT_TENSORS = ("weights", "means", "covariances", "mean_log_likelihood", "converged")


def fit_state(fit: GaussianMixtureFit | None) -> dict[str, Any] | None:
    """A mixture fit as a plain dict of tensor copies (None stays None)."""
    if fit is None:
        return None
    state: dict[str, Any] = {name: copy_tensor(getattr(fit, name)) for name in _FIT_TENSORS}
    resp = fit.responsibilities
    state["responsibilities"] = None if resp is None else copy_tensor(resp)
    state["n_iter"] = int(fit.n_iter)
    return state


def fit_from_state(state: Mapping[str, Any] | None) -> GaussianMixtureFit | None:
    """Inverse of `fit_state`."""
    if state is None:
        return None
    resp = state["responsibilities"]
    return GaussianMixtureFit(
        **{name: copy_tensor(state[name]) for name in _FIT_TENSORS},
        n_iter=int(state["n_iter"]),
        responsibilities=None if resp is None else copy_tensor(resp),
    )


def _warm_start(previous: GaussianMixtureFit) -> dict:
    """`fit_gmm` keywords warm-starting from the previous decision step's fit.

    Units keep their identity between steps, so the previous responsibilities applied
    to the units' new positions move each component with its units; without them
    (another backend's fit), EM starts from the previous parameters.
    """
    if previous.responsibilities is None:
        return {"init": previous}
    return {"init_responsibilities": previous.responsibilities}


def _select(fit: GaussianMixtureFit, env_ids: torch.Tensor) -> GaussianMixtureFit:
    """The rows `env_ids` of a fit."""
    resp = fit.responsibilities
    return GaussianMixtureFit(
        fit.weights[env_ids],
        fit.means[env_ids],
        fit.covariances[env_ids],
        fit.mean_log_likelihood[env_ids],
        fit.n_iter,
        fit.converged[env_ids],
        None if resp is None else resp[env_ids],
    )


def _merge_fits(
    base: GaussianMixtureFit, parts: dict[torch.Tensor, GaussianMixtureFit]
) -> GaussianMixtureFit:
    """`base` with the rows of each `env_ids -> fit` part replaced."""
    fields = {}
    names = ["weights", "means", "covariances", "mean_log_likelihood", "converged"]
    pieces = [base, *parts.values()]
    if all(fit.responsibilities is not None for fit in pieces):
        names.append("responsibilities")
    for name in names:
        merged = getattr(base, name).clone()
        for env_ids, fit in parts.items():
            merged[env_ids] = getattr(fit, name)
        fields[name] = merged
    return GaussianMixtureFit(n_iter=max(fit.n_iter for fit in parts.values()), **fields)


__all__ = [
    "COMPONENT_COVARIANCE",
    "COMPONENT_MEAN",
    "GMM_FIELDS",
    "GROUP_FIELDS",
    "MIXTURE_FIELDS",
    "MOTION_FIELDS",
    "SwarmObserver",
    "SwarmSummary",
    "copy_tensor",
    "fit_from_state",
    "fit_state",
    "group_block",
    "observation_bounds",
    "observation_layout",
    "observation_size",
    "position_scale",
]
