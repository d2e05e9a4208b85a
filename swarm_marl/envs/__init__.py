"""Deprecated path of `swarm_marl.views` (removed in 0.3.0); its modules alias the new ones."""

import warnings

import swarm_marl.views  # noqa: F401  (the fork handler of the views package)

warnings.warn(
    "swarm_marl.envs moved to swarm_marl.views; the old path is removed in swarm_marl 0.3.0",
    DeprecationWarning,
    stacklevel=2,
)
