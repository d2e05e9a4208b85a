"""Pieces shared by the single-environment views (PettingZoo and Gymnasium)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np

from swarm_marl.engine import SwarmEngagement
from swarm_marl.envs.options import adversary_strategy, scenario_overrides


def build_engine(
    scenario: str,
    adversary: str | None,
    max_cycles: int | None,
    overrides: Mapping[str, Any] | None,
    config_keys: Mapping[str, Any],
    num_envs: int = 1,
    device: str = "cpu",
    seed: int | None = None,
) -> SwarmEngagement:
    """The engine behind a view, from the views' shared keyword arguments.

    `seed=None` starts from OS entropy, so unseeded episodes differ between runs (as in
    Gymnasium); `reset(seed=...)` makes them reproducible.
    """
    return SwarmEngagement(
        scenario,
        num_envs=num_envs,
        device=device,
        seed=seed,
        overrides=scenario_overrides(max_cycles, overrides, config_keys),
        adversary_strategy=adversary_strategy(adversary),
    )


INFO_KEYS = ("eliminated", "leaked", "lost", "commander_alive", "adversary_alive", "groups", "step")


def episode_info(engine: SwarmEngagement, side: str = "commander", env: int = 0) -> dict[str, int]:
    """Numeric infos with fixed keys (`INFO_KEYS`): episode totals, alive counts, groups."""
    totals = engine.episode_totals
    decoded = engine.last_decoded.get(side)
    return {
        "eliminated": int(totals["eliminated"][env]),
        "leaked": int(totals["leaked"][env]),
        "lost": int(totals["lost"][env]),
        "commander_alive": int(engine.commander_alive[env].sum()),
        "adversary_alive": int(engine.adversary_alive[env].sum()),
        "groups": int(decoded.group_count[env]) if decoded is not None else 0,
        "step": int(engine.step_count[env]),
    }


class ViewRenderer:
    """`render()` / `close()` of a view: lazily builds the matplotlib frame renderer."""

    def __init__(self, render_mode: str | None, fps: float) -> None:
        self.render_mode = render_mode
        self.fps = fps
        self._frames = None

    def render(self, engine: SwarmEngagement) -> np.ndarray | None:
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without render_mode; pass render_mode=...")
            return None
        if self._frames is None:
            from swarm_marl.envs.render import FrameRenderer

            self._frames = FrameRenderer()
        if self.render_mode == "rgb_array":
            return self._frames.rgb_array(engine)
        self._frames.show(engine, fps=self.fps)
        return None

    def close(self) -> None:
        if self._frames is not None:
            self._frames.close()
            self._frames = None

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_frames": None}  # figures do not pickle; redrawn on demand
