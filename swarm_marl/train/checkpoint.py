"""Run files that hold tensors, all loaded with `torch.load(weights_only=True)`.

Nothing we write needs pickled code, so nothing we read may run any: a file whose
pickle names a class or a function (a crafted `__reduce__`, an old pickled format) is
refused with `CheckpointError`, never executed. Three kinds of file:

* `checkpoint.pt` (`swarm_marl.td3.v2`): everything needed to resume except the replay
  buffer: config, networks, targets, optimisers, exploration, curriculum, counters,
  RNG states (as tensors), and the name of the replay file that goes with it;
* `replay-<frames>.pt` (`swarm_marl.replay.v1`): the filled part of the replay buffer as
  nested dicts of tensors; written before the checkpoint that names it, so a kill
  between the two leaves the previous pair intact;
* `policy.pt` (`swarm_marl.policy.v1`): what `eval`, `play`, `render` and opponents need,
  the actor's weights, its agent and scenario configs and a content hash (a few MB).

Every write is atomic (`swarm_marl.files.atomic_write`).
"""

from __future__ import annotations

import hashlib
import pickle
import random
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase

from swarm_marl.files import atomic_write

FORMAT = "swarm_marl.td3.v2"
REPLAY_FORMAT = "swarm_marl.replay.v1"
POLICY_FORMAT = "swarm_marl.policy.v1"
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
}
POLICY_KEYS = {"side": str, "agent": dict, "scenario": dict, "actor": dict, "sha256": str}


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be used; the message says why and what to do."""


# ---------------------------------------------------------------------------- reading
def read_safe(path: str | Path, expected_format: str | tuple[str, ...]) -> dict[str, Any]:
    """A weights-only `torch.load` of `path`, checked to carry one of the expected formats."""
    path = Path(path)
    formats = (expected_format,) if isinstance(expected_format, str) else expected_format
    if not path.is_file():
        raise CheckpointError(f"no file at {path}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        named = re.search(r"GLOBAL ([\w.]+)", str(exc))
        if named is None:
            raise CheckpointError(f"{path}: not a readable checkpoint (damaged file)") from None
        raise CheckpointError(
            f"{path}: refused to load: the file refers to code ({named.group(1)}), and "
            "swarm_marl files hold plain tensors and numbers only. It is not safe to open, "
            "or it was written by an older swarm_marl version that pickled objects"
        ) from None
    except Exception as exc:  # torch.load raises many kinds on foreign or damaged files
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(f"{path}: not a readable checkpoint ({first})") from None
    found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
    if found not in formats:
        raise CheckpointError(
            f"{path}: not a swarm_marl file of the kind expected "
            f"(format {found!r}, expected {' or '.join(map(repr, formats))})"
        )
    return payload


def _check_keys(path: Path, payload: Mapping[str, Any], required: Mapping[str, type]) -> None:
    missing = sorted(key for key in required if key not in payload)
    if missing:
        raise CheckpointError(f"{path}: incomplete file, missing {', '.join(missing)}")
    wrong = sorted(key for key, kind in required.items() if not isinstance(payload[key], kind))
    if wrong:
        raise CheckpointError(f"{path}: damaged file, wrong type for {', '.join(wrong)}")


# ---------------------------------------------------------------------------- RNG states
def rng_state() -> dict[str, Any]:
    """torch, numpy and Python global RNG states as tensors and numbers."""
    _, keys, position, has_gauss, cached = np.random.get_state()
    version, python_state, python_gauss = random.getstate()
    return {
        "torch": torch.get_rng_state(),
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
    """Inverse of `rng_state`."""
    torch.set_rng_state(state["torch"])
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
    _check_keys(path, payload, CHECKPOINT_KEYS)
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
    """The filled part of a replay buffer as nested dicts of tensors (weights-only safe)."""
    payload = {"format": REPLAY_FORMAT, "size": int(data.shape[0]), "data": data.to_dict()}
    return atomic_write(path, lambda temporary: torch.save(payload, temporary))


def load_replay(path: str | Path) -> TensorDict:
    """Inverse of `save_replay`."""
    path = Path(path)
    payload = read_safe(path, REPLAY_FORMAT)
    try:
        return TensorDict(payload["data"], batch_size=[payload["size"]])
    except (KeyError, RuntimeError, ValueError, TypeError) as exc:
        raise CheckpointError(f"{path}: damaged replay file ({exc})") from None


# ---------------------------------------------------------------------------- policies
def state_dict_hash(state: Mapping[str, torch.Tensor]) -> str:
    """sha256 over names, dtypes, shapes and bytes of a state dict, in key order."""
    digest = hashlib.sha256()
    for name in sorted(state):
        tensor = state[name].detach().cpu().contiguous().reshape(-1)
        digest.update(f"{name}|{tensor.dtype}|{tuple(tensor.shape)}|".encode())
        digest.update(tensor.view(torch.uint8).numpy().tobytes() if tensor.numel() else b"")
    return digest.hexdigest()


def save_policy(
    path: str | Path,
    actor_state: Mapping[str, torch.Tensor],
    agent: Mapping[str, Any],
    scenario: Mapping[str, Any],
    side: str = "commander",
    metadata: Mapping[str, Any] | None = None,
) -> Path:
    """Write a policy-only file: a deep copy of the weights, configs and content hash."""
    weights = {name: tensor.detach().cpu().clone() for name, tensor in actor_state.items()}
    payload = {
        "format": POLICY_FORMAT,
        "side": side,
        "agent": dict(agent),
        "scenario": dict(scenario),
        "actor": weights,
        "sha256": state_dict_hash(weights),
        "metadata": dict(metadata or {}),
    }
    return atomic_write(path, lambda temporary: torch.save(payload, temporary))


def load_policy_file(path: str | Path) -> dict[str, Any]:
    """Read and verify a policy file (or the `policy.pt` of a run folder).

    A training checkpoint is accepted too (also loaded weights-only): its actor and
    configs are returned in the policy layout.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "policy.pt"
    if not path.is_file():
        raise CheckpointError(f"no policy file at {path}")
    payload = read_safe(path, (POLICY_FORMAT, FORMAT))
    if payload["format"] == FORMAT:
        _check_keys(path, payload, CHECKPOINT_KEYS)
        payload = _policy_from_checkpoint(path, payload)
    _check_keys(path, payload, POLICY_KEYS)
    if state_dict_hash(payload["actor"]) != payload["sha256"]:
        raise CheckpointError(f"{path}: weights do not match their recorded hash (damaged file)")
    return payload


def _policy_from_checkpoint(path: Path, checkpoint: Mapping[str, Any]) -> dict[str, Any]:
    from swarm_marl.config import ConfigError
    from swarm_marl.train.builders import stage_scenario_config
    from swarm_marl.train.config import RunConfig

    try:
        config = RunConfig.model_validate(checkpoint["config"])
        scenario = stage_scenario_config(config.curriculum.stages[0]).model_dump()
    except (ValueError, ConfigError) as exc:
        raise CheckpointError(f"{path}: damaged run config ({str(exc).splitlines()[0]})") from None
    actor = checkpoint["actor"]
    return {
        "format": POLICY_FORMAT,
        "side": checkpoint.get("side", "commander"),
        "agent": checkpoint["config"]["agent"],
        "scenario": scenario,
        "actor": actor,
        "sha256": state_dict_hash(actor),
        "metadata": {"frames": checkpoint["frames"], "source": str(path)},
    }


__all__ = [
    "FORMAT",
    "POLICY_FORMAT",
    "CheckpointError",
    "checkpoint_path",
    "load_checkpoint",
    "load_policy_file",
    "load_replay",
    "read_safe",
    "replay_name",
    "save_checkpoint",
    "save_policy",
    "save_replay",
    "state_dict_hash",
]
