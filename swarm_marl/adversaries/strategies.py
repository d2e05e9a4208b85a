"""Built-in scripted attack strategies (paper §IV: spread, consecutive, clustered, ...)."""

from __future__ import annotations

import math

import numpy as np
import torch
from pydantic import Field

from swarm_marl.adversaries.base import (
    AttackStrategy,
    EngagementView,
    StrategyParams,
    register_strategy,
)
from swarm_marl.adversaries.steering import heading_of, steer, unit_vectors
from swarm_marl.core.geometry import POSITION, masked_centroid
from swarm_marl.core.rng import BatchRandom
from swarm_marl.kernels import strategies as kernels
from swarm_marl.kernels.parallel import runs_parallel


class CruiseParams(StrategyParams):
    speed: float = Field(150.0, gt=0, description="cruise speed aimed for (m/s)")
    turn_gain: float = Field(1.0, gt=0, description="turn rate per radian of heading error (1/s)")


@register_strategy("direct")
class Direct(AttackStrategy):
    """Every unit flies straight at the asset."""

    Params = CruiseParams

    def controls(self, view: EngagementView, rng: BatchRandom) -> torch.Tensor:
        p = self.params
        if view.backend == "numba":
            own, asset = view.own.numpy(), view.asset.double().numpy()
            limits, parallel = kernels.steering_params(view.limits), runs_parallel(len(own))
            return torch.from_numpy(
                kernels.direct(own, asset, p.speed, p.turn_gain, limits, parallel)
            )
        return steer(view.own, view.heading_to_asset(), p.speed, view.limits, p.turn_gain)


class SpreadParams(CruiseParams):
    front_width: float = Field(2500.0, gt=0, description="width of the attack front (m)")
    converge_distance: float = Field(
        600.0, ge=0, description="range to the asset inside which units head straight in (m)"
    )


@register_strategy("spread")
class Spread(AttackStrategy):
    """Units keep a wide front abreast, each aiming at its own slot, and close in late."""

    Params = SpreadParams

    def controls(self, view: EngagementView, rng: BatchRandom) -> torch.Tensor:
        p = self.params
        if view.backend == "numba":
            own, asset = view.own.numpy(), view.asset.double().numpy()
            limits, parallel = kernels.steering_params(view.limits), runs_parallel(len(own))
            controls = kernels.spread(
                own, view.own_alive.numpy(), asset, p.speed, p.turn_gain, p.front_width,
                p.converge_distance, limits, parallel,
            )  # fmt: skip
            return torch.from_numpy(controls)
        position = view.own[..., POSITION]
        centroid = masked_centroid(position, view.own_alive)  # (B, 2)
        axis = unit_vectors(view.asset - centroid)  # (B, 2) direction of the attack
        lateral_axis = torch.stack([-axis[:, 1], axis[:, 0]], dim=-1)
        lateral = ((position - centroid[:, None]) * lateral_axis[:, None]).sum(-1)  # (B, Na)
        lateral = torch.where(view.own_alive, lateral, torch.inf)
        rank = lateral.argsort(dim=1).argsort(dim=1).to(position.dtype)
        alive_count = view.own_alive.sum(1, keepdim=True).clamp_min(2).to(position.dtype)
        slot = (rank / (alive_count - 1) - 0.5).clamp(-0.5, 0.5) * p.front_width
        target = view.asset + slot[..., None] * lateral_axis[:, None]  # (B, Na, 2)
        to_asset = view.asset - position
        near = to_asset.norm(dim=-1) < p.converge_distance
        target = torch.where(near[..., None], view.asset.expand_as(target), target)
        heading = heading_of(target - position)
        return steer(view.own, heading, p.speed, view.limits, p.turn_gain)


class WavesParams(CruiseParams):
    num_waves: int = Field(2, ge=1, le=20, description="number of consecutive groups")
    interval: float = Field(5.0, ge=0, description="seconds between the starts of two waves")
    holding_speed: float = Field(30.0, gt=0, description="speed of a wave waiting to start (m/s)")


@register_strategy("waves")
class Waves(AttackStrategy):
    """Consecutive groups: wave w holds back at low speed until `w · interval` seconds.

    With several adversary spawn groups, wave = spawn group (mod `num_waves`); with one,
    units are split into waves by their distance to the asset at reset (nearest first).
    """

    Params = WavesParams

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.wave: torch.Tensor | None = None  # (B, Na) wave index

    def reset(self, env_ids: torch.Tensor, view: EngagementView, rng: BatchRandom) -> None:
        num_units = view.own.shape[1]
        if self.wave is None:
            self.wave = torch.zeros(
                self.num_envs, num_units, dtype=torch.int64, device=view.own.device
            )
        if len(self.scenario.adversary.spawn) > 1:
            wave = (view.group_id % self.params.num_waves).expand(len(env_ids), -1)
        else:
            distance = (view.own[env_ids, :, POSITION] - view.asset).norm(dim=-1)
            rank = distance.argsort(dim=1).argsort(dim=1)
            wave = rank * self.params.num_waves // num_units
        self.wave[env_ids] = wave

    def controls(self, view: EngagementView, rng: BatchRandom) -> torch.Tensor:
        p = self.params
        started = view.time[:, None] >= self.wave * p.interval
        speed = torch.where(started, p.speed, p.holding_speed)
        return steer(view.own, view.heading_to_asset(), speed, view.limits, p.turn_gain)


class ClusteredParams(CruiseParams):
    rally_distance: float = Field(
        800.0, gt=0, description="how far ahead of the swarm centre units converge (m)"
    )


@register_strategy("clustered")
class Clustered(AttackStrategy):
    """One tight centre: every unit aims at a rally point ahead of the swarm centroid.

    The rally point sits `rally_distance` along the centroid→asset line (the asset once
    closer), so the swarm contracts onto one point while it advances.
    """

    Params = ClusteredParams

    def controls(self, view: EngagementView, rng: BatchRandom) -> torch.Tensor:
        p = self.params
        position = view.own[..., POSITION]
        centroid = masked_centroid(position, view.own_alive)  # (B, 2)
        to_asset = view.asset - centroid
        ahead = to_asset.norm(dim=-1, keepdim=True).clamp(max=p.rally_distance)
        rally = centroid + unit_vectors(to_asset) * ahead
        heading = heading_of(rally[:, None] - position)
        return steer(view.own, heading, p.speed, view.limits, p.turn_gain)


class EvasiveParams(CruiseParams):
    speed: float = Field(220.0, gt=0, description="cruise speed aimed for (m/s)")
    avoid_radius: float = Field(700.0, gt=0, description="defenders closer than this repel (m)")
    avoid_gain: float = Field(2.0, ge=0, description="strength of the repulsion at zero range")


@register_strategy("evasive")
class Evasive(AttackStrategy):
    """Advance on the asset while turning away from the nearest alive defender."""

    Params = EvasiveParams

    def controls(self, view: EngagementView, rng: BatchRandom) -> torch.Tensor:
        p = self.params
        position = view.own[..., POSITION]
        advance = unit_vectors(view.asset - position)
        defenders = view.opponent[..., POSITION]
        distance = torch.cdist(position, defenders)  # (B, Na, Nc)
        distance = distance.masked_fill(~view.opponent_alive[:, None, :], torch.inf)
        nearest_distance, nearest = distance.min(dim=-1)
        nearest_position = torch.gather(defenders, 1, nearest[..., None].expand(-1, -1, 2))
        away = unit_vectors(position - nearest_position)
        strength = p.avoid_gain * (1 - nearest_distance / p.avoid_radius).clamp(0.0, 1.0)
        strength = torch.nan_to_num(strength, nan=0.0)  # no defender alive
        heading = heading_of(advance + strength[..., None] * away)
        return steer(view.own, heading, p.speed, view.limits, p.turn_gain)


class ZigzagParams(CruiseParams):
    amplitude: float = Field(
        0.6, ge=0, le=math.pi / 2, description="heading swing either side (rad)"
    )
    period: float = Field(6.0, gt=0, description="seconds per full swing")


@register_strategy("zigzag")
class Zigzag(AttackStrategy):
    """Weave toward the asset; each unit's phase is drawn at reset from the env's stream."""

    Params = ZigzagParams

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.phase: torch.Tensor | None = None  # (B, Na)

    def reset(self, env_ids: torch.Tensor, view: EngagementView, rng: BatchRandom) -> None:
        num_units = view.own.shape[1]
        if self.phase is None:
            self.phase = torch.zeros(self.num_envs, num_units, device=view.own.device)
        self.phase[env_ids] = 2 * math.pi * rng.uniform((num_units,), env_ids)

    def controls(self, view: EngagementView, rng: BatchRandom) -> torch.Tensor:
        p = self.params
        swing = p.amplitude * torch.sin(2 * math.pi * view.time[:, None] / p.period + self.phase)
        heading = view.heading_to_asset() + swing
        return steer(view.own, heading, p.speed, view.limits, p.turn_gain)


def strategy_kernel(strategy: AttackStrategy) -> tuple[int, object] | None:
    """(kind, float64 (4,) `[speed, turn gain, front width, converge distance]`) of a
    built-in `direct` or `spread` strategy object, for the numba backend's one-kernel
    step; None for any other (subclasses too: they may steer otherwise)."""
    p = strategy.params
    if type(strategy) is Direct:
        return kernels.DIRECT, np.array([p.speed, p.turn_gain, 0.0, 0.0])
    if type(strategy) is Spread:
        settings = [p.speed, p.turn_gain, p.front_width, p.converge_distance]
        return kernels.SPREAD, np.array(settings)
    return None
