"""Small batched geometry shared by every layer above `core` (torch path only).

Unit states are `(..., 5)` rows `[x, y, θ, v, ω]`; the field indices are
`swarm_marl.core.dynamics.X, Y, THETA, V, OMEGA`. The numba kernels keep their own
scalar versions of these (`swarm_marl.kernels`).
"""

from __future__ import annotations

import torch

from swarm_marl.core.dynamics import X, Y

POSITION = slice(X, Y + 1)
"""The `[x, y]` fields of a unit state: `state[..., POSITION]` is (..., 2)."""


def heading_vectors(theta: torch.Tensor) -> torch.Tensor:
    """(..., 2) unit vectors `[cos θ, sin θ]` of (...,) headings."""
    return torch.stack([torch.cos(theta), torch.sin(theta)], dim=-1)


def masked_centroid(points: torch.Tensor, alive: torch.Tensor) -> torch.Tensor:
    """(B, D) mean of the alive points of (B, N, D) `points` (origin where none is alive).

    `alive` is a (B, N) bool mask.
    """
    count = alive.sum(1, keepdim=True).clamp_min(1)  # (B, 1)
    return (points * alive[..., None]).sum(1) / count


__all__ = ["POSITION", "heading_vectors", "masked_centroid"]
