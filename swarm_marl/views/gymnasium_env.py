"""Gymnasium single-agent view: the commander against a scripted adversary.

Registered on `import swarm_marl` as `swarm_marl/Commander-v0` (any scenario through
the `scenario` keyword), e.g. `gymnasium.make("swarm_marl/Commander-v0", scenario="paper_s1")`.
Observation, action, reward and episode end are the PettingZoo `commander_0` agent's
(see `swarm_marl.views.pettingzoo_env`), and so are the rules for seeds (`reset(seed=s)`,
s an integer in [0, 2**64), numpy integers included) and actions (float16/32/64; other
dtypes a TypeError; NaN/inf a ValueError; finite out-of-range values clipped silently).
Works with Stable-Baselines3.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import gymnasium
import numpy as np

from swarm_marl.config import ConfigError
from swarm_marl.core.observation_layout import observation_bounds
from swarm_marl.views.common import (
    ViewRenderer,
    build_engine,
    episode_info,
    optional_seed,
    single_action,
)
from swarm_marl.views.options import EXTERNAL

ENV_ID = "swarm_marl/Commander-v0"


class CommanderEnv(gymnasium.Env):
    """One engagement (B = 1); the commander acts, the attackers follow their script."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"], "render_fps": 4}

    def __init__(
        self,
        scenario: str = "paper_s1",
        adversary: str | None = None,
        max_cycles: int | None = None,
        render_mode: str | None = None,
        overrides: Mapping[str, Any] | None = None,
        **config_keys: Any,
    ) -> None:
        if adversary == EXTERNAL:
            raise ConfigError(
                "adversary: the single-agent view needs a driven adversary "
                "(scripted:<name>, policy:<path> or pool:<folder>)"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        self.engine = build_engine(scenario, adversary, max_cycles, overrides, config_keys)
        low, high = observation_bounds(self.engine.config)
        self.observation_space = gymnasium.spaces.Box(low, high, dtype=np.float32)
        self.action_space = gymnasium.spaces.Box(
            -1.0, 1.0, (self.engine.action_size,), dtype=np.float32
        )
        self.render_mode = render_mode
        self._renderer = ViewRenderer(render_mode, self.metadata["render_fps"])
        self._needs_reset = True

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode; `seed` (an integer in [0, 2**64)) makes it reproducible."""
        seed = optional_seed(seed)  # before Gymnasium's own check, which refuses numpy ints
        super().reset(seed=seed)
        self.engine.reset(seed=seed)
        self.engine.clear_decoded()
        self._needs_reset = False
        return self.engine.observe()["commander"][0].numpy(), self._info()

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("step() called before reset() or after the episode ended")
        tensor = single_action("commander", action, self.engine.action_size)
        outcome = self.engine.step(tensor)
        terminated, truncated = bool(outcome.terminated[0]), bool(outcome.truncated[0])
        self._needs_reset = terminated or truncated
        if self.render_mode == "human":
            self.render()
        observation = outcome.observations["commander"][0].numpy()
        return observation, float(outcome.reward[0]), terminated, truncated, self._info()

    def _info(self) -> dict[str, int]:
        return episode_info(self.engine)

    def render(self):
        return self._renderer.render(self.engine)

    def close(self) -> None:
        self._renderer.close()


def register() -> None:
    """Register `swarm_marl/Commander-v0` with Gymnasium (idempotent)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="swarm_marl.views.gymnasium_env:CommanderEnv")
