"""Training run files, all loaded weights-only (see `swarm_marl.sides.policy_files`). Three kinds:

* `checkpoint.pt` (`swarm_marl.td3.v2`): everything needed to resume except the replay
  buffer: config, networks, targets, optimisers, exploration, curriculum, counters,
  RNG states (as tensors: torch, CUDA where initialised, numpy, Python), the replay
  buffer's write position, and the name of the replay file that goes with it; and,
  under `collection` (`swarm_marl.collection.v1`, optional: older checkpoints lack it),
  how the collection continues (see `swarm_marl.train.loop`): `kind` `continue` with
  `state` (the environments' episodes in progress - engine state of every env, the
  collector's carried observations and trajectory ids, running episode returns), or
  `fresh` (a stage change: the next stage starts new environments), or `unsaved` (a
  multi-process collector); `setup` (seed, device) and `exact` (False once a stop
  request skipped gradient steps or an evaluation);
* `replay-<frames>.pt` (`swarm_marl.replay.v1`): the filled part of the replay buffer as
  nested dicts of tensors; written before the checkpoint that names it, so a kill
  between the two leaves the previous pair intact;
* `policy.pt` (`swarm_marl.policy.v1`, see `swarm_marl.sides.policy_files`): what `eval`, `play`,
  `render` and opponents need, the actor's weights, configs and content hash (a few MB).

Every write is atomic (`swarm_marl.files.atomic_write`).
"""

from __future__ import annotations

import random
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase

from swarm_marl.files import atomic_write
from swarm_marl.sides.policy_files import (
    CHECKPOINT_FORMAT,
    POLICY_FORMAT,
    CheckpointError,
    check_keys,
    load_policy_file,
    read_safe,
    save_policy,
    state_dict_hash,
)

FORMAT = CHECKPOINT_FORMAT
REPLAY_FORMAT = "swarm_marl.replay.v1"
COLLECTION_FORMAT = "swarm_marl.collection.v1"
"""Tag of a checkpoint's `collection` entry (see the module docstring)."""
CHECKPOINT_KEYS = {
    "config": dict,
    "actor": dict,
    "loss": dict,
    "optimizers": dict,
    "exploration": dict,
    "curriculum": dict,
    "frames": int,
    "updates": int,
    "evaluations": int,
    "rng": dict,
    "scenario": dict,
}


# ---------------------------------------------------------------------------- RNG states
def rng_state() -> dict[str, Any]:
    """torch (and CUDA, once CUDA is initialised), numpy and Python global RNG states as
    tensors and numbers."""
    _, keys, position, has_gauss, cached = np.random.get_state()
    version, python_state, python_gauss = random.getstate()
    cuda = torch.cuda.get_rng_state_all() if torch.cuda.is_initialized() else []
    return {
        "torch": torch.get_rng_state(),
        "cuda": cuda,
        "numpy": {
            "keys": torch.from_numpy(keys.astype(np.int64)),
            "pos": int(position),
            "has_gauss": int(has_gauss),
            "cached_gaussian": float(cached),
        },
        "python": {
            "version": int(version),
            "state": torch.tensor(python_state, dtype=torch.int64),
            "gauss": python_gauss,
        },
    }


def restore_rng_state(state: Mapping[str, Any]) -> None:
    """Inverse of `rng_state` (CUDA states where this process sees as many devices)."""
    torch.set_rng_state(state["torch"])
    cuda = state.get("cuda") or []
    if cuda and torch.cuda.is_available() and torch.cuda.device_count() == len(cuda):
        torch.cuda.set_rng_state_all(cuda)
    numpy = state["numpy"]
    np.random.set_state(
        (
            "MT19937",
            numpy["keys"].numpy().astype(np.uint32),
            numpy["pos"],
            numpy["has_gauss"],
            numpy["cached_gaussian"],
        )
    )
    python = state["python"]
    random.setstate((python["version"], tuple(python["state"].tolist()), python["gauss"]))


# ---------------------------------------------------------------------------- checkpoints
def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> Path:
    """Write `payload` (plus RNG states and the format tag) to `path` atomically."""
    payload = {**payload, "format": FORMAT, "rng": rng_state()}
    return atomic_write(path, lambda temporary: torch.save(payload, temporary))


def checkpoint_path(path: str | Path) -> Path:
    """`path` itself, or `path/checkpoint.pt` for a run folder."""
    path = Path(path)
    return path / "checkpoint.pt" if path.is_dir() else path


def load_checkpoint(path: str | Path, restore_rng: bool = False) -> dict[str, Any]:
    """Read a checkpoint (a file or a run folder); anything unusable raises CheckpointError."""
    path = checkpoint_path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    payload = read_safe(path, FORMAT)
    check_keys(path, payload, CHECKPOINT_KEYS)
    if restore_rng:
        try:
            restore_rng_state(payload["rng"])
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            raise CheckpointError(f"{path}: damaged RNG state ({exc})") from None
    return payload


# ---------------------------------------------------------------------------- replay
def replay_name(frames: int) -> str:
    return f"replay-{frames:010d}.pt"


def save_replay(path: str | Path, data: TensorDictBase) -> Path:
    """The filled part of a replay buffer as nested dicts of tensors (weights-only safe).

    `data` is cloned first: a slice of the preallocated storage is a view, and
    `torch.save` writes a view's whole underlying storage (the full buffer).
    """
    filled = data.clone()
    payload = {"format": REPLAY_FORMAT, "size": int(filled.shape[0]), "data": filled.to_dict()}
    return atomic_write(path, lambda temporary: torch.save(payload, temporary))


def load_replay(path: str | Path) -> TensorDict:
    """Inverse of `save_replay`."""
    path = Path(path)
    payload = read_safe(path, REPLAY_FORMAT)
    try:
        return TensorDict(payload["data"], batch_size=[payload["size"]])
    except (KeyError, RuntimeError, ValueError, TypeError) as exc:
        raise CheckpointError(f"{path}: damaged replay file ({exc})") from None


__all__ = [
    "COLLECTION_FORMAT",
    "FORMAT",
    "POLICY_FORMAT",
    "CheckpointError",
    "checkpoint_path",
    "load_checkpoint",
    "load_policy_file",
    "load_replay",
    "read_safe",
    "replay_name",
    "restore_rng_state",
    "rng_state",
    "save_checkpoint",
    "save_policy",
    "save_replay",
    "state_dict_hash",
]
