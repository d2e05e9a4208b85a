"""Reward terms from a decision step's event counts (paper §III.B), weights from config."""

from __future__ import annotations

import torch

from swarm_marl.config import AdversaryRewardConfig, RewardConfig


def commander_reward_terms(
    counters: dict[str, torch.Tensor], weights: RewardConfig
) -> dict[str, torch.Tensor]:
    """Weighted (B,) float terms; their sum is the commander's reward.

    Reward-1 = `elimination` (+ `time`, `leak`); Reward-2 adds `superiority`.
    """
    count = {key: value.to(torch.float32) for key, value in counters.items()}
    return {
        "elimination": weights.elimination * count["eliminated"],
        "superiority": weights.superiority * count["superiority_kills"],
        "leak": weights.leak * count["leaked"],
        "lost": weights.lost * count["lost"],
        "time": torch.full_like(count["eliminated"], weights.time),
    }


def adversary_reward(
    counters: dict[str, torch.Tensor],
    commander_reward: torch.Tensor,
    weights: AdversaryRewardConfig,
) -> torch.Tensor:
    """(B,) reward of a learned adversary: `-commander_reward` when zero-sum."""
    if weights.mode == "zero_sum":
        return -commander_reward
    count = {key: value.to(torch.float32) for key, value in counters.items()}
    return (
        weights.leak * count["leaked"]
        + weights.eliminated * count["eliminated"]
        + weights.kills * count["commander_destroyed"]
        + weights.time
    )
