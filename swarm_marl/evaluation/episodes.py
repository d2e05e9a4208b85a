"""Play whole episodes with a commander and summarise them (used by play, eval, training).

A commander is any callable `engine -> (B, 21) action` (see `swarm_marl.sides.baselines`,
`swarm_marl.train.policy.PolicyCommander`); per-unit reference controllers are
accepted too with `per_unit=True`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from swarm_marl.engine import StepOutcome, SwarmEngagement


@dataclass
class EpisodeFigures:
    """Per-environment figures of one finished episode each, (B,) float tensors (returns
    in float64)."""

    steps: torch.Tensor
    returns: torch.Tensor
    eliminated: torch.Tensor
    leaked: torch.Tensor
    lost: torch.Tensor
    num_attackers: int
    adversary_returns: torch.Tensor | None = None  # the adversary side's reward sums

    @property
    def cleared(self) -> torch.Tensor:
        return self.eliminated == self.num_attackers

    def summary(self) -> dict[str, float]:
        """Elimination and leak rates (per attacker), steps to clear, return, clear rate."""
        cleared = self.cleared
        steps_to_clear = self.steps[cleared].mean().item() if bool(cleared.any()) else math.nan
        return {
            "elimination_rate": (self.eliminated / self.num_attackers).mean().item(),
            "leak_rate": (self.leaked / self.num_attackers).mean().item(),
            "clear_rate": cleared.float().mean().item(),
            "steps_to_clear": steps_to_clear,
            "return": self.returns.mean().item(),
            "steps": self.steps.mean().item(),
            "lost": self.lost.mean().item(),
        }


Agent = Callable[[SwarmEngagement], torch.Tensor]


def play_episodes(
    engine: SwarmEngagement,
    commander: Agent | None = None,
    per_unit: bool = False,
    frames: list[np.ndarray] | None = None,
    adversary: Agent | None = None,
) -> EpisodeFigures:
    """Play one episode in every environment of `engine` from its current state.

    `commander` / `adversary` act for the engine's external sides (a side the engine
    drives itself needs none). With `frames`, a picture of environment 0 is appended at
    the start and after every step it plays. Returns are the commander's.
    """
    for side, agent in (("commander", commander), ("adversary", adversary)):
        if side in engine.external_sides and agent is None:
            raise ValueError(f"{side} is external in this engine: pass a {side} to play it")
    renderer = None
    engine.observe()
    if frames is not None:
        from swarm_marl.views.render import FrameRenderer  # matplotlib: only when recording

        renderer = FrameRenderer()
        frames.append(renderer.rgb_array(engine))
    num_envs = engine.num_envs
    running = torch.ones(num_envs, dtype=torch.bool, device=engine.device)
    zeros = lambda: torch.zeros(num_envs, device=engine.device)  # noqa: E731
    steps, eliminated, leaked, lost = zeros(), zeros(), zeros(), zeros()
    # Returns add up in float64: a float32 sum of rewards that cancel leaves round-off
    # (3e-7 instead of 0), which a meta-solver would read as a preference.
    returns = torch.zeros(num_envs, dtype=torch.float64, device=engine.device)
    adversary_returns = torch.zeros_like(returns)
    while bool(running.any()):
        if per_unit:
            out: StepOutcome = engine.step_controls(commander(engine))
        else:
            out = engine.step(
                commander(engine) if commander is not None else None,
                adversary(engine) if adversary is not None else None,
            )
        if per_unit:
            engine.observe()
        if renderer is not None and bool(running[0]):
            frames.append(renderer.rgb_array(engine))
        returns += torch.where(running, out.reward.double(), 0.0)
        adversary_returns += torch.where(running, out.adversary_reward.double(), 0.0)
        ended = running & (out.terminated | out.truncated)
        totals = engine.episode_totals
        eliminated = torch.where(ended, totals["eliminated"].float(), eliminated)
        leaked = torch.where(ended, totals["leaked"].float(), leaked)
        lost = torch.where(ended, totals["lost"].float(), lost)
        steps = torch.where(ended, engine.step_count.float(), steps)
        running &= ~ended
    num_attackers = engine.sides["adversary"].num_units
    return EpisodeFigures(
        steps, returns, eliminated, leaked, lost, num_attackers, adversary_returns
    )
