"""Reference commanders (no learning) usable in every view through `env.engine`.

High-level (the commander's 21-number action, shape (B, 21)):
* `HeuristicCommander`: one group per attacker mixture component, steered at an
  intercept point ahead of it, with a heading spread matched to the component's size;
* `RandomCommander`: uniform actions in [-1, 1] from its own seeded generator.

Per-unit (bypassing the group action; used by the engine benchmark):
* `pursuit_controls`: every controlled unit steers at its nearest attacker;
* `idle_controls`: zero controls.

A commander is called with the engine: `action = commander(env.engine)`.
"""

from __future__ import annotations

import torch

from swarm_marl.adversaries import heading_of, heading_towards, steer
from swarm_marl.core.dynamics import OMEGA, THETA, V, wrap_angle
from swarm_marl.core.geometry import POSITION, heading_vectors
from swarm_marl.sides.view import CommanderView
from swarm_marl.stats import kmeans


def pursuit_controls(engine: CommanderView, speed: float | None = None) -> torch.Tensor:
    """(B, Nc, 2) controls steering each controlled unit at its nearest alive adversary.

    Units with no adversary left hold their heading. `speed` defaults to v_max.
    """
    limits = engine.config.dynamics
    commander, adversary = engine.sides["commander"], engine.sides["adversary"]
    own, other = commander.state[..., POSITION], adversary.state[..., POSITION]
    distance = torch.cdist(own, other).masked_fill_(~adversary.alive[:, None, :], torch.inf)
    nearest = distance.argmin(dim=-1)  # (B, Nc)
    target = torch.gather(other, 1, nearest[..., None].expand(-1, -1, 2))
    heading = heading_towards(own, target)
    none_left = ~adversary.alive.any(dim=1, keepdim=True)
    heading = torch.where(none_left, commander.state[..., THETA], heading)
    return steer(commander.state, heading, limits.v_max if speed is None else speed, limits)


def idle_controls(engine: CommanderView) -> torch.Tensor:
    """(B, Nc, 2) zero controls: units keep their speed and turn rate."""
    return engine.zero_controls("commander")


PER_UNIT_CONTROLLERS = {"pursuit": pursuit_controls, "idle": idle_controls}


class RandomCommander:
    """Uniform random actions in [-1, 1], reproducible from `seed`."""

    def __init__(self, seed: int = 0) -> None:
        self.generator = torch.Generator().manual_seed(seed)

    def __call__(self, engine: CommanderView) -> torch.Tensor:
        shape = (engine.num_envs, engine.action_size)
        return torch.rand(shape, generator=self.generator).mul_(2).sub_(1).to(engine.device)


class HeuristicCommander:
    """One group per attacker GMM component, each charging an intercept point.

    Groups (predicted with the decoder's k-means, west to east) are matched greedily to
    the nearest attacker components; each charges at v_max toward where its component
    will be, and adds heading noise while it is narrower than the component. With
    `max_groups` or fewer attackers left (and `chase_stragglers`), each attacker is a
    target of its own, at its exact position. Uses the engine's state (privileged
    information a learned commander does not see): the attacker mixture of the latest
    observation, unit positions and velocities.
    """

    def __init__(
        self,
        min_weight: float = 0.05,
        spread_gain: float = 1.0,
        seed: int = 0,
        chase_stragglers: bool = True,
    ) -> None:
        self.min_weight = min_weight
        self.spread_gain = spread_gain
        self.seed = seed
        self.chase_stragglers = chase_stragglers

    def __call__(self, engine: CommanderView) -> torch.Tensor:
        cfg = engine.config
        groups_max = cfg.action.max_groups
        adversary = engine.sides["adversary"]
        fit = engine.latest_fit("adversary")
        if fit is None:
            engine.observe()
            fit = engine.latest_fit("adversary")
        scale = torch.tensor([cfg.map.width, cfg.map.height], device=engine.device)
        target_mean = fit.means * scale  # (B, K, 2) metres
        target_spread = torch.sqrt(
            torch.linalg.eigvalsh(fit.covariances * (scale[:, None] * scale[None, :])).amax(-1)
        )  # (B, K) metres, largest axis
        valid = fit.weights > self.min_weight  # (B, K)
        # Few attackers left: chase each one with its own group instead of the mixture.
        few = adversary.alive.sum(1) <= groups_max  # (B,)
        if self.chase_stragglers and bool(few.any()):
            target_mean, target_spread, valid = _individual_targets(
                engine, few, target_mean, target_spread, valid, groups_max
            )
        count = valid.sum(1).clamp(1, groups_max)

        group_state = self._predicted_groups(engine, count)
        attack_velocity = _mean_velocity(adversary.state, adversary.alive)
        return self._act(
            engine, count, group_state, target_mean, target_spread, valid, attack_velocity
        )

    def _predicted_groups(self, engine: CommanderView, count: torch.Tensor) -> dict:
        """`_group_means` of the groups the decoder will form for (B,) `count` groups.

        The same k-means features and warm start as the decoder (exact where it
        warm-starts; a cold k-means++ of our own elsewhere), slots west to east.
        """
        commander, alive = engine.sides["commander"], engine.sides["commander"].alive
        k = torch.minimum(count, alive.sum(1).clamp_min(1))
        features, init, warm = engine.group_warm_start("commander", k)
        clusters = kmeans(features, k, alive, init=init, warm=warm, seed=self.seed)
        slot_of_cluster = self._west_to_east(clusters.centroids, k)
        slot = torch.gather(slot_of_cluster, 1, clusters.labels)  # (B, N)
        return _group_means(commander.state, alive, slot, engine.config.action.max_groups)

    def _act(
        self, engine, count, group_state, target_mean, target_spread, valid, attack_velocity
    ) -> torch.Tensor:
        """The action from the groups (`_group_means` keys) and the attacker targets:
        (B, K, 2) means and (B, K) spreads in metres, (B, K) `valid`, (B, 2) velocity."""
        limits, groups_max = engine.config.dynamics, engine.config.action.max_groups
        target = self._assign(group_state["position"], target_mean, valid, count, groups_max)
        distance = (target - group_state["position"]).norm(dim=-1)
        closing = limits.v_max + attack_velocity.norm(dim=-1, keepdim=True)
        intercept = target + attack_velocity[:, None] * (distance / closing)[..., None]
        heading = heading_towards(group_state["position"], intercept)
        controls = steer(group_state["unit"], heading, limits.v_max, limits)  # (B, G, 2) charge

        spread_target = torch.gather(
            target_spread, 1, self._target_index.clamp(max=target_spread.shape[1] - 1)
        )
        # Open the group up (heading noise) while it is narrower than its target.
        spread_gap = (spread_target - group_state["spread"]).clamp_min(0.0)
        std_omega = (self.spread_gain * spread_gap / 1000.0 * limits.omega_max).clamp(
            0.0, engine.config.action.std_max[1]
        )
        std_v = torch.full_like(std_omega, 0.1 * engine.config.action.std_max[0])
        return self._encode(engine, count, controls, std_v, std_omega)

    @staticmethod
    def _west_to_east(centroids: torch.Tensor, count: torch.Tensor) -> torch.Tensor:
        cluster = torch.arange(centroids.shape[1], device=centroids.device)
        key = torch.where(cluster[None] < count[:, None], centroids[..., 0], torch.inf)
        return key.argsort(dim=1, stable=True).argsort(dim=1)

    def _assign(self, group_position, target_mean, valid, count, groups_max) -> torch.Tensor:
        """Greedy nearest-target assignment, slot by slot; returns (B, G, 2) targets."""
        num_envs = valid.shape[0]
        taken = ~valid.clone()
        chosen = torch.zeros(num_envs, groups_max, dtype=torch.int64, device=valid.device)
        for g in range(groups_max):
            distance = (target_mean - group_position[:, g : g + 1]).norm(dim=-1)
            distance = distance.masked_fill(taken, torch.inf)
            pick = distance.argmin(dim=1)
            use = g < count
            chosen[:, g] = torch.where(use, pick, chosen[:, 0])
            all_taken = taken.all(dim=1)
            taken[torch.arange(num_envs), pick] |= use & ~all_taken
        self._target_index = chosen
        return torch.gather(target_mean, 1, chosen[..., None].expand(-1, -1, 2))

    @staticmethod
    def _encode(engine, count, controls, std_v, std_omega) -> torch.Tensor:
        cfg = engine.config
        limits, action_cfg = cfg.dynamics, cfg.action
        var_max = torch.tensor(action_cfg.std_max, device=engine.device) ** 2
        action = torch.zeros(engine.num_envs, action_cfg.action_size, device=engine.device)
        action[:, 0] = -1 + (2 * count.float() - 1) / action_cfg.max_groups  # bin centre
        slots = action[:, 1:].view(engine.num_envs, action_cfg.max_groups, 4)
        slots[..., 0] = controls[..., 0] / limits.u_v_max
        slots[..., 1] = controls[..., 1] / limits.u_omega_max
        slots[..., 2] = 2 * std_v**2 / var_max[0] - 1
        slots[..., 3] = 2 * std_omega**2 / var_max[1] - 1
        return action.clamp(-1.0, 1.0)


def _individual_targets(engine, few, target_mean, target_spread, valid, groups_max):
    """Where `few` attackers remain, make each alive attacker a target of its own."""
    num_envs = engine.num_envs
    adversary = engine.sides["adversary"]
    alive = adversary.alive
    order = torch.argsort((~alive).to(torch.int8), dim=1, stable=True)[:, :groups_max]
    positions = torch.gather(adversary.state[..., POSITION], 1, order[..., None].expand(-1, -1, 2))
    exists = torch.gather(alive, 1, order)  # (B, G')
    width = max(target_mean.shape[1], positions.shape[1])

    def pad(x, value):
        extra = width - x.shape[1]
        if extra == 0:
            return x
        filler = x.new_full((num_envs, extra, *x.shape[2:]), value)
        return torch.cat([x, filler], dim=1)

    mixture = (pad(target_mean, 0.0), pad(target_spread, 0.0), pad(valid, False))
    single = (
        pad(positions, 0.0),
        pad(torch.zeros_like(exists, dtype=target_spread.dtype), 0.0),
        pad(exists, False),
    )
    pick = few[:, None]
    return (
        torch.where(pick[..., None], single[0], mixture[0]),
        torch.where(pick, single[1], mixture[1]),
        torch.where(pick, single[2], mixture[2]),
    )


def _group_means(state, alive, slot, groups) -> dict[str, torch.Tensor]:
    """Per slot: mean position, a representative unit state and the positional spread."""
    one_hot = torch.nn.functional.one_hot(slot.clamp(0, groups - 1), groups).float()
    one_hot = one_hot * alive[..., None].float()  # (B, N, G)
    size = one_hot.sum(1).clamp_min(1.0)  # (B, G)
    position = (one_hot.transpose(1, 2) @ state[..., POSITION]) / size[..., None]
    heading_vector = heading_vectors(state[..., THETA])
    mean_heading = heading_of(one_hot.transpose(1, 2) @ heading_vector)
    speed = (one_hot.transpose(1, 2) @ state[..., V : OMEGA + 1]) / size[..., None]  # v, ω
    unit = torch.cat([position, wrap_angle(mean_heading)[..., None], speed], dim=-1)
    offset = state[:, :, None, POSITION] - position[:, None]  # (B, N, G, 2)
    spread = torch.sqrt((one_hot[..., None] * offset**2).sum((1, 3)) / size)
    return {"position": position, "unit": unit, "spread": spread}


def _mean_velocity(state: torch.Tensor, alive: torch.Tensor) -> torch.Tensor:
    """(B, 2) mean velocity vector of the alive units."""
    velocity = state[..., V, None] * heading_vectors(state[..., THETA])
    weight = alive.float()[..., None]
    return (velocity * weight).sum(1) / weight.sum(1).clamp_min(1.0)


COMMANDERS = {"heuristic": HeuristicCommander, "random": RandomCommander}
