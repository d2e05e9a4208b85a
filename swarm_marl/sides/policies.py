"""Frozen policies and pools: the `policy:` and `pool:` drivers' files (specs: `specs`).

A frozen policy has no gradients, never changes, and acts deterministically. A pool
keeps one module per member in use (members no environment plays are not loaded), so
pools of many snapshots stay small in memory. A pool folder holds the members' `*.pt`
files; an optional `mixture.json` (`{"members": {"<file or scripted:name>": weight}}`)
gives the sampling weights, otherwise every `*.pt` weighs the same.
"""

from __future__ import annotations

import json
import math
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
            sizes = (
                int(network.get("features", 1024)),
                [int(h) for h in network.get("hidden", [500, 300, 100])],
                scenario.action.action_size,
            )
            # the stated sizes are checked against the stored tensors before anything is
            # allocated: a file that states a huge network over small weights is refused
            _check_stored_shapes(payload["actor"], scenario, sizes, source)
            self.network = ActorNetwork(ObservationEncoder(scenario), *sizes)
            self.network.load_state_dict(payload["actor"])
        except CheckpointError:
            raise
        except (KeyError, RuntimeError, ValueError, TypeError) as exc:
            raise CheckpointError(
                f"{source}: policy does not match this version's actor "
                f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"
            ) from None
        self.observation_size = observation_size(scenario)
        self.action_size = scenario.action.action_size
        self.network.to(device).eval().requires_grad_(False)
        self._fitted: ScenarioConfig | None = None  # the last engine config checked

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
        """(B, A) actions on `engine`'s latest observation of the policy's side; a
        scenario of other observation or action sizes is refused (`check_fits`)."""
        if engine.config is not self._fitted:
            self.check_fits(engine.config, self.side)
            self._fitted = engine.config
        observation = engine.last_observations.get(self.side)
        if observation is None:
            observation = engine.observe()[self.side]
        if observation.shape[-1] != self.observation_size:  # a config changed in place
            self.check_fits(engine.config, self.side)
            raise ConfigError(
                f"{self.side}: policy {self.source} expects observations of "
                f"{self.observation_size}, the engine gives {observation.shape[-1]}"
            )
        return self.act(observation)


def _check_stored_shapes(
    actor: Mapping, scenario: ScenarioConfig, sizes: tuple, source: str
) -> None:
    """Refuse `actor` (a state dict) unless its tensors have the shapes of the network the
    file states, checked on the meta device (no memory is allocated)."""
    with torch.device("meta"):
        expected = ActorNetwork(ObservationEncoder(scenario), *sizes).state_dict()
    for name, tensor in expected.items():
        stored = actor.get(name)
        shape = tuple(stored.shape) if isinstance(stored, torch.Tensor) else None
        if shape != tuple(tensor.shape):
            features, hidden, _ = sizes
            raise CheckpointError(
                f"{source}: damaged policy file: its agent config states a network of "
                f"features={features}, hidden={hidden}, but weight {name} has shape "
                f"{shape if shape is not None else 'none'}, not {tuple(tensor.shape)}; "
                "re-export the policy from its run folder"
            )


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
        if not math.isfinite(weight) or weight < 0:
            raise ConfigError(
                f"{mixture_path}: weight of {name!r} is {weight!r}; weights must be finite and >= 0"
            )
        if weight == 0:
            continue
        if name.startswith("scripted:"):
            spec = SideSpec("scripted", name.split(":", 1)[1])
        else:
            spec = SideSpec("policy", str(_member_path(folder, name)))
        members.append(PoolMember(spec, weight))
    if not members:
        raise ConfigError(f"pool: {folder} has no member with a positive weight")
    return members


def _member_path(folder: Path, name: str) -> Path:
    """`folder / name`, refused unless it lies inside `folder` (no `..`, no absolute path,
    no link leading out): a pool plays only the policies it holds."""
    path = folder / name
    try:
        path.resolve().relative_to(folder.resolve())
    except ValueError:
        raise ConfigError(
            f"pool: member {name!r} lies outside the pool folder {folder}; copy the policy "
            f"into {folder} and name it by its file name"
        ) from None
    return path


def sampling_probabilities(members: Sequence[PoolMember]) -> torch.Tensor:
    """The members' weights as probabilities: scaled by the largest first, so weights
    near the float limit (whose sum would overflow) keep their ratios."""
    weights = torch.tensor([m.weight for m in members], dtype=torch.float64)
    if not bool(torch.isfinite(weights).all()) or bool((weights < 0).any()):
        raise ConfigError("pool: weights must be finite and >= 0")
    largest = weights.max()
    if not largest > 0:
        raise ConfigError("pool: no member with a positive weight")
    weights = weights / largest
    return weights / weights.sum()


def snapshot_sha256(path: str | Path) -> str | None:
    """The sha256 a self-play snapshot's metadata (`gNNN.json` beside `gNNN.pt`) records
    for it, or None where there is no such record."""
    info_path = Path(path).with_suffix(".json")
    try:
        info = json.loads(info_path.read_text())
    except (OSError, ValueError):
        return None
    sha = info.get("sha256") if isinstance(info, dict) else None
    return sha if isinstance(sha, str) else None


class PolicyCache:
    """Frozen policies by path, loaded on first use; `keep_only` drops the unused."""

    def __init__(self, device: torch.device | str = "cpu") -> None:
        self.device = device
        self._loaded: dict[str, FrozenPolicy] = {}

    def get(self, path: str) -> FrozenPolicy:
        """The policy at `path`; a snapshot whose weights differ from the sha256 its
        metadata records (a swapped member) is refused."""
        if path not in self._loaded:
            policy = FrozenPolicy.load(path, self.device)
            recorded = snapshot_sha256(path)
            if recorded is not None and recorded != policy.sha256:
                raise CheckpointError(
                    f"pool: member {path} is not the snapshot recorded in "
                    f"{Path(path).with_suffix('.json')} (sha256 {policy.sha256[:12]}, "
                    f"recorded {recorded[:12]}); restore the snapshot or remove both files"
                )
            self._loaded[path] = policy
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
    "snapshot_sha256",
]
