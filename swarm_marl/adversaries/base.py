"""The scripted-strategy interface and its registry.

A strategy turns the batched engagement state into per-unit controls for the
adversary swarm, once per decision step. To add one::

    from pydantic import BaseModel
    from swarm_marl.adversaries import AttackStrategy, register_strategy

    @register_strategy("hold")
    class Hold(AttackStrategy):
        class Params(BaseModel):
            speed: float = 100.0

        def controls(self, view, rng):
            return steer(view.own, view.heading_to_asset(), self.params.speed, view.limits)

then select it with `adversary.strategy.name: hold` in a scenario (or
`adversary="scripted:hold"` on the environments). `Params` is validated from the
scenario's `adversary.strategy.params`; unknown keys are errors.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

import torch
from pydantic import BaseModel, ConfigDict

from swarm_marl.config import ConfigError, DynamicsConfig, ScenarioConfig, validate_config
from swarm_marl.core.rng import BatchRandom


class StrategyParams(BaseModel):
    """Base for strategy parameters: unknown keys are errors."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


@dataclass(frozen=True)
class EngagementView:
    """What a strategy sees: both swarms from the adversary's side, batched."""

    own: torch.Tensor  # (B, Na, 5) adversary states [x, y, θ, v, ω]
    own_alive: torch.Tensor  # (B, Na) bool
    opponent: torch.Tensor  # (B, Nc, 5) controlled-swarm states
    opponent_alive: torch.Tensor  # (B, Nc) bool
    asset: torch.Tensor  # (2,) defended asset position
    time: torch.Tensor  # (B,) seconds since the episode began
    group_id: torch.Tensor  # (Na,) spawn group of each adversary unit
    limits: DynamicsConfig
    backend: str = "torch"  # the engine's backend; built-ins may use its kernels

    def heading_to_asset(self) -> torch.Tensor:
        """(B, Na) heading from each unit to the asset."""
        delta = self.asset - self.own[..., :2]
        return torch.atan2(delta[..., 1], delta[..., 0])


class AttackStrategy(ABC):
    """A vectorised scripted attacker; subclasses define `Params` and `controls`."""

    Params: ClassVar[type[BaseModel]] = StrategyParams
    name: ClassVar[str] = ""

    def __init__(self, scenario: ScenarioConfig, params: BaseModel, num_envs: int) -> None:
        self.scenario = scenario
        self.params = params
        self.num_envs = num_envs

    def reset(  # noqa: B027  (an optional hook: most strategies keep no memory)
        self, env_ids: torch.Tensor, view: EngagementView, rng: BatchRandom
    ) -> None:
        """Called after environments `env_ids` are (re)spawned; override to keep memory."""

    @abstractmethod
    def controls(self, view: EngagementView, rng: BatchRandom) -> torch.Tensor:
        """(B, Na) view → (B, Na, 2) controls `[u_v, u_ω]` (clipped by the engine)."""


_STRATEGIES: dict[str, type[AttackStrategy]] = {}
StrategyT = TypeVar("StrategyT", bound=type[AttackStrategy])


def register_strategy(name: str, *, overwrite: bool = False) -> Callable[[StrategyT], StrategyT]:
    """Class decorator adding a strategy to the registry under `name`."""

    def decorator(cls: StrategyT) -> StrategyT:
        if not (isinstance(cls, type) and issubclass(cls, AttackStrategy)):
            raise TypeError(f"register_strategy({name!r}): {cls!r} is not an AttackStrategy")
        if name in _STRATEGIES and not overwrite:
            raise ValueError(f"strategy {name!r} is already registered (pass overwrite=True)")
        cls.name = name
        _STRATEGIES[name] = cls
        return cls

    return decorator


def available_strategies() -> list[str]:
    """Names of all registered strategies, sorted."""
    return sorted(_STRATEGIES)


def make_strategy(
    name: str, params: Mapping[str, Any], scenario: ScenarioConfig, num_envs: int
) -> AttackStrategy:
    """Instantiate a registered strategy; unknown names list the available ones."""
    if name not in _STRATEGIES:
        raise ConfigError(
            f"adversary.strategy.name: unknown strategy {name!r}; "
            f"available: {', '.join(available_strategies())}"
        )
    cls = _STRATEGIES[name]
    validated = validate_config(cls.Params, dict(params), f"adversary.strategy.params ({name})")
    return cls(scenario, validated, num_envs)
