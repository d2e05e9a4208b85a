"""Collector batches to replay rows: reward scaling and n-step returns.

With `n_step = 1` a row is the collector's transition with its reward scaled. With
`n_step = n > 1` the row of step t carries the discounted sum of the next k rewards,
k = min(n, steps left in the batch, steps to the end of the episode), and the `next`
entries (observation, done flags) of step t + k - 1; `steps_to_next_obs` = k makes
TorchRL's TD(0) estimator bootstrap with gamma ** k. Each batch is cut on its own (the
last rows of an environment use shorter returns), so nothing is carried between batches
and a resumed run stores exactly the rows an uninterrupted one would.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

STEPS_KEY = "steps_to_next_obs"


def replay_rows(
    batch: TensorDictBase,
    reward_key: tuple[str, ...],
    done_key: tuple[str, ...],
    reward_scale: float,
    n_step: int = 1,
    gamma: float = 1.0,
) -> TensorDictBase:
    """Flat replay rows of a collector batch (time is its last dimension)."""
    if n_step < 1:
        raise ValueError(f"n_step must be a positive integer, got {n_step}")
    if n_step == 1:
        rows = batch.reshape(-1).clone()
        rows["next", *reward_key] *= reward_scale
        return rows
    return n_step_rows(batch, reward_key, done_key, reward_scale, n_step, gamma).reshape(-1)


def n_step_rows(
    batch: TensorDictBase,
    reward_key: tuple[str, ...],
    done_key: tuple[str, ...],
    reward_scale: float,
    n_step: int,
    gamma: float,
) -> TensorDictBase:
    """The n-step rows of `batch` ([..., T]), same shape, see the module docstring."""
    names = batch.names if batch.ndim else []
    if names and names[-1] not in (None, "time"):
        raise ValueError(f"n-step rows need time as the last batch dimension, got {names}")
    flat = batch.reshape(-1, batch.shape[-1])
    envs, steps = flat.shape
    reward = flat.get(("next", *reward_key)) * reward_scale
    ended = flat.get(("next", *done_key)).reshape(envs, steps)
    time = torch.arange(steps)
    summed = torch.zeros_like(reward)
    taken = torch.zeros(envs, steps, dtype=torch.long)
    open_ = torch.ones(envs, steps, dtype=torch.bool)
    for offset in range(n_step):
        index = time + offset
        inside = index < steps
        include = open_ & inside
        source = index.clamp(max=steps - 1)
        step_reward = reward[:, source] * include.view(*include.shape, *[1] * (reward.ndim - 2))
        summed = summed + (gamma**offset) * step_reward.to(summed.dtype)
        taken = taken + include.long()
        open_ = include & ~ended[:, source]
    last = time + taken - 1
    rows = flat.clone()
    rows.set("next", flat.get("next")[torch.arange(envs)[:, None], last].clone())
    rows.set(("next", *reward_key), summed)
    rows.set(STEPS_KEY, taken.unsqueeze(-1).to(reward.dtype))
    return rows.reshape(batch.shape)


__all__ = ["STEPS_KEY", "n_step_rows", "replay_rows"]
