"""The batched engine: `SwarmEngagement` and what one decision step returns.

The facade (`engagement`) runs one backend (`torch_backend` or `numba_backend`) behind
the `backend.Backend` protocol; observation, group control and rewards are its parts.
"""

from swarm_marl.engine.backend import Backend, choose_backend
from swarm_marl.engine.engagement import SwarmEngagement
from swarm_marl.engine.host_arrays import HostTensors
from swarm_marl.engine.outcome import COUNTER_KEYS, STEP_COUNTERS, StepOutcome

__all__ = [
    "COUNTER_KEYS",
    "STEP_COUNTERS",
    "Backend",
    "HostTensors",
    "StepOutcome",
    "SwarmEngagement",
    "choose_backend",
]
