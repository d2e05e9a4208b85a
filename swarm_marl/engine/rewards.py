"""Reward terms from a decision step's event counts (paper §III.B), weights from config."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from swarm_marl.config import AdversaryRewardConfig, RewardConfig


def _as_float(counts: Any) -> Any:
    """float32 copy of a (B,) count tensor or numpy array (same kind back)."""
    return counts.astype(np.float32) if isinstance(counts, np.ndarray) else counts.to(torch.float32)


def commander_reward_terms(counters: dict[str, Any], weights: RewardConfig) -> dict[str, Any]:
    """Weighted (B,) float32 terms; their sum is the commander's reward.

    Reward-1 = `elimination` (+ `time`, `leak`); Reward-2 adds `superiority`; `exited`
    (attackers off the map) is 0 unless a scenario counts exits as repelled. Counters
    are torch tensors or numpy arrays; the terms are of the same kind.
    """
    eliminated = _as_float(counters["eliminated"])
    return {
        "elimination": weights.elimination * eliminated,
        "superiority": weights.superiority * _as_float(counters["superiority_kills"]),
        "leak": weights.leak * _as_float(counters["leaked"]),
        "lost": weights.lost * _as_float(counters["lost"]),
        "exited": weights.exited * _as_float(counters["adversary_exited"]),
        "time": eliminated * 0.0 + weights.time,
    }


def adversary_reward(
    counters: dict[str, Any], commander_reward: Any, weights: AdversaryRewardConfig
) -> Any:
    """(B,) reward of a learned adversary: `-commander_reward` when zero-sum."""
    if weights.mode == "zero_sum":
        return -commander_reward
    return (
        weights.leak * _as_float(counters["leaked"])
        + weights.eliminated * _as_float(counters["eliminated"])
        + weights.kills * _as_float(counters["commander_destroyed"])
        + weights.exited * _as_float(counters["adversary_exited"])
        + weights.time
    )
