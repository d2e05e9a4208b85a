"""Typed, validated scenario schema (pydantic, strict, unknown keys forbidden).

Every number the engine uses comes from here; derived values (such as the decision
step length) are properties computed in one place. Units: metres, seconds, radians.
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

STATE_FIELDS = ("x", "y", "theta", "v", "omega")
"""Unit state components, in the order of the last axis of a `(B, N, 5)` state."""

PositiveFloat = Annotated[float, Field(gt=0)]
PositiveInt = Annotated[int, Field(ge=1)]
NonNegativeFloat = Annotated[float, Field(ge=0)]
Probability = Annotated[float, Field(ge=0, le=1)]
Vector2 = Annotated[list[float], Field(min_length=2, max_length=2)]
Vector5 = Annotated[list[float], Field(min_length=5, max_length=5)]

NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}$"
"""Allowed names (scenarios, agents, curricula, stages): they become parts of file paths,
so a letter or digit first, then letters, digits and `_ . + -`, 64 characters at most,
and no `..`."""
_NAME = re.compile(NAME_PATTERN)


def check_name(value: str) -> str:
    """`value` if it is a valid name (see `NAME_PATTERN`), else a pydantic error."""
    if not _NAME.match(value) or ".." in value:
        raise PydanticCustomError(
            "name_pattern",
            "Input should be a name matching {pattern} with no '..'",
            {"pattern": NAME_PATTERN},
        )
    return value


def safe_name(text: str) -> str:
    """A valid name derived from `text` (a file stem): other characters become `_`."""
    name = re.sub(r"[^A-Za-z0-9_.+-]", "_", text).replace("..", "_")[:64]
    return name if _NAME.match(name) else f"n{name}"[:64]


Name = Annotated[str, AfterValidator(check_name)]
"""A name that is safe as part of a file path (see `NAME_PATTERN`)."""

FLOAT32_MAX = 3.4028234663852886e38
"""Largest float32: the engine computes in float32, so larger config numbers become inf."""


def _as_number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def _numbers(value: Any, key: str = "", strings: bool = False) -> list[tuple[str, float]]:
    """(dotted sub-key, number) for every float in a value, nested lists and dicts included.

    `strings`: also strings that read as numbers (`"inf"`, `"1e39"`), for lax models that
    would convert them.
    """
    if isinstance(value, float):
        return [(key, value)]
    if strings and isinstance(value, str):
        number = _as_number(value)
        return [] if number is None else [(key, number)]
    if isinstance(value, (list, tuple)):
        items: Any = enumerate(value)
    elif isinstance(value, dict):
        items = value.items()
    else:
        return []
    return [
        pair for k, v in items for pair in _numbers(v, f"{key}.{k}" if key else str(k), strings)
    ]


def check_finite_numbers(value: Any, key: str = "", strings: bool = False) -> None:
    """Raise a pydantic `finite_number` error for the first NaN, inf or beyond-float32 number.

    The error's context carries the offending sub-key and value, so that
    `format_validation_error` reports `params.speed: ... (got inf)`.
    """
    for sub_key, number in _numbers(value, key, strings):
        if not math.isfinite(number):
            raise PydanticCustomError(
                "finite_number",
                "Input should be a finite number",
                {"key": sub_key, "value": number},
            )
        if abs(number) > FLOAT32_MAX:
            raise PydanticCustomError(
                "float32_range",
                "Input should be within the float32 range (magnitude at most 3.4e38)",
                {"key": sub_key, "value": number},
            )


class Section(BaseModel):
    """Base for every config section: strict types, unknown keys are errors, immutable.

    Every number must be finite (`allow_inf_nan=False` covers float fields, list items and
    typed dict values; free-form parameters are walked by `check_finite_numbers`) and, as
    the engine computes in float32, of magnitude at most `FLOAT32_MAX`.
    """

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _float32_range(cls, data: Any) -> Any:
        # Only direct values and lists: nested sections check their own fields, and NaN/inf
        # are left to `allow_inf_nan` (whose message names the exact list item).
        if isinstance(data, dict):
            for key, value in data.items():
                if isinstance(value, (float, list)):
                    for sub_key, number in _numbers(value, str(key)):
                        if math.isfinite(number) and abs(number) > FLOAT32_MAX:
                            check_finite_numbers(number, sub_key)
        return data


MAX_MAP_SIZE = 1e7
"""Largest map width and height in metres (10,000 km; shipped maps are 5 to 50 km). The
engine computes in float32 and scales squared distances by the map size (the attacker
mixture's spread in metres needs width**2), so far larger maps overflow to inf / NaN."""


class MapConfig(Section):
    """Rectangular map centred on the origin: x in [-width/2, width/2], same for y."""

    width: PositiveFloat = 5000.0
    """In (0, 1e7] metres (`MAX_MAP_SIZE`), as `height`."""
    height: PositiveFloat = 5000.0
    out_of_bounds_margin: NonNegativeFloat = 500.0
    """Units farther than this outside the map are removed (counted as `exited`)."""

    @field_validator("width", "height")
    @classmethod
    def _sane_size(cls, value: float) -> float:
        if value > MAX_MAP_SIZE:
            raise ValueError(
                "must lie in (0, 1e7] metres (10,000 km): the engine computes in float32, "
                "and larger maps overflow it"
            )
        return value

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
    """Checked by the strategy's own `Params` model; here only that numbers are finite."""

    @field_validator("params")
    @classmethod
    def _finite_params(cls, params: dict[str, Any]) -> dict[str, Any]:
        # Strategy `Params` models are lax (they read "inf" as a float), so strings count too.
        check_finite_numbers(params, strings=True)
        return params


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
    exited: float = 0.0
    """Per attacker that leaves the map (the paper: 0, an exit is worth nothing; 1.0 counts
    an attacker driven off the map as repelled, like an elimination)."""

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
    exited: float = 0.0
    """Per own unit that leaves the map."""
    time: float = 0.0


class ObservationConfig(Section):
    """Gaussian-mixture summary of each swarm (paper Eq. rlstate)."""

    layout: Literal["extended", "paper"] = "extended"
    """`paper`: the 36 numbers; `extended`: those, then weights, alive fractions, time left
    and per-component motion (see `swarm_marl.engine.observation`)."""
    n_components: Annotated[int, Field(ge=1, le=8)] = 3
    tol: PositiveFloat = 0.01
    max_iter: Annotated[int, Field(ge=1, le=1000)] = 100
    """EM iterations for a cold start (after a reset)."""
    warm_max_iter: Annotated[int, Field(ge=1, le=1000)] = 8
    """EM iterations per step when warm-started: EM resumes next step, so a cap spreads
    convergence over steps instead of waiting for the slowest environment."""
    min_std: PositiveFloat = 10.0
    """Covariance floor as a standard deviation in metres (regularises coincident units)."""
    groups: bool = False
    """`extended` only: append, per group slot of the side's last decoded action, what its
    alive units do now (`GROUP_FIELDS`); zeros before a side's first decode of an episode
    and for a side that does not act through groups (a scripted strategy)."""

    @model_validator(mode="after")
    def _groups_need_extended(self) -> ObservationConfig:
        if self.groups and self.layout != "extended":
            raise ValueError(f"groups: needs layout extended (got layout {self.layout})")
        return self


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

    name: Name = "custom"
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
    backend: Literal["auto", "numba", "torch"] = "auto"
    """Who runs the decision step: compiled `numba` kernels (CPU only), batched `torch`
    (any device; the CPU reference), or `auto` (numba on a CPU, torch elsewhere)."""
    stats_backend: Literal["torch", "sklearn"] = "torch"
    """Who fits the GMMs and k-means in the torch backend: batched torch, or
    scikit-learn (the reference; `sklearn` makes `auto` pick the torch backend)."""
