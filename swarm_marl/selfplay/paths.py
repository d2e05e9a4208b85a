"""Names in the meta-game and places in a self-play run folder.

Payoff names: `commander/gNNN`, `adversary/gNNN` (the snapshot a role's generation NNN put
into its pool; in a league `<role>/gNNN-<agent>`, one per league agent, e.g.
`commander/g002-main-exploiter`) and `scripted:<strategy>` (an anchor). The run folder's
layout is listed in `swarm_marl.selfplay.loop`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from swarm_marl.core.sides import SIDES

ROLES = SIDES  # the self-play roles are the two sides
PAYOFF_JOBS = "jobs/payoff"
"""Folder (under the run folder) of the payoff jobs' outputs."""
EXPLOITABILITY_JOBS = "jobs/exploitability"
"""Folder of the exploitability check's payoff jobs' outputs."""


def other_role(role: str) -> str:
    return "adversary" if role == "commander" else "commander"


def generation_tag(generation: int) -> str:
    """`gNNN`: how a generation is written in names and file names."""
    return f"g{generation:03d}"


def snapshot_tag(generation: int, agent: str = "") -> str:
    """`gNNN`, or `gNNN-<agent>` for a league agent (`main_exploiter` -> `main-exploiter`)."""
    tag = generation_tag(generation)
    return f"{tag}-{agent.replace('_', '-')}" if agent else tag


def policy_name(role: str, generation: int, agent: str = "") -> str:
    return f"{role}/{snapshot_tag(generation, agent)}"


def anchor_name(strategy: str) -> str:
    return f"scripted:{strategy}"


def is_anchor(name: str) -> bool:
    return name.startswith("scripted:")


def pool_member(name: str) -> str:
    """The pool-folder file of a learned payoff name (`commander/g001` -> `g001.pt`)."""
    return f"{name.partition('/')[2]}.pt"


def entry_stem(commander: str, adversary: str) -> str:
    """The file stem of a payoff entry's job output (no `/` or `:`)."""
    return f"{commander}__{adversary}".replace("/", "_").replace(":", "_")


@dataclass(frozen=True)
class RunPaths:
    """Where each file of a self-play run folder lies."""

    root: Path

    def pool_dir(self, role: str) -> Path:
        return self.root / "pool" / role

    def snapshot_path(self, role: str, generation: int, agent: str = "") -> Path:
        return self.pool_dir(role) / f"{snapshot_tag(generation, agent)}.pt"

    def br_run_dir(self, role: str, generation: int, agent: str = "") -> Path:
        suffix = f"-{agent.replace('_', '-')}" if agent else ""
        return self.root / "runs" / f"{generation_tag(generation)}-{role}{suffix}"

    def exploitability_run_dir(self, tag: str) -> Path:
        return self.root / "exploitability" / tag

    def meta_path(self, generation: int) -> Path:
        return self.root / "meta" / f"{generation_tag(generation)}.json"

    def entry_path(self, commander: str, adversary: str, folder: str = PAYOFF_JOBS) -> Path:
        return self.root / folder / f"{entry_stem(commander, adversary)}.json"

    def spec(self, name: str) -> str:
        """The driver spec of a payoff name."""
        if is_anchor(name):
            return name
        role, _, generation = name.partition("/")
        return f"policy:{self.pool_dir(role) / f'{generation}.pt'}"


__all__ = [
    "EXPLOITABILITY_JOBS",
    "PAYOFF_JOBS",
    "ROLES",
    "RunPaths",
    "anchor_name",
    "entry_stem",
    "generation_tag",
    "is_anchor",
    "other_role",
    "policy_name",
    "pool_member",
    "snapshot_tag",
]
