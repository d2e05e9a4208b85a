"""Swarm Engagement

| Import             | `from swarm_marl import swarm_engagement_v0`                    |
|--------------------|-----------------------------------------------------------------|
| Actions            | Continuous                                                      |
| Parallel API       | Yes                                                             |
| Manual control     | No                                                              |
| Agents             | `agents= ['commander_0']` (+ `'adversary_0'` with `adversary="external"`) |
| Agents             | 1 or 2                                                          |
| Action shape       | (21,)                                                           |
| Action values      | [-1, 1]                                                         |
| Observation shape  | (63,) (36 with `observation.layout=paper`)                      |
| Observation values | bounded; see `swarm_marl.engine.observation.observation_bounds`        |
| State shape        | ((Nc + Na) · 7,)                                                |
| State values       | [-1.1, 1.1]                                                     |

A commander controls a swarm of unicycle drones (100 in `paper_s1`) defending an asset
against an attacking swarm (Demir & Ure, arXiv 2210.08319). Each decision step (1 s, 10
substeps of 0.1 s) it splits its swarm into 1-5 groups with k-means and gives each group
a normal distribution over the control `[u_v, u_ω]`; every unit samples its own control.
The attackers are driven by a scripted strategy (`direct`, `spread`, `waves`,
`clustered`, `evasive`, `zigzag`, or your own) or by a second agent.

### Observations

Per agent, own swarm first: for each swarm, for each of 3 Gaussian-mixture components,
`[μx, μy, σxx, σxy, σyx, σyy]` of the unit positions (positions divided by the map
size, covariances by its square; 36 numbers, the paper's layout), then the 3 mixture
weights of each swarm, own and other alive fractions, and the fraction of time left
(9 numbers), then each swarm's motion per component: the responsibility-weighted mean
`[v cos θ, v sin θ] / v_max` and `ω / ω_max` (18 numbers; the action sets accelerations,
so a policy needs to see where its groups are heading). Always finite and inside the
declared Box, also for swarms with one unit, coincident units or none left.

### Actions

`a[0]` picks the group count (five equal bins of [-1, 1] → 1..5); slot g is
`a[1+4g : 5+4g] = [μ_v, μ_ω, σ²_v, σ²_ω]`, means scaled to the control bounds and
variances to [0, std_max²]. Groups take slots west to east (by centroid x); unused slots
are ignored. Actions are float16, float32 or float64 arrays (a list of floats is
float64); other dtypes (integers, booleans, objects) are a TypeError naming the agent.
Finite values outside [-1, 1] are clipped, silently (float64 values beyond the float32
range too); NaN or inf is a ValueError saying which. Wrong shapes and unknown agents are
errors too; every error leaves the environment as it was.

### Rewards

Commander: per decision step, `+1` per attacker eliminated, `-1` per leak at the asset,
`-0.05` time cost (Reward-1); `paper_s3` adds `+0.5` per elimination made with two or
more controlled units in contact (Reward-2). An external adversary gets the negated
reward by default (zero-sum) or its own weights (`adversary_reward`).

### Episode end

Termination: all attackers eliminated or leaked, or no controlled unit left.
Truncation: `max_cycles` decision steps (40 in `paper_s1`).

### Seeding

`reset(seed=s)` with an integer in [0, 2**64): a Python int, a numpy integer or a 0-d
integer tensor (`swarm_marl.core.rng.check_seed`; booleans and other types are a
TypeError, values out of range a ValueError, nothing wraps). The same seed gives the
same episode in every view (parallel, AEC, Gymnasium, env 0 of the batched TorchRL env).
`reset()` without a seed continues the random streams; a new env starts from OS entropy.

### Arguments

``` python
swarm_engagement_v0.parallel_env(scenario="paper_s1", adversary=None, max_cycles=None,
                                 render_mode=None, overrides=None, **section__key)
```

`scenario`: a shipped name (`paper_easy`, `paper_s1`, `paper_s2`, `paper_s3`) or a YAML path.
`adversary`: `None` (the scenario's strategy), `"scripted:<name>"` or `"external"`.
`max_cycles`: decision steps before truncation (default: the scenario's).
`render_mode`: `"rgb_array"` or `"human"`.
`overrides`: dotted config overrides, e.g. `{"engagement.kill_probability": 0.5}`; the same
can be passed as keywords with `__` for the dot (`engagement__kill_probability=0.5`).

### Infos

Numeric, same keys every step: `eliminated`, `leaked`, `lost` (episode totals),
`commander_alive`, `adversary_alive`, `groups` (groups this agent formed), `step`.

### Version History

* v0: initial release (the extended observation carries per-component motion).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import gymnasium
import numpy as np
import torch
from pettingzoo import ParallelEnv
from pettingzoo.utils.wrappers import BaseWrapper

from swarm_marl.config import ConfigError
from swarm_marl.core.dynamics import OMEGA, THETA, V
from swarm_marl.core.geometry import POSITION, heading_vectors
from swarm_marl.core.observation_layout import observation_bounds
from swarm_marl.engine import SwarmEngagement
from swarm_marl.views.common import (
    AGENT_OF,
    ViewRenderer,
    build_engine,
    episode_info,
    optional_seed,
    single_action,
)
from swarm_marl.views.options import EXTERNAL

COMMANDER, ADVERSARY = AGENT_OF["commander"], AGENT_OF["adversary"]
SIDE_OF = {agent: side for side, agent in AGENT_OF.items()}
STATE_FEATURES = 7  # per unit: x, y, cos θ, sin θ, v / v_max, ω / ω_max, alive


def unit_state_vector(engine: SwarmEngagement, env: int = 0) -> np.ndarray:
    """Global state: every unit of both swarms, normalised, dead units zeroed."""
    cfg = engine.config
    scale = torch.tensor([cfg.map.width, cfg.map.height])
    rows = []
    for side in engine.sides.values():  # commander first
        state, alive = side.state[env].cpu(), side.alive[env].cpu()
        features = torch.cat(
            [
                state[:, POSITION] / scale,
                heading_vectors(state[:, THETA]),
                state[:, V, None] / cfg.dynamics.v_max,
                state[:, OMEGA, None] / cfg.dynamics.omega_max,
                torch.ones_like(state[:, :1]),
            ],
            dim=1,
        )
        rows.append(features * alive[:, None])
    return torch.cat(rows).flatten().numpy().astype(np.float32)


class SwarmEngagementEnv(ParallelEnv):
    """PettingZoo ParallelEnv over one `SwarmEngagement` (B = 1). See the module docs."""

    metadata: ClassVar[dict[str, Any]] = {
        "name": "swarm_engagement_v0",
        "render_modes": ["human", "rgb_array"],
        "is_parallelizable": True,
        "render_fps": 4,
    }

    def __init__(
        self,
        scenario: str = "paper_s1",
        adversary: str | None = None,
        max_cycles: int | None = None,
        render_mode: str | None = None,
        overrides: Mapping[str, Any] | None = None,
        commander: str = EXTERNAL,
        **config_keys: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        self._init_kwargs = dict(
            scenario=scenario,
            adversary=adversary,
            commander=commander,
            max_cycles=max_cycles,
            render_mode=render_mode,
            overrides=overrides,
            **config_keys,
        )
        self.engine = build_engine(
            scenario, adversary, max_cycles, overrides, config_keys, commander=commander
        )
        self.render_mode = render_mode
        self.max_cycles = self.engine.config.max_cycles
        self.possible_agents = [AGENT_OF[side] for side in self.engine.external_sides]
        if not self.possible_agents:
            raise ConfigError("commander, adversary: at least one side must be 'external'")
        self.agents: list[str] = []
        low, high = observation_bounds(self.engine.config)
        size = self.engine.action_size
        self._observation_spaces = {
            agent: gymnasium.spaces.Box(low, high, dtype=np.float32)
            for agent in self.possible_agents
        }
        self._action_spaces = {
            agent: gymnasium.spaces.Box(-1.0, 1.0, (size,), dtype=np.float32)
            for agent in self.possible_agents
        }
        units = sum(side.num_units for side in self.engine.sides.values())
        self.state_space = gymnasium.spaces.Box(-1.1, 1.1, (units * STATE_FEATURES,), np.float32)
        self._renderer = ViewRenderer(render_mode, self.metadata["render_fps"])
        self._needs_reset = True

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        """The same Box object for an agent for the env's lifetime (seeding works)."""
        return self._observation_spaces[self._check_agent(agent)]

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        return self._action_spaces[self._check_agent(agent)]

    def _check_agent(self, agent: str) -> str:
        if agent not in self.possible_agents:
            raise KeyError(f"unknown agent {agent!r}; agents are {self.possible_agents}")
        return agent

    # ------------------------------------------------------------------ API
    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start an episode; `seed` (an integer in [0, 2**64)) makes it reproducible."""
        self.engine.reset(seed=optional_seed(seed))
        self.agents = self.possible_agents[:]
        self._needs_reset = False
        self.engine.clear_decoded()
        return self._observations(self.engine.observe()), self._infos()

    def step(self, actions: Mapping[str, Any]):
        if self._needs_reset:
            raise RuntimeError(
                "step() called before reset() or after the episode ended; call reset() first"
            )
        tensors = self._action_tensors(actions)
        outcome = self.engine.step(tensors.get(COMMANDER), tensors.get(ADVERSARY))
        terminated = bool(outcome.terminated.item())
        truncated = bool(outcome.truncated.item())
        reward_of = {COMMANDER: outcome.reward, ADVERSARY: outcome.adversary_reward}
        rewards = {agent: float(reward_of[agent].item()) for agent in self.agents}
        observations = self._observations(outcome.observations)
        infos = self._infos()
        terminations = {agent: terminated for agent in self.agents}
        truncations = {agent: truncated for agent in self.agents}
        if terminated or truncated:
            self.agents = []
            self._needs_reset = True
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def _action_tensors(self, actions: Mapping[str, Any]) -> dict[str, torch.Tensor]:
        if not isinstance(actions, Mapping):
            raise TypeError(f"actions must be a dict agent -> array, got {type(actions).__name__}")
        unknown = set(actions) - set(self.agents)
        if unknown:
            raise ValueError(
                f"actions for unknown agents {sorted(unknown)}; agents are {self.agents}"
            )
        missing = set(self.agents) - set(actions)
        if missing:
            raise ValueError(f"missing actions for agents {sorted(missing)}")
        size = self.engine.action_size
        return {agent: single_action(agent, action, size) for agent, action in actions.items()}

    def _observations(self, observations: dict[str, torch.Tensor]) -> dict[str, np.ndarray]:
        """Observations of the agents acting this step (float32 numpy)."""
        return {agent: observations[SIDE_OF[agent]].cpu().numpy()[0] for agent in self.agents}

    def _infos(self) -> dict[str, dict[str, int]]:
        return {agent: episode_info(self.engine, SIDE_OF[agent]) for agent in self.agents}

    def state(self) -> np.ndarray:
        return unit_state_vector(self.engine)

    def render(self) -> np.ndarray | None:
        return self._renderer.render(self.engine)

    def close(self) -> None:
        self._renderer.close()


class CheckedActionWrapper(BaseWrapper):
    """AEC wrapper: checks each agent's action when it is given, not at the cycle's end.

    `parallel_to_aec` hands the actions to the parallel env after the last agent acts,
    so without this a bad action of an earlier agent would surface later and stay
    stored. The check is the parallel env's own (`single_action`); nothing is clipped
    here (the env clips out-of-range values itself, without a warning).
    """

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        done = self.terminations.get(agent, False) or self.truncations.get(agent, False)
        if action is not None and not done:
            single_action(agent, action, self.action_space(agent).shape[0])
        super().step(action)
