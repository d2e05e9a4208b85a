"""Typed, validated scenario schema (pydantic, strict, unknown keys forbidden).

Every number the engine uses comes from here; derived values (such as the decision
step length) are properties computed in one place. Units: metres, seconds, radians.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

STATE_FIELDS = ("x", "y", "theta", "v", "omega")
"""Unit state components, in the order of the last axis of a `(B, N, 5)` state."""

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegativeFloat = Annotated[float, Field(ge=0)]
Probability = Annotated[float, Field(ge=0, le=1)]
Vector2 = Annotated[list[float], Field(min_length=2, max_length=2)]
Vector5 = Annotated[list[float], Field(min_length=5, max_length=5)]


class Section(BaseModel):
    """Base for every config section: strict types, unknown keys are errors, immutable."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


class MapConfig(Section):
    """Rectangular map centred on the origin: x in [-width/2, width/2], same for y."""

    width: PositiveFloat = 5000.0
    height: PositiveFloat = 5000.0
    out_of_bounds_margin: NonNegativeFloat = 500.0
    """Units farther than this outside the map are removed (counted as `exited`)."""

    @property
    def half_extent(self) -> tuple[float, float]:
        return self.width / 2, self.height / 2


class AssetConfig(Section):
    """The defended asset: the adversary's destination. Reaching it is a leak."""

    position: Vector2 = [-2000.0, 0.0]
    radius: PositiveFloat = 150.0


class DynamicsConfig(Section):
    """Unicycle limits (paper table) and control bounds (a design choice)."""

    dt: PositiveFloat = 0.1
    substeps: Annotated[int, Field(ge=1, le=100)] = 10
    v_min: NonNegativeFloat = 30.0
    v_max: PositiveFloat = 300.0
    omega_max: PositiveFloat = math.pi / 5
    u_v_max: PositiveFloat = 100.0
    """Bound on the acceleration control |u_v| (m/s²)."""
    u_omega_max: PositiveFloat = math.pi / 5
    """Bound on the angular acceleration control |u_ω| (rad/s²)."""

    @model_validator(mode="after")
    def _speed_range(self) -> DynamicsConfig:
        if self.v_min >= self.v_max:
            raise ValueError(f"v_min ({self.v_min}) must be below v_max ({self.v_max})")
        return self

    @property
    def decision_dt(self) -> float:
        """Length of one decision step in seconds (paper: 10 × 0.1 s = 1 s)."""
        return self.dt * self.substeps


class EngagementConfig(Section):
    """How contacts between the swarms resolve (closest approach within a substep)."""

    impact_distance: PositiveFloat = 30.0
    kill_probability: Probability = 1.0
    """Chance that one contact of a controlled unit eliminates the adversary unit."""
    expend_interceptors: bool = False
    """A controlled unit that makes a kill is consumed by it."""
    adversary_lethality: Probability = 0.0
    """Chance that one contact destroys the controlled unit involved."""


class SpawnGroup(Section):
    """`count` units whose state components are drawn from N(mean, std²) independently."""

    count: Annotated[int, Field(ge=1, le=10_000)]
    mean: Vector5
    """[x, y, theta, v, omega]; v and omega are clipped to the dynamics limits."""
    std: Vector5 = [0.0, 0.0, 0.0, 0.0, 0.0]

    @model_validator(mode="after")
    def _std_non_negative(self) -> SpawnGroup:
        bad = [name for name, s in zip(STATE_FIELDS, self.std, strict=True) if s < 0]
        if bad:
            raise ValueError(f"std must be >= 0, negative for {bad}")
        return self


class StrategyConfig(Section):
    """A scripted attack strategy by registry name, with its own parameters."""

    name: str = "direct"
    params: dict[str, Any] = {}


class SideConfig(Section):
    """One swarm: its spawn groups (and, for the adversary, its default strategy)."""

    spawn: Annotated[list[SpawnGroup], Field(min_length=1)]

    @property
    def num_units(self) -> int:
        return sum(group.count for group in self.spawn)


class AdversarySideConfig(SideConfig):
    strategy: StrategyConfig = StrategyConfig()


REWARD_PRESETS: dict[str, dict[str, float]] = {
    # Paper Reward-1: eliminate the attackers, fast.
    "reward_1": {"elimination": 1.0, "superiority": 0.0, "leak": -1.0, "time": -0.05},
    # Paper Reward-2: Reward-1 plus a bonus for eliminations made by >= 2 defenders.
    "reward_2": {"elimination": 1.0, "superiority": 0.5, "leak": -1.0, "time": -0.05},
}


class RewardConfig(Section):
    """Commander reward weights, per event. A preset fills in weights not given."""

    preset: Literal["reward_1", "reward_2"] | None = None
    elimination: float = 1.0
    superiority: float = 0.0
    """Bonus per elimination made while >= 2 controlled units are in contact."""
    leak: float = -1.0
    time: float = 0.0
    """Added once per decision step (a time cost when negative)."""
    lost: float = 0.0
    """Per controlled unit destroyed."""

    @model_validator(mode="before")
    @classmethod
    def _expand_preset(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("preset") in REWARD_PRESETS:
            return {**REWARD_PRESETS[data["preset"]], **data}
        return data


class AdversaryRewardConfig(Section):
    """Reward of a learned adversary: zero-sum by default, or its own weights."""

    mode: Literal["zero_sum", "weights"] = "zero_sum"
    leak: float = 1.0
    eliminated: float = -1.0
    kills: float = 0.5
    time: float = 0.0


class ObservationConfig(Section):
    """Gaussian-mixture summary of each swarm (paper Eq. rlstate)."""

    layout: Literal["extended", "paper"] = "extended"
    """`paper`: the 36 numbers; `extended`: those, then weights, alive fractions, time left
    and per-component motion (see `swarm_marl.observation`)."""
    n_components: Annotated[int, Field(ge=1, le=8)] = 3
    tol: PositiveFloat = 0.01
    max_iter: Annotated[int, Field(ge=1, le=1000)] = 100
    """EM iterations for a cold start (after a reset)."""
    warm_max_iter: Annotated[int, Field(ge=1, le=1000)] = 8
    """EM iterations per step when warm-started: EM resumes next step, so a cap spreads
    convergence over steps instead of waiting for the slowest environment."""
    min_std: PositiveFloat = 10.0
    """Covariance floor as a standard deviation in metres (regularises coincident units)."""


class ActionConfig(Section):
    """High-level action: group count, then per group the control distribution."""

    max_groups: Annotated[int, Field(ge=1, le=10)] = 5
    group_features: Literal["positions", "positions_velocities"] = "positions"
    """What k-means clusters on: unit positions, or positions and velocity vectors."""
    std_max: Annotated[list[PositiveFloat], Field(min_length=2, max_length=2)] = [50.0, 0.4]
    """Largest control standard deviation [u_v (m/s²), u_ω (rad/s²)]; variance = std²."""
    tol: PositiveFloat = 0.01
    max_iter: Annotated[int, Field(ge=1, le=1000)] = 30
    """Lloyd iterations per decision step (after seeded k-means++)."""

    @property
    def action_size(self) -> int:
        return 1 + 4 * self.max_groups


class ScenarioConfig(Section):
    """A whole engagement scenario, as stored in `envs/<name>.yaml`."""

    name: str = "custom"
    description: str = ""
    map: MapConfig = MapConfig()
    asset: AssetConfig = AssetConfig()
    dynamics: DynamicsConfig = DynamicsConfig()
    engagement: EngagementConfig = EngagementConfig()
    commander: SideConfig
    adversary: AdversarySideConfig
    reward: RewardConfig = RewardConfig()
    adversary_reward: AdversaryRewardConfig = AdversaryRewardConfig()
    max_cycles: Annotated[int, Field(ge=1, le=100_000)] = 40
    """Decision steps before truncation."""
    observation: ObservationConfig = ObservationConfig()
    action: ActionConfig = ActionConfig()
    stats_backend: Literal["torch", "sklearn"] = "torch"
    """Who fits the GMMs and k-means: batched torch, or scikit-learn (the reference)."""
