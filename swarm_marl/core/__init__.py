"""Batched torch simulation: unicycle dynamics, engagement, spawning, random streams.

No RL API here; every tensor has a leading batch axis B (environments).
"""

from swarm_marl.core.dynamics import clip_controls, rollout, wrap_angle
from swarm_marl.core.engagement import EngagementOutcome, find_contacts, resolve_engagement
from swarm_marl.core.rng import BatchRandom
from swarm_marl.core.spawn import SpawnDistribution

__all__ = [
    "BatchRandom",
    "EngagementOutcome",
    "SpawnDistribution",
    "clip_controls",
    "find_contacts",
    "resolve_engagement",
    "rollout",
    "wrap_angle",
]
