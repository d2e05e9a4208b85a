"""The heuristic commander held to what a learned commander observes.

`ObservedHeuristicCommander` plays `HeuristicCommander`'s plan (one group per attacker
mixture component, charging an intercept point ahead of it, opened up to the
component's size) from the commander's observation vector alone (the `extended`
layout: both mixtures, their weights, per-component motion). Where the heuristic reads
the engine, it estimates:

* the decoder's groups: a weighted k-means of its own mixture's components (the decoder
  clusters the units themselves, from its previous groups);
* each group's position, spread, heading, speed and turn rate: moments of those
  components and their mean motion (not of the group's units);
* the attackers' velocity: the weighted mean of their components' motion;
* no straggler chase: the observation has no unit positions.

Its gap to `HeuristicCommander` on the same episodes is what the heuristic's plan owes
to what the commander cannot see. `exact` reads chosen fields from the engine instead
(`EXACT_FIELDS`), to split that gap by field.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from swarm_marl.adversaries import heading_of
from swarm_marl.config import ScenarioConfig
from swarm_marl.core.observation_layout import observation_layout, position_scale
from swarm_marl.sides.baselines import HeuristicCommander, _mean_velocity
from swarm_marl.sides.view import CommanderView

EXACT_FIELDS = ("position", "heading", "speed", "turn_rate", "spread", "attacker_velocity")
"""What `exact` may read from the engine: the decoder's groups' mean position, heading,
speed, turn rate and spread, and the attackers' mean velocity."""
_UNIT_COLUMNS = {"position": slice(0, 2), "heading": 2, "speed": 3, "turn_rate": 4}


def read_observation(observation: torch.Tensor, config: ScenarioConfig) -> dict[str, torch.Tensor]:
    """The commander's (B, D) `extended` observation in metres, m/s and rad/s.

    Per side (`own`, `other`): `means` (B, K, 2), `covariances` (B, K, 2, 2), `weights`
    (B, K), `velocity` (B, K, 2) and `omega` (B, K) of each component's units.
    """
    if config.observation.layout != "extended":
        raise ValueError(
            f"observation.layout: the observed heuristic reads 'extended' (got "
            f"'{config.observation.layout}'); allowed: extended"
        )
    layout, k = observation_layout(config), config.observation.n_components
    scale = observation.new_tensor(position_scale(config))
    limits = config.dynamics
    parts: dict[str, torch.Tensor] = {}
    for side in ("own", "other"):
        mixture = observation[:, layout[f"{side}_mixture"]].view(-1, k, 6)
        motion = observation[:, layout[f"{side}_motion"]].view(-1, k, 3)
        parts[f"{side}_means"] = mixture[..., :2] * scale
        parts[f"{side}_covariances"] = mixture[..., 2:].view(-1, k, 2, 2) * (
            scale[:, None] * scale[None, :]
        )
        parts[f"{side}_weights"] = observation[:, layout[f"{side}_weights"]]
        parts[f"{side}_velocity"] = motion[..., :2] * limits.v_max
        parts[f"{side}_omega"] = motion[..., 2] * limits.omega_max
    return parts


def weighted_kmeans(
    points: torch.Tensor, weights: torch.Tensor, k: torch.Tensor, iterations: int = 10
) -> tuple[torch.Tensor, torch.Tensor]:
    """Lloyd's k-means of (B, K, 2) weighted points into (B,) `k` clusters.

    Starts from the `k` heaviest points. Returns (B, K) labels in [0, k) and (B, K, 2)
    centroids (cluster `j >= k` unused; an emptied cluster keeps its centroid).
    """
    size = points.shape[1]
    order = weights.argsort(dim=1, descending=True, stable=True)
    centroids = torch.gather(points, 1, order[..., None].expand(-1, -1, 2))
    in_use = torch.arange(size, device=points.device)[None] < k[:, None]  # (B, K) clusters
    labels = torch.zeros_like(order)
    for _ in range(iterations):
        distance = torch.cdist(points, centroids).masked_fill(~in_use[:, None, :], torch.inf)
        labels = distance.argmin(dim=-1)
        member = torch.nn.functional.one_hot(labels, size).to(points.dtype) * weights[..., None]
        mass = member.sum(1)  # (B, clusters)
        moved = (member.transpose(1, 2) @ points) / mass.clamp_min(1e-12)[..., None]
        centroids = torch.where((mass > 0)[..., None], moved, centroids)
    return labels, centroids


class ObservedHeuristicCommander(HeuristicCommander):
    """`HeuristicCommander`'s plan from the commander's observation vector only
    (`exact`: fields of `EXACT_FIELDS` read from the engine instead, for ablations)."""

    def __init__(
        self, min_weight: float = 0.05, spread_gain: float = 1.0, exact: Sequence[str] = ()
    ) -> None:
        super().__init__(min_weight=min_weight, spread_gain=spread_gain, chase_stragglers=False)
        unknown = sorted(set(exact) - set(EXACT_FIELDS))
        if unknown:
            raise ValueError(f"exact: unknown field(s) {unknown}; allowed: {list(EXACT_FIELDS)}")
        self.exact = tuple(exact)

    def __call__(self, engine: CommanderView) -> torch.Tensor:
        observation = engine.last_observations.get("commander")
        if observation is None:
            observation = engine.observe()["commander"]
        cfg = engine.config
        groups_max = cfg.action.max_groups
        seen = read_observation(observation.to(torch.float32), cfg)

        target_mean = seen["other_means"]
        target_spread = torch.sqrt(torch.linalg.eigvalsh(seen["other_covariances"]).amax(-1))
        valid = seen["other_weights"] > self.min_weight
        count = valid.sum(1).clamp(1, groups_max)
        weights = seen["own_weights"]
        k = torch.minimum(count, (weights > 0).sum(1).clamp_min(1))
        labels, centroids = weighted_kmeans(seen["own_means"], weights, k)
        slot_of_cluster = self._west_to_east(centroids, k)
        slot = torch.gather(slot_of_cluster, 1, labels)  # (B, K) each component's group
        group_state = _groups_from_components(seen, slot, groups_max)
        attack_velocity = (seen["other_weights"][..., None] * seen["other_velocity"]).sum(1)
        if "attacker_velocity" in self.exact:
            adversary = engine.sides["adversary"]
            attack_velocity = _mean_velocity(adversary.state, adversary.alive)
        if set(self.exact) - {"attacker_velocity"}:
            exact_groups = self._predicted_groups(engine, count)
            group_state = self._with_exact_fields(group_state, exact_groups)
        return self._act(
            engine, count, group_state, target_mean, target_spread, valid, attack_velocity
        )

    def _with_exact_fields(self, estimated: dict, exact: dict) -> dict:
        """`estimated` groups with the `exact` fields taken from the engine's groups."""
        unit = estimated["unit"].clone()
        for field, column in _UNIT_COLUMNS.items():
            if field in self.exact:
                unit[..., column] = exact["unit"][..., column]
        groups = {"position": unit[..., :2], "unit": unit, "spread": estimated["spread"]}
        if "spread" in self.exact:
            groups["spread"] = exact["spread"]
        return groups


def _groups_from_components(seen, slot, groups) -> dict[str, torch.Tensor]:
    """`_group_means`' keys for each slot, from the moments of its mixture components."""
    member = torch.nn.functional.one_hot(slot, groups).to(seen["own_weights"].dtype)
    member = member * seen["own_weights"][..., None]  # (B, K, G)
    mass = member.sum(1).clamp_min(1e-12)  # (B, G)

    def mean(values: torch.Tensor) -> torch.Tensor:  # (B, K, C) -> (B, G, C)
        return (member.transpose(1, 2) @ values) / mass[..., None]

    position = mean(seen["own_means"])
    velocity = mean(seen["own_velocity"])
    omega = mean(seen["own_omega"][..., None])
    offset = seen["own_means"][:, :, None] - position[:, None]  # (B, K, G, 2)
    trace = torch.diagonal(seen["own_covariances"], dim1=-2, dim2=-1).sum(-1)  # (B, K)
    second_moment = (member * (trace[..., None] + (offset**2).sum(-1))).sum(1) / mass
    unit = torch.cat(
        [position, heading_of(velocity)[..., None], velocity.norm(dim=-1, keepdim=True), omega],
        dim=-1,
    )
    return {"position": position, "unit": unit, "spread": torch.sqrt(second_moment)}


__all__ = ["EXACT_FIELDS", "ObservedHeuristicCommander", "read_observation", "weighted_kmeans"]
