"""Deprecated path of `swarm_marl.stats.gmm` (removed in 0.3.0)."""

from swarm_marl._deprecated import moved

moved(__name__, "swarm_marl.stats.gmm")
