"""Keyword handling shared by every environment view (PettingZoo, Gymnasium, TorchRL)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

EXTERNAL = "external"


def scenario_overrides(
    max_cycles: int | None, overrides: Mapping[str, Any] | None, extra: Mapping[str, Any]
) -> dict[str, Any]:
    """Dotted overrides from `max_cycles`, an `overrides` mapping and stray kwargs.

    Stray keyword arguments are accepted as `backend` (`"numba"`, `"torch"` or
    `"auto"`, the scenario's `backend` option) or as dotted config keys spelled with `__`
    (`engagement__kill_probability=0.5`); anything else is an error naming it.
    """
    result: dict[str, Any] = dict(overrides or {})
    for key, value in extra.items():
        if key == "backend":
            result["backend"] = value
        elif "__" not in key:
            # Python's own wording: libraries that retry without an optional keyword
            # (TorchRL's GymEnv drops `frameskip`) recognise "unexpected keyword argument".
            raise TypeError(
                f"got an unexpected keyword argument {key!r}; expected scenario, adversary, "
                "max_cycles, render_mode, overrides, backend, or a config key written as "
                "section__key=value"
            )
        else:
            result[key.replace("__", ".")] = value
    if max_cycles is not None:
        result["max_cycles"] = max_cycles
    return result
