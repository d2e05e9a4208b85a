"""swarm_marl: swarm-to-swarm engagement RL (Demir & Ure), one batched torch engine."""

from swarm_marl.config import ConfigError, ScenarioConfig, load_scenario
from swarm_marl.engine import COUNTER_KEYS, StepOutcome, SwarmEngagement

__version__ = "0.1.0"

__all__ = [
    "COUNTER_KEYS",
    "ConfigError",
    "ScenarioConfig",
    "StepOutcome",
    "SwarmEngagement",
    "__version__",
    "load_scenario",
]
