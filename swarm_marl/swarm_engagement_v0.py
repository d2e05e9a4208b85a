"""Swarm engagement, version 0: PettingZoo entry points (docs below).

`parallel_env(**kwargs)` is the native ParallelEnv; `raw_env(**kwargs)` its AEC form;
`env(**kwargs)` the AEC form with an action check at each agent's turn and PettingZoo's
order-enforcing wrapper. Out-of-range finite actions are clipped by the environment
itself, silently (PettingZoo's `ClipOutOfBoundsWrapper` would warn on every such step,
e.g. under exploration noise).
Changing the dynamics bumps the version.
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils import parallel_to_aec, wrappers

from swarm_marl.views import pettingzoo_env as _page
from swarm_marl.views.pettingzoo_env import CheckedActionWrapper, SwarmEngagementEnv

__doc__ = f"{__doc__}\n{_page.__doc__}"


def parallel_env(**kwargs: Any) -> SwarmEngagementEnv:
    """The native parallel environment."""
    return SwarmEngagementEnv(**kwargs)


def raw_env(**kwargs: Any):
    """The AEC form of `parallel_env`, without wrappers."""
    return parallel_to_aec(parallel_env(**kwargs))


def env(**kwargs: Any):
    """The AEC form, actions checked per turn, order enforced (clipping: by the env)."""
    return wrappers.OrderEnforcingWrapper(CheckedActionWrapper(raw_env(**kwargs)))


__all__ = ["env", "parallel_env", "raw_env"]
