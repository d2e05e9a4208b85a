"""The SuperSuit -> Stable-Baselines3 glue of docs/other_libraries.md, kept in one place.

The guide shows the same code; these tests import it from here so the two cannot drift.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper


class SB3SwarmVecEnv(SB3VecEnvWrapper):
    """SuperSuit's SB3 wrapper, plus seeding that reaches every copy and time-limit bootstrapping.

    * `seed(s)` (what `PPO(..., seed=s)` calls) is kept for the next `reset`, which seeds
      copy i from s + i (SuperSuit's own wrapper raises AttributeError here);
    * a step that ends by truncation (`max_cycles`) carries `info["TimeLimit.truncated"]`,
      so SB3 bootstraps from `info["terminal_observation"]` instead of treating it as terminal.
    """

    def __init__(self, venv) -> None:
        super().__init__(venv)
        self._next_seed: int | None = None

    def seed(self, seed: int | None = None) -> list[None]:
        self._next_seed = seed
        return [None] * self.num_envs

    def reset(self, seed: int | None = None, options: dict | None = None):
        seed = self._next_seed if seed is None else seed
        self._next_seed = None
        observations, self.reset_infos = self.venv.reset(seed=seed, options=options)
        return observations

    def get_attr(self, attr_name: str, indices=None) -> list:
        if attr_name == "render_mode":  # SuperSuit's lookup fails under SB3's VecMonitor
            return [self.render_mode] * self.num_envs
        return super().get_attr(attr_name, indices)

    def step_wait(self):
        observations, rewards, terminations, truncations, infos = self.venv.step_wait()
        terminated = np.asarray(terminations, dtype=bool)
        truncated = np.asarray(truncations, dtype=bool)
        for i in np.flatnonzero(truncated & ~terminated):
            infos[i]["TimeLimit.truncated"] = True
        return observations, rewards, terminated | truncated, infos


class PerAgentReturns(BaseCallback):
    """Log each agent's episode return (needs `VecMonitor`): `rollout/return_<agent>`.

    SuperSuit lays out slot i as agent `agents[i % len(agents)]`, so with
    `adversary="external"` SB3's own `rollout/ep_rew_mean` averages the commander's and
    the adversary's returns, which is about 0 in the zero-sum default.
    """

    def __init__(self, agents: list[str]) -> None:
        super().__init__()
        self.agents = list(agents)

    def _on_step(self) -> bool:
        for i, info in enumerate(self.locals["infos"]):
            if "episode" in info:
                agent = self.agents[i % len(self.agents)]
                self.logger.record_mean(f"rollout/return_{agent}", info["episode"]["r"])
        return True
