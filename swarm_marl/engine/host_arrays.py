"""numpy views of the engine's CPU tensors, for the numba backend's glue.

At B = 1 a torch op costs as much as a kernel call, so the numba backend keeps long-lived
tensors' numpy views (`HostViews`) and hands results back as tensors made on first read
(`HostTensors`).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import torch


def host(tensor: torch.Tensor) -> np.ndarray:
    """numpy view of a CPU tensor (a contiguous copy first where it is not contiguous)."""
    return (tensor if tensor.is_contiguous() else tensor.contiguous()).numpy()


class HostTensors(Mapping[str, torch.Tensor]):
    """Read-only mapping of (B,) numpy arrays seen as CPU tensors that share their
    memory, each made on its first read (at B = 1 making a tensor costs more than the
    step's arithmetic, and most steps' counters and reward terms are never read)."""

    def __init__(self, arrays: dict[str, np.ndarray]) -> None:
        self._arrays = arrays
        self._tensors: dict[str, torch.Tensor] = {}

    def __getitem__(self, key: str) -> torch.Tensor:
        tensor = self._tensors.get(key)
        if tensor is None:
            tensor = self._tensors[key] = torch.from_numpy(self._arrays[key])
        return tensor

    def __iter__(self):
        return iter(self._arrays)

    def __len__(self) -> int:
        return len(self._arrays)

    def __repr__(self) -> str:
        return f"HostTensors({dict(self)!r})"


class HostViews:
    """numpy views of long-lived CPU tensors, made once per tensor object.

    A tensor updated in place keeps its view; one replaced by a new tensor (e.g.
    `load_step_state`) gets a new view on its next lookup.
    """

    def __init__(self) -> None:
        self._views: dict[str, tuple[torch.Tensor, np.ndarray]] = {}

    def __call__(self, name: str, tensor: torch.Tensor) -> np.ndarray:
        entry = self._views.get(name)
        if entry is None or entry[0] is not tensor:
            entry = (tensor, host(tensor))
            self._views[name] = entry
        return entry[1]

    def __getstate__(self) -> dict:
        return {"_views": {}}  # a copied tensor no longer shares memory with a copied view


__all__ = ["HostTensors", "HostViews", "host"]
