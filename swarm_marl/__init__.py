"""swarm_marl: swarm-to-swarm engagement RL (Demir & Ure), one batched torch engine.

Views: `parallel_env` / `env` / `raw_env` (PettingZoo, also as `swarm_engagement_v0`),
`make_torchrl_env` (native batched TorchRL), and the Gymnasium id
`swarm_marl/Commander-v0` (registered on import).
"""

# First, before anything imports torch: idle OpenMP threads sleep (swarm_marl.threads).
import swarm_marl.threads  # noqa: F401

# isort: split
from typing import Any

from swarm_marl.config import ConfigError, ScenarioConfig, load_scenario
from swarm_marl.engine import COUNTER_KEYS, StepOutcome, SwarmEngagement
from swarm_marl.swarm_engagement_v0 import env, parallel_env, raw_env
from swarm_marl.views.gymnasium_env import CommanderEnv
from swarm_marl.views.gymnasium_env import register as _register_gymnasium

__version__ = "0.2.0"

_register_gymnasium()


def make_torchrl_env(*args: Any, **kwargs: Any):
    """Native batched TorchRL env; see `swarm_marl.views.torchrl_env.make_torchrl_env`."""
    from swarm_marl.views.torchrl_env import make_torchrl_env as make  # torchrl imports slowly

    return make(*args, **kwargs)


__all__ = [
    "COUNTER_KEYS",
    "CommanderEnv",
    "ConfigError",
    "ScenarioConfig",
    "StepOutcome",
    "SwarmEngagement",
    "__version__",
    "env",
    "load_scenario",
    "make_torchrl_env",
    "parallel_env",
    "raw_env",
]
