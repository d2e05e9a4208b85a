"""Pool snapshots: frozen copies of policies in `pool/<role>/gNNN.pt`, metadata beside them.

A snapshot is a deep copy on disk (never a live network), verified by its content hash;
`gNNN.json` records its name, role, generation, parent, frames, the opponent mixture it
trained against, its seed and sha256.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from swarm_marl.config.loading import ConfigError
from swarm_marl.files import atomic_write_bytes, atomic_write_text
from swarm_marl.selfplay import jobs
from swarm_marl.selfplay.paths import RunPaths, policy_name
from swarm_marl.sides.policy_files import POLICY_FORMAT, load_policy_file, read_safe, save_policy
from swarm_marl.train.checkpoint import load_checkpoint


def _write_info(target: Path, info: dict[str, Any]) -> None:
    atomic_write_text(target.with_suffix(".json"), json.dumps(info, indent=2) + "\n")


def snapshot_best_response(
    paths: RunPaths,
    role: str,
    generation: int,
    job: jobs.Job,
    budget_frames: int,
    agent: str = "",
) -> dict[str, Any]:
    """Copy a finished best response's (or league `agent`'s) policy into `role`'s pool;
    returns its metadata."""
    run_dir = Path(job.output)
    target = paths.snapshot_path(role, generation, agent)
    # atomic: a full disk is one line naming the file and leaves no partial copy behind
    atomic_write_bytes(target, (run_dir / "policy.pt").read_bytes())
    payload = load_policy_file(target)  # verifies the hash
    frames = int(load_checkpoint(run_dir / "checkpoint.pt")["frames"])
    info = {
        "name": policy_name(role, generation, agent),
        "role": role,
        "generation": generation,
        "league_agent": agent or None,
        "parent": job.inputs.get("parent"),
        "frames": frames,
        "budget_frames": budget_frames,
        "opponent_mixture": job.inputs["mixture"],
        "seed": job.inputs.get("seed"),
        "sha256": payload["sha256"],
        "source": str(run_dir / "policy.pt"),
    }
    _write_info(target, info)
    return info


def load_initial_commander(paths: RunPaths, source: str | Path) -> dict[str, Any]:
    """Copy a commander policy file (or a run folder's `policy.pt`) into the pool as
    generation 0; returns its metadata."""
    source = Path(source)
    file = source / "policy.pt" if source.is_dir() else source
    payload = load_policy_file(file)
    if payload["side"] != "commander":
        raise ConfigError(f"initial_commander: {source} is a {payload['side']} policy")
    target = paths.snapshot_path("commander", 0)
    target.parent.mkdir(parents=True, exist_ok=True)
    if read_safe(file, (POLICY_FORMAT,)).get("format") == POLICY_FORMAT:
        atomic_write_bytes(target, file.read_bytes())
    else:  # pragma: no cover - checkpoints are converted by load_policy_file
        save_policy(target, payload["actor"], payload["agent"], payload["scenario"])
    info = {
        "name": policy_name("commander", 0),
        "role": "commander",
        "generation": 0,
        "parent": None,
        "frames": (payload.get("metadata") or {}).get("frames"),
        "opponent_mixture": None,
        "seed": None,
        "sha256": payload["sha256"],
        "source": str(file.resolve()),
    }
    _write_info(target, info)
    return info


__all__ = ["load_initial_commander", "snapshot_best_response"]
