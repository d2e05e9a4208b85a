"""Keyword handling shared by every environment view (PettingZoo, Gymnasium, TorchRL)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from swarm_marl.adversaries import available_strategies
from swarm_marl.config import ConfigError

EXTERNAL = "external"


def adversary_strategy(adversary: str | None) -> str | None:
    """`None` (the scenario's strategy), `"scripted:<name>"` or `"external"` → engine argument."""
    if adversary is None or adversary == EXTERNAL:
        return adversary
    if isinstance(adversary, str) and adversary.startswith("scripted:"):
        name = adversary.split(":", 1)[1]
        if name not in available_strategies():
            raise ConfigError(
                f"adversary: unknown strategy {name!r}; available: "
                f"{', '.join(available_strategies())}"
            )
        return name
    raise ConfigError(
        f"adversary must be 'external' or 'scripted:<name>' (names: "
        f"{', '.join(available_strategies())}), got {adversary!r}"
    )


def scenario_overrides(
    max_cycles: int | None, overrides: Mapping[str, Any] | None, extra: Mapping[str, Any]
) -> dict[str, Any]:
    """Dotted overrides from `max_cycles`, an `overrides` mapping and stray kwargs.

    Stray keyword arguments are accepted only as dotted config keys spelled with `__`
    (`engagement__kill_probability=0.5`); anything else is an error naming it.
    """
    result: dict[str, Any] = dict(overrides or {})
    for key, value in extra.items():
        if "__" not in key:
            raise TypeError(
                f"unknown keyword argument {key!r}; expected scenario, adversary, max_cycles, "
                "render_mode, overrides, or a config key written as section__key=value"
            )
        result[key.replace("__", ".")] = value
    if max_cycles is not None:
        result["max_cycles"] = max_cycles
    return result
