"""Scripted attack strategies: a registry of vectorised, seeded policies selectable by name.

Built in: `direct`, `spread`, `waves`, `clustered`, `evasive`, `zigzag`. Register your
own with `register_strategy` (see `swarm_marl.adversaries.base`).
"""

from swarm_marl.adversaries import strategies as _builtin  # noqa: F401  (registers built-ins)
from swarm_marl.adversaries.base import (
    AttackStrategy,
    EngagementView,
    StrategyParams,
    available_strategies,
    make_strategy,
    register_strategy,
)
from swarm_marl.adversaries.steering import heading_of, heading_towards, steer, unit_vectors

__all__ = [
    "AttackStrategy",
    "EngagementView",
    "StrategyParams",
    "available_strategies",
    "heading_of",
    "heading_towards",
    "make_strategy",
    "register_strategy",
    "steer",
    "unit_vectors",
]
