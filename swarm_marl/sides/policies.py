"""Frozen policies and pools: the `policy:` and `pool:` drivers' files (specs: `specs`).

A frozen policy has no gradients, never changes, and acts deterministically. A pool
keeps one module per member in use (members no environment plays are not loaded), so
pools of many snapshots stay small in memory. A pool folder holds the members' `*.pt`
files; an optional `mixture.json` (`{"members": {"<file or scripted:name>": weight}}`)
gives the sampling weights, otherwise every `*.pt` weighs the same.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import torch

from swarm_marl.config import ConfigError, ScenarioConfig
from swarm_marl.core.observation_layout import observation_size
from swarm_marl.sides.networks import ActorNetwork, ObservationEncoder
from swarm_marl.sides.policy_files import CheckpointError, load_policy_file
from swarm_marl.sides.specs import KINDS, SideSpec, parse_side_spec
from swarm_marl.sides.view import DriverView

POOL_WEIGHTS_FILE = "mixture.json"
"""A pool folder's optional member weights (the file keeps its 0.1 name)."""
MIXTURE_FILE = POOL_WEIGHTS_FILE  # older name of the constant


class FrozenPolicy:
    """A policy file's actor as a fixed opponent: `act(observation (B, D)) -> (B, A)`."""

    def __init__(self, payload: Mapping, device: torch.device | str = "cpu", source: str = ""):
        self.source = source
        self.side: str = payload["side"]
        self.sha256: str = payload["sha256"]
        try:
            scenario = ScenarioConfig.model_validate(payload["scenario"])
            network = payload["agent"].get("network", {})
            self.network = ActorNetwork(
                ObservationEncoder(scenario),
                int(network.get("features", 1024)),
                [int(h) for h in network.get("hidden", [500, 300, 100])],
                scenario.action.action_size,
            )
            self.network.load_state_dict(payload["actor"])
        except (KeyError, RuntimeError, ValueError, TypeError) as exc:
            raise CheckpointError(
                f"{source}: policy does not match this version's actor "
                f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"
            ) from None
        self.observation_size = observation_size(scenario)
        self.action_size = scenario.action.action_size
        self.network.to(device).eval().requires_grad_(False)

    @classmethod
    def load(cls, path: str | Path, device: torch.device | str = "cpu") -> FrozenPolicy:
        return cls(load_policy_file(path), device, source=str(path))

    def check_fits(self, config: ScenarioConfig, side: str) -> None:
        """Refuse a policy whose observation/action sizes or side differ from the env's."""
        sizes = (observation_size(config), config.action.action_size)
        if sizes != (self.observation_size, self.action_size):
            raise ConfigError(
                f"{side}: policy {self.source} expects observations of {self.observation_size} "
                f"and actions of {self.action_size}, the scenario has {sizes[0]} and {sizes[1]}"
            )
        if self.side != side:
            raise ConfigError(f"{side}: {self.source} is a {self.side} policy")

    @torch.no_grad()
    def act(self, observation: torch.Tensor) -> torch.Tensor:
        return self.network(observation)

    def __call__(self, engine: DriverView) -> torch.Tensor:
        """(B, A) actions on `engine`'s latest observation of the policy's side."""
        observation = engine.last_observations.get(self.side)
        if observation is None:
            observation = engine.observe()[self.side]
        return self.act(observation)


@dataclass(frozen=True)
class PoolMember:
    """One pool entry: a policy file or a scripted strategy, and its sampling weight."""

    spec: SideSpec
    weight: float


def read_pool(folder: str | Path) -> list[PoolMember]:
    """The members of a pool folder and their weights (see the module docstring)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError(f"pool: {folder} is not a folder")
    mixture_path = folder / POOL_WEIGHTS_FILE
    if mixture_path.is_file():
        try:
            weights = json.loads(mixture_path.read_text())["members"]
            items = [(str(name), float(weight)) for name, weight in weights.items()]
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise ConfigError(
                f"{mixture_path}: expected {{'members': {{name: weight}}}} ({exc})"
            ) from None
    else:
        items = [(path.name, 1.0) for path in sorted(folder.glob("*.pt"))]
    members = []
    for name, weight in items:
        if not weight >= 0 or weight == float("inf"):
            raise ConfigError(f"{mixture_path}: weight of {name!r} must be finite and >= 0")
        if weight == 0:
            continue
        spec = (
            SideSpec("scripted", name.split(":", 1)[1])
            if name.startswith("scripted:")
            else SideSpec("policy", str(folder / name))
        )
        members.append(PoolMember(spec, weight))
    if not members:
        raise ConfigError(f"pool: {folder} has no member with a positive weight")
    return members


def sampling_probabilities(members: Sequence[PoolMember]) -> torch.Tensor:
    weights = torch.tensor([m.weight for m in members], dtype=torch.float64)
    return weights / weights.sum()


class PolicyCache:
    """Frozen policies by path, loaded on first use; `keep_only` drops the unused."""

    def __init__(self, device: torch.device | str = "cpu") -> None:
        self.device = device
        self._loaded: dict[str, FrozenPolicy] = {}

    def get(self, path: str) -> FrozenPolicy:
        if path not in self._loaded:
            self._loaded[path] = FrozenPolicy.load(path, self.device)
        return self._loaded[path]

    def keep_only(self, paths: set[str]) -> None:
        for path in list(self._loaded):
            if path not in paths:
                del self._loaded[path]

    def __len__(self) -> int:
        return len(self._loaded)


__all__ = [
    "KINDS",
    "FrozenPolicy",
    "PolicyCache",
    "PoolMember",
    "SideSpec",
    "parse_side_spec",
    "read_pool",
    "sampling_probabilities",
]
