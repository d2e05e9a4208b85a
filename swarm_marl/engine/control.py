"""High-level action → per-unit controls (paper §III.A, Algorithm 1 steps 3-5).

Action: float32 in [-1, 1], length `1 + 4·G` (G = `action.max_groups`, 5 → 21).
Finite values outside [-1, 1] are clipped.

* `a[0]` → group count: [-1, 1] split into G equal bins, bin j means j + 1 groups;
* slot g (`a[1+4g : 5+4g]`) = `[μ_v, μ_ω, σ²_v, σ²_ω]`: means scale to the control bounds
  (`a · u_max`), variances map [-1, 1] → [0, std_max²];
* k-means (tolerance `action.tol`) splits the alive units into `min(group count, alive)`
  groups on their normalised positions (optionally also velocity vectors); it starts
  from the previous step's groups when the group count is unchanged (each group at its
  units' current centroid: fewer iterations, and groups that persist between steps),
  otherwise from seeded k-means++ (which picks by position, not unit index);
* groups take slots in order of their centroid's x (slot 0 = westernmost group), so the
  assignment is deterministic and does not depend on unit indices; unused slots are
  ignored (as in the paper);
* each unit draws `u ~ N(μ_slot, σ²_slot)` from the environment's own random stream.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import torch

from swarm_marl.config import ScenarioConfig
from swarm_marl.core.dynamics import THETA, V
from swarm_marl.core.geometry import POSITION, heading_vectors
from swarm_marl.core.rng import BatchRandom
from swarm_marl.stats import get_backend

VELOCITY_WEIGHT = 0.1  # see GroupController.features


@dataclass
class DecodedAction:
    controls: torch.Tensor  # (B, N, 2) sampled [u_v, u_ω] (zero for dead units)
    slots: torch.Tensor  # (B, N) slot of each unit's group, -1 for dead units
    group_count: torch.Tensor  # (B,) groups formed: min(requested, alive), 0 if none alive
    requested_groups: torch.Tensor  # (B,) group count the action asked for
    means: torch.Tensor  # (B, G, 2) per-slot control means
    stds: torch.Tensor  # (B, G, 2) per-slot control standard deviations


def check_action(name: str, action: torch.Tensor, num_envs: int, size: int) -> torch.Tensor:
    """Validate a (B, size) action and clip it to [-1, 1] as float32.

    Dtype: float16, bfloat16, float32 or float64, else a TypeError. NaN or inf: a
    ValueError saying which. Finite values outside [-1, 1] (also float64 values beyond
    the float32 range) are clipped before the cast. Errors name `name`.
    """
    if not isinstance(action, torch.Tensor):
        raise TypeError(f"{name}: action must be a torch.Tensor of shape ({num_envs}, {size})")
    if tuple(action.shape) != (num_envs, size):
        raise ValueError(
            f"{name}: action must have shape ({num_envs}, {size}), got {tuple(action.shape)}"
        )
    if action.dtype not in (torch.float16, torch.bfloat16, torch.float32, torch.float64):
        raise TypeError(
            f"{name}: action dtype must be floating point (float16, float32 or float64), "
            f"got {action.dtype}"
        )
    if not bool(torch.isfinite(action).all()):
        found = [("NaN", torch.isnan(action)), ("inf", torch.isinf(action))]
        which = " and ".join(label for label, where in found if bool(where.any()))
        raise ValueError(f"{name}: action contains {which}")
    return action.clamp(-1.0, 1.0).to(torch.float32)


class GroupController:
    """Decodes one side's high-level actions for a batch of environments."""

    def __init__(self, config: ScenarioConfig, device: torch.device) -> None:
        self.config = config
        self.device = device
        self.backend = get_backend(config.stats_backend)
        limits = config.dynamics
        self.max_groups = config.action.max_groups
        self.action_size = config.action.action_size
        self.control_bound = torch.tensor([limits.u_v_max, limits.u_omega_max], device=device)
        self.variance_max = torch.tensor(config.action.std_max, device=device) ** 2
        self.position_scale = torch.tensor([config.map.width, config.map.height], device=device)
        # per side: the last decode's centroids (B, k_max, D), labels (B, N), group counts (B,)
        self.memory: dict[str, tuple[torch.Tensor, torch.Tensor, torch.Tensor]] = {}

    def forget(self, env_ids: torch.Tensor) -> None:
        """Drop the warm start of `env_ids` (after a reset their next decode is cold)."""
        for *_, counts in self.memory.values():
            counts[env_ids] = 0

    def state_dict(self) -> dict[str, Any]:
        """The group memory (each side's last centroids, labels and group counts) as
        contiguous copies; `load_state_dict` puts it back."""
        return {
            "memory": {
                side: [t.clone(memory_format=torch.contiguous_format) for t in entry]
                for side, entry in self.memory.items()
            }
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Set what `state_dict` returned as the group memory."""
        memory = {}
        for side, entry in state["memory"].items():
            centroids, labels, counts = (
                t.to(self.device).clone(memory_format=torch.contiguous_format) for t in entry
            )
            memory[side] = (centroids, labels, counts)
        self.memory = memory

    def warm_start(
        self, side: str | None, k: torch.Tensor, features: torch.Tensor, alive: torch.Tensor
    ) -> tuple[torch.Tensor | None, torch.Tensor | None]:
        """(init, warm) for k-means from `side`'s previous decode, or (None, None).

        Warm where the group count is unchanged. Units keep their identity between
        steps, so each previous group starts at the centroid of its units' current
        (B, N, D) `features`; a group with no unit left alive keeps its old centroid.
        """
        if side is None or side not in self.memory:
            return None, None
        centroids, labels, counts = self.memory[side]
        warm = counts == k
        if not bool(warm.any()):
            return None, None
        k_max = int(k.max())
        init = centroids.new_zeros(len(k), k_max, centroids.shape[-1])
        width = min(k_max, centroids.shape[1])
        init[:, :width] = centroids[:, :width]
        member = torch.nn.functional.one_hot(labels, max(k_max, centroids.shape[1]))[..., :k_max]
        member = member.to(features.dtype) * alive[..., None]  # (B, N, k_max)
        sizes = member.sum(1)[..., None]  # (B, K, 1)
        moved = member.transpose(1, 2) @ features / sizes.clamp_min(1.0)
        return torch.where(sizes > 0, moved, init), warm

    def group_count(self, action: torch.Tensor) -> torch.Tensor:
        """(B,) requested group count from a clipped action's first entry."""
        bins = ((action[:, 0] + 1.0) * 0.5 * self.max_groups).floor().long() + 1
        return bins.clamp(1, self.max_groups)

    def features(self, state: torch.Tensor) -> torch.Tensor:
        """(B, N, D) what k-means clusters on."""
        positions = state[..., POSITION] / self.position_scale
        if self.config.action.group_features == "positions":
            return positions
        v_max = self.config.dynamics.v_max
        velocity = heading_vectors(state[..., THETA])
        # Velocities (as a fraction of v_max) weigh a tenth of the normalised positions, so
        # they split co-located units flying apart without overriding where units are.
        return torch.cat(
            [positions, velocity * (state[..., V, None] / v_max) * VELOCITY_WEIGHT], -1
        )

    def decode(
        self,
        action: torch.Tensor,
        state: torch.Tensor,
        alive: torch.Tensor,
        rng: BatchRandom,
        side: str | None = None,
    ) -> DecodedAction:
        """(B, 1+4G) clipped action, (B, N, 5) state, (B, N) alive → per-unit controls.

        `side` names whose groups these are: its previous decode warm-starts k-means.
        """
        num_envs, num_units = alive.shape
        requested = self.group_count(action)
        alive_count = alive.sum(1)
        k = torch.minimum(requested, alive_count.clamp_min(1))
        params = action[:, 1:].view(num_envs, self.max_groups, 4)
        means = params[..., :2] * self.control_bound
        stds = torch.sqrt((params[..., 2:] + 1.0) * 0.5 * self.variance_max)

        cfg = self.config.action
        features = self.features(state)
        init, warm = self.warm_start(side, k, features, alive)
        clusters = self.backend.kmeans(
            features, k, alive, init=init, warm=warm, tol=cfg.tol, max_iter=cfg.max_iter, rng=rng
        )
        if side is not None:
            self.memory[side] = (clusters.centroids, clusters.labels, k.clone())
        # Slot of a cluster = rank of its centroid x among the env's k clusters.
        cluster = torch.arange(clusters.centroids.shape[1], device=self.device)
        key = torch.where(cluster[None, :] < k[:, None], clusters.centroids[..., 0], torch.inf)
        rank = key.argsort(dim=1, stable=True).argsort(dim=1)
        slots = torch.gather(rank, 1, clusters.labels)
        slots = torch.where(alive, slots, -1)

        noise = rng.normal((num_units, 2))
        unit_slot = slots.clamp_min(0)[..., None].expand(-1, -1, 2)
        controls = torch.gather(means, 1, unit_slot) + torch.gather(stds, 1, unit_slot) * noise
        controls = torch.where(alive[..., None], controls, 0.0)
        return DecodedAction(
            controls=controls,
            slots=slots,
            group_count=torch.where(alive_count > 0, k, 0),
            requested_groups=requested,
            means=means,
            stds=stds,
        )
