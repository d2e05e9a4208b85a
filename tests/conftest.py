"""Shared fixtures: small hand-built scenarios for exact engine checks."""

from __future__ import annotations

import copy
import importlib.util
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from swarm_marl.config import load_scenario


def duel_scenario(**overrides: Any) -> dict[str, Any]:
    """One controlled unit vs one adversary, no randomness in spawning, no time cost."""
    data: dict[str, Any] = {
        "name": "duel",
        "map": {"width": 10000.0, "height": 10000.0},
        "asset": {"position": [-4000.0, 0.0], "radius": 100.0},
        "commander": {"spawn": [{"count": 1, "mean": [0.0, 0.0, 0.0, 100.0, 0.0]}]},
        "adversary": {
            "spawn": [{"count": 1, "mean": [1000.0, 0.0, 3.14159265, 100.0, 0.0]}],
            "strategy": {"name": "direct"},
        },
        "reward": {"elimination": 1.0, "superiority": 0.5, "leak": -1.0, "time": 0.0},
        "max_cycles": 20,
    }
    merged = copy.deepcopy(data)
    for dotted, value in overrides.items():
        node = merged
        *head, last = dotted.split("__")
        for key in head:
            node = node.setdefault(key, {})
        node[last] = value
    load_scenario(merged)  # fail early on a bad fixture
    return merged


def experiment_script(name: str) -> ModuleType:
    """Import `experiments/<name>.py` (not a package) as a module."""
    path = Path(__file__).resolve().parents[1] / "experiments" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"{name}_script", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def duel() -> dict[str, Any]:
    return duel_scenario()
