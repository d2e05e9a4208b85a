"""Who drives a side: one spec syntax for the engine, every view and the CLI.

* `external`: the caller passes that side's high-level action every step;
* `scripted:<name>`: a registered attack strategy on the adversary side; on the
  commander side, a reference commander (`scripted:heuristic`, `scripted:random`);
* `policy:<path>`: a frozen policy (a `policy.pt`, a run folder, or a training
  checkpoint; always loaded weights-only);
* `pool:<folder>`: a pool of frozen policies (and scripted anchors), one member drawn
  per environment at each reset. The folder holds the members' `*.pt` files; an
  optional `mixture.json` (`{"members": {"<file or scripted:name>": weight, ...}}`)
  gives the sampling weights, otherwise every `*.pt` weighs the same.

A frozen policy has no gradients, never changes, and acts deterministically. A pool
keeps one module per member in use (members no environment plays are not loaded), so
pools of many snapshots stay small in memory.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from swarm_marl.config import ConfigError

Kind = Literal["external", "scripted", "policy", "pool"]
KINDS: tuple[str, ...] = ("external", "scripted", "policy", "pool")
SCRIPTED_COMMANDERS: tuple[str, ...] = ("heuristic", "random")
"""The reference commanders `scripted:<name>` drives the commander side with."""


@dataclass(frozen=True)
class SideSpec:
    """A parsed driver spec: its kind and target (strategy name or path)."""

    kind: Kind
    target: str = ""

    def __str__(self) -> str:
        return self.kind if self.kind == "external" else f"{self.kind}:{self.target}"


def parse_side_spec(spec: str | SideSpec, side: str) -> SideSpec:
    """Parse `external`, `scripted:<name>`, `policy:<path>` or `pool:<folder>` for `side`."""
    if isinstance(spec, SideSpec):
        parsed = spec
    elif not isinstance(spec, str):
        raise ConfigError(f"{side}: expected a spec string, got {type(spec).__name__}")
    elif spec == "external":
        parsed = SideSpec("external")
    else:
        kind, sep, target = spec.partition(":")
        if not sep or kind not in KINDS[1:] or not target:
            raise ConfigError(
                f"{side}: {spec!r} is not a driver spec; expected 'external', "
                "'scripted:<strategy>', 'policy:<file or run folder>' or 'pool:<folder>'"
            )
        parsed = SideSpec(kind, target)  # type: ignore[arg-type]
    if parsed.kind == "scripted" and side == "commander":
        if parsed.target not in SCRIPTED_COMMANDERS:
            names = ", ".join(f"scripted:{name}" for name in SCRIPTED_COMMANDERS)
            raise ConfigError(
                f"commander: {spec!s} is not a scripted commander; expected one of {names}"
            )
    elif parsed.kind == "scripted" and side != "adversary":
        raise ConfigError(f"{side}: scripted strategies drive the adversary side only")
    return parsed


__all__ = ["KINDS", "SCRIPTED_COMMANDERS", "SideSpec", "parse_side_spec"]
