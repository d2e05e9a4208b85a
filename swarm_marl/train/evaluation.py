"""Deprecated path of `swarm_marl.train.run_evaluation` (removed in 0.3.0)."""

from swarm_marl._deprecated import moved

moved(__name__, "swarm_marl.train.run_evaluation")
