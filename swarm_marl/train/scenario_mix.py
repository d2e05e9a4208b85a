"""A curriculum stage's environment: a weighted mixture of scenarios in one batch.

Scenarios differ in unit counts, so each gets its own batched engine; the mixture
splits the batch between them in proportion to the weights and concatenates their
outputs. Observation and action shapes are the same for every scenario.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase

from swarm_marl.config import parse_override
from swarm_marl.core.observation_layout import observation_bounds
from swarm_marl.views.torchrl_env import SwarmTorchRLEnv, build_specs


def split_batch(weights: Sequence[float], num_envs: int) -> list[int]:
    """Environment counts per scenario: proportional to weights, each >= 1, summing to B."""
    if num_envs < len(weights):
        raise ValueError(
            f"num_envs ({num_envs}) must be >= the number of scenarios ({len(weights)})"
        )
    total = float(sum(weights))
    counts = [max(1, round(w / total * num_envs)) for w in weights]
    while sum(counts) > num_envs:
        counts[counts.index(max(counts))] -= 1
    while sum(counts) < num_envs:
        counts[counts.index(min(counts))] += 1
    return counts


class ScenarioMixEnv(EnvBase):
    """Several `SwarmTorchRLEnv`s presented as one batch of `num_envs` environments."""

    batch_locked = True

    def __init__(
        self,
        scenarios: Mapping[str, float],
        num_envs: int,
        device: torch.device | str = "cpu",
        overrides: Mapping[str, Sequence[str]] | None = None,
        seed: int = 0,
        commander: str = "external",
        adversary: str | None = None,
    ) -> None:
        """`commander` / `adversary`: driver specs of the two sides (`swarm_marl.sides`)."""
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        names = list(scenarios)
        self.counts = split_batch([scenarios[n] for n in names], num_envs)
        overrides = overrides or {}
        self.parts = [
            SwarmTorchRLEnv(
                name,
                num_envs=count,
                device=device,
                seed=seed + 7919 * index,
                overrides=_as_mapping(overrides.get(name, ())),
                commander=commander,
                adversary=adversary,
            )
            for index, (name, count) in enumerate(zip(names, self.counts, strict=True))
        ]
        self.scenario_names = names
        bounds = [observation_bounds(part.engine.config) for part in self.parts]
        low = np.min([b[0] for b in bounds], axis=0)
        high = np.max([b[1] for b in bounds], axis=0)
        specs = build_specs(
            low,
            high,
            self.parts[0].engine.action_size,
            num_envs,
            self.parts[0].acting_sides,
            self.device,
        )
        self.observation_spec, self.action_spec, self.reward_spec, self.done_spec = specs

    def _slices(self) -> list[slice]:
        bounds, start = [], 0
        for count in self.counts:
            bounds.append(slice(start, start + count))
            start += count
        return bounds

    def _set_seed(self, seed: int | None) -> None:
        for index, part in enumerate(self.parts):
            part.set_seed(None if seed is None else seed + 7919 * index)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        outputs = []
        for part, rows in zip(self.parts, self._slices(), strict=True):
            sub = None if tensordict is None else tensordict[rows]
            if sub is not None and "_reset" in sub and not bool(sub["_reset"].any()):
                outputs.append(part._output(part.engine.last_observations, *_flags(part)))
                continue
            outputs.append(part._reset(sub))
        return torch.cat(outputs, 0)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        return torch.cat(
            [
                part._step(tensordict[rows])
                for part, rows in zip(self.parts, self._slices(), strict=True)
            ],
            0,
        )


def _flags(part: SwarmTorchRLEnv) -> tuple[torch.Tensor, torch.Tensor]:
    false = torch.zeros(part.batch_size[0], 1, dtype=torch.bool, device=part.device)
    return false, false


def _as_mapping(overrides: Sequence[str]) -> dict:
    return {".".join(path): value for path, value in map(parse_override, overrides)}


ScenarioMixtureEnv = ScenarioMixEnv  # its 0.1 name, kept for 0.2.x
