"""Policy snapshots and safe loading of every file swarm_marl writes with torch.

Nothing we write needs pickled code, so nothing we read may run any: every file is
read with `torch.load(weights_only=True)`, and a file whose pickle names a class or a
function (a crafted `__reduce__`, an old pickled format) is refused with
`CheckpointError`, never executed.

A policy file (`swarm_marl.policy.v1`, a run's `policy.pt`, a self-play snapshot) holds
what it takes to act: the actor's weights (a deep copy), its agent and scenario configs,
the side it plays and a sha256 of the weights that is checked on every load.
"""

from __future__ import annotations

import hashlib
import pickle
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from swarm_marl.files import atomic_write

POLICY_FORMAT = "swarm_marl.policy.v1"
CHECKPOINT_FORMAT = "swarm_marl.td3.v2"  # a training checkpoint holds a policy too
POLICY_KEYS = {"side": str, "agent": dict, "scenario": dict, "actor": dict, "sha256": str}


class CheckpointError(RuntimeError):
    """A checkpoint or policy file that cannot be used; the message says why and what to do."""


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


def check_keys(path: Path, payload: Mapping[str, Any], required: Mapping[str, type]) -> None:
    missing = sorted(key for key in required if key not in payload)
    if missing:
        raise CheckpointError(f"{path}: incomplete file, missing {', '.join(missing)}")
    wrong = sorted(key for key, kind in required.items() if not isinstance(payload[key], kind))
    if wrong:
        raise CheckpointError(f"{path}: damaged file, wrong type for {', '.join(wrong)}")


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
    payload = read_safe(path, (POLICY_FORMAT, CHECKPOINT_FORMAT))
    if payload["format"] == CHECKPOINT_FORMAT:
        check_keys(path, payload, {"config": dict, "actor": dict, "scenario": dict})
        payload = {
            "format": POLICY_FORMAT,
            "side": payload.get("side", "commander"),
            "agent": payload["config"].get("agent", {}),
            "scenario": payload["scenario"],
            "actor": payload["actor"],
            "sha256": state_dict_hash(payload["actor"]),
            "metadata": {"frames": payload.get("frames"), "source": str(path)},
        }
    check_keys(path, payload, POLICY_KEYS)
    if state_dict_hash(payload["actor"]) != payload["sha256"]:
        raise CheckpointError(f"{path}: weights do not match their recorded hash (damaged file)")
    return payload


__all__ = [
    "CHECKPOINT_FORMAT",
    "POLICY_FORMAT",
    "CheckpointError",
    "check_keys",
    "load_policy_file",
    "read_safe",
    "save_policy",
    "state_dict_hash",
]
